"""Run the Khronos glTF-Validator (``tools/gltf-validator``) on a file, from the tests.

The validator is the npm package ``gltf-validator``; ``.ci/run`` installs it
with ``npm ci`` in ``tools/gltf-validator``.  Tests call :func:`require_validator`
first: it skips when node or the package is missing on a developer's machine,
and fails under CI (``CI=true``), where a missing validator is a setup bug.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VALIDATOR_DIR = ROOT / "tools" / "gltf-validator"
SCRIPT = VALIDATOR_DIR / "validate.js"


def validator_missing() -> str | None:
    """Why the validator cannot run here, or ``None`` when it can."""
    if shutil.which("node") is None:
        return "node is not installed"
    if not (VALIDATOR_DIR / "node_modules" / "gltf-validator").is_dir():
        return f"run `npm ci` in {VALIDATOR_DIR} to install gltf-validator"
    return None


def require_validator() -> None:
    why = validator_missing()
    if why is None:
        return
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"the glTF validator must run in CI: {why}")
    pytest.skip(f"glTF validator unavailable: {why}")


def validate(*paths) -> list[dict]:
    """Validate files; one summary per file.

    Each summary has ``file``, ``errors``, ``warnings``, ``infos``, ``hints``
    and ``messages`` (``code``, ``severity``, ``message``, ``pointer``), or
    ``failure`` when the validator could not read the file at all.
    """
    why = validator_missing()
    if why is not None:
        raise RuntimeError(f"glTF validator unavailable: {why}")
    proc = subprocess.run(["node", str(SCRIPT), *map(str, paths)], capture_output=True,
                          text=True, timeout=300)
    if proc.returncode not in (0, 1, 2) or not proc.stdout.strip():
        raise RuntimeError(f"validator crashed (exit {proc.returncode}): {proc.stderr[-2000:]}")
    return json.loads(proc.stdout)["results"]


def problems(summary: dict) -> list[str]:
    """The errors and warnings of one summary as readable lines (empty when clean)."""
    if "failure" in summary:
        return [f"validator could not read the file: {summary['failure']}"]
    return [f"{m['severity']} {m['code']} at {m['pointer']}: {m['message']}"
            for m in summary["messages"] if m["severity"] in ("error", "warning")]
