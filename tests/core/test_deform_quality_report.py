"""The posing benchmark's report (``benchmarks/deform_quality.py``): a failed bend of an
artist rig whose LBS misses too is the artist's weights', reported apart and by name,
and still counted in the totals."""

from __future__ import annotations

import numpy as np

from benchmarks.deform_quality import ANGLES, FOLLOW, METHODS, summary


def _row(model, joint, angle, lbs, dqs, lap, kind="artist"):
    row = {"kind": kind, "model": model, "joint": joint, "angle": angle, "shown": "lbs",
           "frame_shown": "lbs"}
    for m, miss in zip(METHODS, (lbs, dqs, lap)):
        row[m] = {"pairs": 0, "dv": "-", "edge": 0.0, "miss": miss, "far": 0.0, "same": 0,
                  "out": 0, "move": 0.0}
    row["frame"] = dict(row["lbs"])
    return row


def test_artist_weight_failures_are_reported_apart_and_still_counted(capsys):
    rows = [
        # the weights blend the limb with its parent: LBS misses, and so do the others
        _row("rignet 1", "joint_3", 90.0, 0.17, 0.19, 0.17),
        # LBS follows; only dual quaternions miss: the deformer's own failure
        _row("rignet 1", "root", 135.0, 0.09, 0.11, 0.09),
        _row("rignet 1", "joint_5", 90.0, 0.01, 0.02, 0.03),
    ]
    assert FOLLOW == 0.1
    summary(rows, "artist")
    out = capsys.readouterr().out
    # the totals keep every failure
    assert "lbs: more pairs than LBS in 0/3 bends" in out
    assert "failed bends (miss > 0.1) 1/3" in out and "failed bends (miss > 0.1) 2/3" in out
    # the weights' failures apart, by deformer, and the bone named
    assert "in the artist's own weights" in out
    assert "LBS/DQS/Lap 1/1/1; the deformers' own (LBS follows): 0/1/0" in out
    assert "the bends the artist's weights fail: rignet 1 joint_3 90" in out
    assert "root 135" not in out.split("weights fail:")[1].splitlines()[0]

    # the tool's own rigs: every failure is the tool's, no artist line
    summary([_row("m", "knee", 90.0, 0.17, 0.19, 0.17, kind="pipeline")], "pipeline")
    out = capsys.readouterr().out
    assert "failed bends (miss > 0.1) 1/1" in out
    assert "artist" not in out


def test_a_bone_no_vertex_is_weighted_to_is_a_failed_bend_not_a_skipped_one(capsys):
    from benchmarks.deform_quality import rig_bends
    from skeletor_core.types import Skeleton
    from tests.core.deform.conftest import tube_rig

    rig = tube_rig(nodes=0)
    sk = rig.skeleton
    # a stub off the elbow, as 17364's head chain: a bone the skin gives no vertex
    sk = Skeleton(np.vstack([sk.positions, [[0.1, 0.1, 0.0]]]),
                  np.append(sk.parents, rig.elbow), ("end", "junction", "end", "end"),
                  np.zeros(4, dtype=np.int64), ("shoulder", "elbow", "hand", "stub"))
    rows = rig_bends("tube", "pipeline", rig.mesh, sk, rig.weights)
    stub = [r for r in rows if r.get("nothing")]
    assert [(r["joint"], r["angle"]) for r in stub] == [("elbow", a) for a in ANGLES]
    assert all(r[m]["miss"] == float("inf") for r in stub for m in METHODS)
    # the elbow's real bend is measured and follows
    hand = [r for r in rows if r["joint"] == "elbow" and not r.get("nothing")]
    assert len(hand) == len(ANGLES) and all(r["lbs"]["miss"] < FOLLOW for r in hand)
    summary(rows, "pipeline")
    out = capsys.readouterr().out
    bent = [r for r in rows if not r.get("rigid")]
    assert f"failed bends (miss > 0.1) {len(ANGLES)}/{len(bent)}" in out
    assert f"of them {len(ANGLES)} move no vertex at all" in out


def test_bones_left_out_for_want_of_a_blend_are_counted_and_named(capsys):
    rows = [_row("rignet 1", "joint_5", 90.0, 0.01, 0.02, 0.03),
            {"kind": "artist", "model": "rignet 1", "joint": "jaw", "rigid": True}]
    summary(rows, "artist")
    out = capsys.readouterr().out
    # the bent bones' figures leave the rigid one out, and a line says it is left out
    assert "1 bends; new pairs" in out
    assert "1 bones left out (not bent)" in out and "rignet 1 jaw" in out
