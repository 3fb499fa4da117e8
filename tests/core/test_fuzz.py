"""Fuzzing skeletor-rig's input files (tests/fuzzing.py): structure-aware mutations of the
shared sessions, of poses for their rigs and of their models in every mesh format.

Every case must end with status 0, or 2 and one line on stderr; never a traceback,
never a file left behind by a failed run, never past its time bound.  CI runs
CASES cases in CHUNKS chunks (spread over the test workers);
``benchmarks/fuzz_inputs.py`` runs as many as asked.
"""

from __future__ import annotations

import pytest

from tests import fuzzing
from tests.conftest import shared_data

CASES = 300
CHUNKS = 6
SEED = 14


@pytest.fixture(scope="module")
def seeds():
    shared_data("rignet", "sketches")
    return fuzzing.load_seeds(shared_data())


@pytest.fixture(scope="module")
def memo():
    return fuzzing.Memo()


@pytest.mark.parametrize("chunk", range(CHUNKS))
def test_fuzzed_inputs_keep_the_exit_code_contract(seeds, memo, chunk, tmp_path):
    cases = fuzzing.generate(seeds, CASES, seed=SEED)[chunk::CHUNKS]
    failures = []
    with memo.installed():
        for case in cases:
            outcome = fuzzing.run_case(case, tmp_path / f"case{case.index}", time_bound=300)
            if outcome.problems:
                failures.append(f"case {case.index} ({case.kind}: {case.what}): "
                                f"{'; '.join(outcome.problems)}; stderr: "
                                f"{outcome.stderr.strip()[:300]!r}")
    assert not failures, "\n".join(failures)


def test_the_cases_cover_every_kind_and_whole_rigs(seeds):
    """The generator is not trivial: sketch, pose and mesh mutations, all different, and
    a good share of them run the whole rig with every output."""
    cases = fuzzing.generate(seeds, CASES, seed=SEED)
    kinds = {c.kind for c in cases}
    assert kinds == {"sketch", "pose", "mesh"}
    assert len({c.what for c in cases}) > 0.8 * len(cases)
    assert sum("--until" not in c.argv for c in cases) > 0.2 * len(cases)  # whole rigs too


def test_a_part_no_end_of_it_reaches_keeps_the_contract(seeds, memo, tmp_path):
    """Found by ``fuzz_inputs.py --seed 22``: a model whose one polygon of 40 random
    corners becomes a part that one of its ends reaches no vertex of.  Its level sets
    were empty (an integer cast, then an empty argmin): exit 1, "internal error"."""
    case = fuzzing.generate(seeds, 25, seed=22)[24]
    with memo.installed():
        outcome = fuzzing.run_case(case, tmp_path / "case", time_bound=300)
    assert not outcome.problems, outcome.stderr
