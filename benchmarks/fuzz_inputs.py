"""Benchmark: fuzz skeletor-rig's input files with as many cases as asked (tests/fuzzing.py).

Structure-aware mutations of the shared sessions (RigNet 15930, 11814, 9000 in
five styles), of poses for their rigs and of their models (OBJ, PLY, STL, OFF,
GLB), each run in-process with every output asked for, and checked against the
exit-code contract: status 0 or 2, one line on stderr with 2, no traceback, no
file left behind unless 0, within the time bound.  Prints the counts per kind
and outcome, every case that breaks the contract (with its seed and index, to
replay it), the CPU and wall time and the slowest cases.

Run from the project root:
    python benchmarks/fuzz_inputs.py [--cases 2000] [--seed 1] [--time-bound 120]
    python benchmarks/fuzz_inputs.py --isolate 3   # each case in its own process, <= 3 GB
CI runs 300 cases of seed 14 (tests/core/test_fuzz.py).
"""

from __future__ import annotations

import argparse
import collections
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests import fuzzing  # noqa: E402
from tests.conftest import SHARED_DATA  # noqa: E402


def isolated(case, folder: Path, time_bound: float, gigabytes: float):
    """:func:`fuzzing.run_case` in a child process under a memory limit; its outcome.

    The child loads ``tests/fuzzing.py`` by its path and ``skeletor_core`` from
    ``PYTHONPATH``, so the same cases can be run against another checkout's code.
    """
    import json
    import pickle
    import subprocess

    folder.mkdir(parents=True, exist_ok=True)
    spec = folder.parent / f"{folder.name}.case"
    spec.write_bytes(pickle.dumps(vars(case)))
    script = (
        "import importlib.util, json, pickle, resource, sys\n"
        f"limit = int({gigabytes} * 2 ** 30)\n"
        "resource.setrlimit(resource.RLIMIT_AS, (limit, limit))\n"
        "s = importlib.util.spec_from_file_location('fuzzing', sys.argv[4])\n"
        "fuzzing = importlib.util.module_from_spec(s)\n"
        "sys.modules['fuzzing'] = fuzzing\n"
        "s.loader.exec_module(fuzzing)\n"
        "case = fuzzing.Case(**pickle.loads(open(sys.argv[1], 'rb').read()))\n"
        "o = fuzzing.run_case(case, __import__('pathlib').Path(sys.argv[2]), float(sys.argv[3]))\n"
        "print(json.dumps({'code': o.code, 'stderr': o.stderr, 'new': o.new_files,\n"
        "                  'seconds': o.seconds, 'problems': o.problems}))\n")
    t = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-c", script, str(spec), str(folder),
                               str(time_bound), str(ROOT / "tests" / "fuzzing.py")],
                              capture_output=True, text=True, timeout=time_bound + 60,
                              cwd=folder, check=False)
    except subprocess.TimeoutExpired:
        return fuzzing.Outcome(case, None, "", [], time.perf_counter() - t,
                               [f"hang: killed after {time_bound + 60:g} s"])
    try:
        d = json.loads(proc.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return fuzzing.Outcome(case, proc.returncode, proc.stderr, [], time.perf_counter() - t,
                               [(f"the process died (status {proc.returncode}): "
                                 f"{proc.stderr.strip()[-200:]!r}")])
    return fuzzing.Outcome(case, d["code"], d["stderr"], d["new"], d["seconds"], d["problems"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--time-bound", type=float, default=120.0,
                    help="seconds a case may take before it counts as a hang")
    ap.add_argument("--first", type=int, default=0, help="skip the cases before this index")
    ap.add_argument("--no-memo", action="store_true",
                    help="load and rig every case from scratch (slower; for code older than "
                         "the fuzzer, whose pipeline the memo does not know)")
    ap.add_argument("--isolate", type=float, metavar="GB", default=None,
                    help="run each case in its own process with at most this much memory "
                         "(an address-space limit): a case that needs more, or is killed, "
                         "counts as breaking the contract")
    args = ap.parse_args(argv)
    if not (SHARED_DATA / "rignet" / "sketches").exists():
        print(f"shared data not found at {SHARED_DATA} (set SKELETOR_SHARED_DATA)")
        return 1
    seeds = fuzzing.load_seeds(SHARED_DATA)
    cases = fuzzing.generate(seeds, args.cases, seed=args.seed)[args.first:]
    counts = collections.Counter()
    broken, times = [], []
    wall, cpu = time.perf_counter(), time.process_time()
    import contextlib

    memo = contextlib.nullcontext() if args.no_memo else fuzzing.Memo().installed()
    with tempfile.TemporaryDirectory() as tmp, memo:
        for case in cases:
            folder = Path(tmp) / f"case{case.index}"
            out = (isolated(case, folder, args.time_bound, args.isolate) if args.isolate
                   else fuzzing.run_case(case, folder, args.time_bound))
            counts[case.kind, out.code] += 1
            times.append((out.seconds, case.index, case.what))
            if out.problems:
                broken.append(out)
                print(f"BROKEN seed {args.seed} case {case.index} ({case.kind}: {case.what}): "
                      f"{'; '.join(out.problems)}; stderr {out.stderr.strip()[:300]!r}",
                      flush=True)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter() - wall
    cpu = time.process_time() - cpu + children.ru_utime + children.ru_stime
    print(f"{len(cases)} cases (seed {args.seed}): {len(broken)} break the contract")
    for kind in ("sketch", "pose", "mesh"):
        row = {code: n for (k, code), n in counts.items() if k == kind}
        other = sum(row.values()) - row.get(0, 0) - row.get(2, 0)
        print(f"  {kind:6s} {sum(row.values()):5d} cases: exit 0 x{row.get(0, 0)}, "
              f"exit 2 x{row.get(2, 0)}, other x{other}")
    print(f"CPU {cpu:.1f} s, wall {wall:.1f} s ({cpu / max(len(cases), 1) * 1000:.0f} ms CPU "
          "per case)")
    for seconds, index, what in sorted(times)[-5:][::-1]:
        print(f"  slowest: case {index} {seconds:.1f} s  {what[:80]}")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
