"""The project's ruff rule set ([tool.ruff] in pyproject.toml) holds over the whole tree."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> list[str]:
    """The ruff of this interpreter's environment, which the test extra pins."""
    try:
        import ruff  # noqa: F401
    except ImportError:
        pytest.fail("ruff is not installed: pip install -e '.[test]' installs it")
    return [sys.executable, "-m", "ruff"]


def test_ruff_finds_nothing():
    done = subprocess.run([*_ruff(), "check", "--no-cache", "--output-format", "concise",
                           str(ROOT)], capture_output=True, text=True, cwd=ROOT, timeout=120,
                          check=False)
    assert done.returncode == 0, f"ruff findings:\n{done.stdout}{done.stderr}"


def test_ruff_flags_a_gui_import_in_the_core(tmp_path):
    # the rule set really runs: a core module importing Qt is a finding
    probe = ROOT / "skeletor_core" / "_lint_probe.py"
    code = "import PySide6\n"
    done = subprocess.run([*_ruff(), "check", "--no-cache", "--stdin-filename", str(probe),
                           "-"], input=code, capture_output=True, text=True, cwd=ROOT,
                          timeout=120, check=False)
    assert done.returncode == 1 and "TID251" in done.stdout, done.stdout + done.stderr
