"""The command line of skeletor-studio."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from skeletor_studio.main import DEFAULT_MESH, build_parser
from tests.conftest import ROOT


def test_arguments():
    args = build_parser().parse_args(["model.obj", "--sketch", "s.sketch.json"])
    assert args.mesh == "model.obj" and args.sketch == "s.sketch.json"
    args = build_parser().parse_args([])
    assert args.mesh is None and args.sketch is None


def test_default_model_is_the_bundled_mannequin():
    # the checkout's resources/ folder is the package data of skeletor_studio.resources
    assert Path(DEFAULT_MESH).resolve() == (ROOT / "resources" / "mannequin.obj").resolve()


def test_help_runs_without_a_display():
    out = subprocess.run([sys.executable, "-m", "skeletor_studio.main", "--help"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 0 and "skeletor-studio" in out.stdout
