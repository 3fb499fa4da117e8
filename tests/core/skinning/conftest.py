from tests.core.skeleton.conftest import cylinder_case, l_case, mannequin_case, t_case  # noqa: F401
