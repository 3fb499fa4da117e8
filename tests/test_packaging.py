"""What a user installing the package meets: a plain ``pip install .`` works.

The GUI's import name is ``skeletor_studio`` (the folder ``app/`` holds it),
the bundled mannequin ships as package data, and the core never needs the
checkout.  The install test builds a wheel-style (non-editable) install into a
fresh virtual environment that borrows this environment's dependencies, then
runs the installed commands from a folder outside the checkout.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_of_the_tree_is_listed_for_the_wheel():
    tomllib = pytest.importorskip("tomllib")
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in
             (ROOT / "skeletor_core").rglob("__init__.py")}
    found |= {".".join(p.parent.relative_to(ROOT / "app").parts) for p in
              (ROOT / "app" / "skeletor_studio").rglob("__init__.py")}
    found.add("skeletor_studio.resources")
    assert found == listed, f"pyproject.toml packages differ from the tree: {found ^ listed}"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A venv with a non-editable install of this checkout; its bin folder."""
    base = tmp_path_factory.mktemp("install")
    src = base / "src"
    # a copy, so the build leaves nothing in the checkout
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", "node_modules", "build", "*.egg-info", "__pycache__", ".pytest_cache"))
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
                   check=True, timeout=120)
    bindir = venv / "bin"
    # the venv's own setuptools builds it when it meets pyproject.toml's build requirements
    # (no download); else pip fetches them (an old setuptools without ``wheel`` has no
    # bdist_wheel)
    meets = subprocess.run(
        [str(bindir / "python"), "-c", "import setuptools, wheel; "
         "raise SystemExit(int(setuptools.__version__.split('.')[0]) < 68)"],
        capture_output=True, timeout=120).returncode == 0
    isolation = ["--no-build-isolation"] if meets else []
    out = subprocess.run([str(bindir / "python"), "-m", "pip", "install", "-q", "--no-deps",
                          *isolation, str(src)],
                         capture_output=True, text=True, timeout=600, cwd=base)
    assert out.returncode == 0, out.stderr[-2000:]
    return bindir


def _run(bindir: Path, *args, cwd: Path, **env):
    environ = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    environ.update(env)
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=180,
                          cwd=cwd, env=environ)


def test_non_editable_install_has_its_own_import_names_and_data(installed, tmp_path):
    code = ("import importlib.util, skeletor_core, skeletor_studio\n"
            "from skeletor_studio.main import DEFAULT_MESH\n"
            "import os\n"
            "print(skeletor_studio.__file__)\n"
            "print(DEFAULT_MESH, os.path.getsize(DEFAULT_MESH))\n"
            "print(importlib.util.find_spec('app'))\n")
    out = _run(installed, installed / "python", "-c", code, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    package, mesh, app_spec = out.stdout.splitlines()
    venv = installed.parent
    assert Path(package).is_relative_to(venv), package
    path, size = mesh.rsplit(" ", 1)
    assert Path(path).is_relative_to(venv) and int(size) > 100_000
    assert app_spec == "None"  # no top-level 'app' package to collide with
    out = _run(installed, installed / "skeletor-rig", "--version", cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.startswith("skeletor-rig ")


@pytest.mark.gui
def test_non_editable_install_opens_the_mannequin(installed, tmp_path):
    if not os.environ.get("DISPLAY") and shutil.which("Xvfb") is None:
        pytest.skip("needs an X display or Xvfb")
    sys.path.insert(0, str(ROOT / "tools"))
    from xdisplay import start_xvfb

    proc = None
    display = os.environ.get("DISPLAY")
    if not display:
        proc, display = start_xvfb()
    try:
        out = _run(installed, installed / "skeletor-studio", "--check", cwd=tmp_path,
                   DISPLAY=display, QT_QPA_PLATFORM="xcb",
                   SKELETOR_STUDIO_HOME=str(tmp_path / "home"))
    finally:
        if proc is not None:
            proc.terminate()
    assert out.returncode == 0, out.stdout + out.stderr
    assert "mannequin.obj" in out.stdout and "20124 faces" in out.stdout, out.stdout
