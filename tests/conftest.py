"""Shared fixtures: generated shapes with known answers, and the shared real data.

Real models come from ``../shared/data`` (beside the project folder, or where
``SKELETOR_SHARED_DATA`` points); tests that need them skip with a message
when it is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from tests import shapes

ROOT = Path(__file__).resolve().parents[1]
RESOURCES = ROOT / "resources"
SHARED_DATA = Path(os.environ.get("SKELETOR_SHARED_DATA", ROOT.parent / "shared" / "data"))


def shared_data(*parts) -> Path:
    """Path into the shared data; skips the calling test when it is missing."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data not found at {path} (set SKELETOR_SHARED_DATA)")
    return path


RIGNET_IDS = ("11814", "1347", "15930", "17364", "2982", "8184", "8330", "9000")
RIGGED_NAMES = ("hand", "elephant", "wolf")
SKETCH_STYLES = ("careful", "quick", "messy")


@pytest.fixture(scope="session")
def cylinder():
    """A capped tube of length 2 and radius 0.2 along y, centred at the origin."""
    return shapes.cylinder(length=2.0, radius=0.2)


@pytest.fixture
def tube_rig(cylinder):
    """A hand-made two-bone rig of the capped tube (y from -1 to 1): a true rig, known weights."""
    from skeletor_core.pipeline import RigResult
    from skeletor_core.types import Segmentation, Skeleton, SketchSession, SkinWeights

    mesh = cylinder
    sk = Skeleton(positions=[[0, -1, 0], [0, 0, 0], [0, 1, 0]], parents=[-1, 0, 1],
                  kinds=("end", "boundary", "end"), parts=[0, 0, 1])
    upper = mesh.vertices[:, 1] >= 0
    j = np.where(upper, 2, 1)
    weights = SkinWeights(joints=np.column_stack([j, np.zeros((len(j), 3), int)]),
                          weights=np.column_stack([np.ones(len(j)), np.zeros((len(j), 3))]),
                          nearest=j)
    labels = (mesh.face_centroids[:, 1] >= 0).astype(int)
    seg = Segmentation(labels, 2)
    return RigResult(mesh=mesh, session=SketchSession(), segmentation=seg, skeleton=sk,
                     weights=weights)


@pytest.fixture(scope="session")
def l_tube():
    """An L: a tube up -y..0 then along +x, radius 0.15, bend corner at the origin."""
    return shapes.bent_tube(1.0, 1.0, 90.0, radius=0.15)


@pytest.fixture(scope="session")
def t_shape():
    """Three tubes of radius 0.15 meeting at the origin (arms -x, +x, -y)."""
    return shapes.t_shape(arm=1.0, radius=0.15)


@pytest.fixture(scope="session")
def grooved_tube():
    """A tube along y (-1..1, radius 0.2) with a deep groove at y = 0.4."""
    return shapes.grooved_tube(length=2.0, radius=0.2, groove_at=0.7, depth=0.5, width=0.08)


@pytest.fixture(scope="session")
def two_fingers():
    """A palm with two parallel fingers along +y, 0.05 apart; (mesh, finger axes)."""
    return shapes.hand_with_fingers(n_fingers=2, gap=0.05)


@pytest.fixture(scope="session")
def mannequin():
    """The bundled default model."""
    from skeletor_core.io import load_mesh

    return load_mesh(RESOURCES / "mannequin.obj")


@pytest.fixture(scope="session")
def mannequin_session():
    from skeletor_core.io import read_sketch

    return read_sketch(RESOURCES / "mannequin.sketch.json")


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
