"""The core stays headless: no Qt, pyvista, VTK or GUI package, ever (the napari rule)."""

import ast
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "skeletor_core"
# the GUI package too, even lazily inside a function: what needs it (``skeletor-rig
# --preview``) is handed in by the GUI side (skeletor_studio.rig_cli)
BANNED = ("PySide6", "PySide2", "PyQt5", "PyQt6", "qtpy", "pyvista", "pyvistaqt", "vtk",
          "vtkmodules", "skeletor_studio", "app")


def test_no_gui_import_in_source():
    offenders = []
    for path in CORE.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                if name.split(".")[0] in BANNED:
                    offenders.append(f"{path.relative_to(CORE.parent)}:{node.lineno} {name}")
    assert not offenders, "skeletor_core must stay headless:\n" + "\n".join(offenders)


def test_importing_every_module_loads_no_gui():
    code = (
        "import sys, pkgutil, importlib, skeletor_core\n"
        "for m in pkgutil.walk_packages(skeletor_core.__path__, 'skeletor_core.'):\n"
        "    importlib.import_module(m.name)\n"
        f"bad = [m for m in sys.modules if m.split('.')[0] in {BANNED!r}]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=CORE.parent, check=True)
    assert out.stdout.strip() == "", f"GUI modules loaded by the core: {out.stdout}"
