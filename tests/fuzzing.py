"""Structure-aware fuzzing of ``skeletor-rig``'s input files (issue 14, part 2).

Each case takes a real input (a shared sketch session, a pose for its rig,
the model it was drawn on, in any of the loader's formats) and mutates it
the way a broken exporter, a hand edit, a truncated download or a hostile
file would: a field deleted, retyped or set to an extreme, a list emptied,
repeated or nested deeply, numbers scaled far out, a stroke of thousands
of points, bytes truncated or flipped, face indices off by one.  It then
runs the command (in-process: :func:`skeletor_core.cli.main`) with every
output asked for and checks the promise of the exit-code contract:

* the exit status is 0 or 2;
* with 2, stderr is exactly one line, ``skeletor-rig: ...``;
* no traceback, ever;
* no new file unless the status is 0;
* the case ends within a time bound.

:func:`generate` makes the cases from a seed (case ``i`` of a seed is
always the same), :func:`run_case` runs one.  ``tests/core/test_fuzz.py``
runs a few hundred in CI; ``benchmarks/fuzz_inputs.py`` runs as many as
asked and prints the counts.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import random
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

#: Small shared models (2.8k-3.7k faces) and their sessions: cheap enough to rig often.
MODELS = ("15930", "11814", "9000")
STYLES = ("careful", "quick", "messy", "taps", "half")

#: Values a field may be set to, whatever it held.
INTERESTING = [None, True, False, 0, -1, 1, 3, 2 ** 31, 10 ** 30, -1e308, 1e308, 5e-324, 0.5,
               -0.0, "", "x", "NaN", "bone", "joint", [], {}, [0], [0, 0], [0, 0, 0],
               [[0, 0]], {"a": 1}, [1e308, -1e308], "\u00e9\u0000"]
#: Factors numbers are scaled by.
FACTORS = [0.0, -1.0, 1e-12, 1e-6, 1e6, 1e12, 1e300, 3.0]


@dataclass
class Case:
    """One fuzz case: the files of its folder and the command line (names in that folder)."""

    index: int
    kind: str          # "sketch", "pose" or "mesh"
    what: str          # the mutation, for a failure message
    files: dict        # name -> bytes
    argv: list         # file names are resolved in the case's folder


@dataclass
class Outcome:
    case: Case
    code: int | None
    stderr: str
    new_files: list
    seconds: float
    problems: list = field(default_factory=list)


class CaseTimeout(BaseException):
    """Raised in a case that runs past its time bound (not an Exception: nothing catches it)."""


# --------------------------------------------------------------------------- seeds


@dataclass
class Seeds:
    """The real inputs the cases mutate: per model its OBJ bytes, its other formats and
    its sessions (parsed JSON)."""

    meshes: dict    # model -> {ext: bytes}
    sessions: dict  # model -> list of (style, dict)


def load_seeds(data_root: Path, models=MODELS) -> Seeds:
    import trimesh

    meshes, sessions = {}, {}
    for m in models:
        obj = (data_root / "rignet" / f"{m}_remesh.obj").read_bytes()
        tm = trimesh.load(data_root / "rignet" / f"{m}_remesh.obj", process=False, force="mesh")
        formats = {".obj": obj}
        for ext in (".ply", ".stl", ".off", ".glb"):
            data = tm.export(file_type=ext[1:])
            formats[ext] = data.encode() if isinstance(data, str) else bytes(data)
        meshes[m] = formats
        sessions[m] = []
        for style in STYLES:
            p = data_root / "rignet" / "sketches" / f"{m}.{style}.sketch.json"
            if p.exists():
                d = json.loads(p.read_text())
                d.pop("mesh", None)
                sessions[m].append((style, d))
    return Seeds(meshes=meshes, sessions=sessions)


# --------------------------------------------------------------------------- mutations


def _paths(node, prefix=()):
    """Every (path, value) in a JSON tree, the root included."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _get(node, path):
    for k in path:
        node = node[k]
    return node


def _set(root, path, value):
    if not path:
        return value
    _get(root, path[:-1])[path[-1]] = value
    return root


def _scale(node, factor):
    if isinstance(node, bool):
        return node
    if isinstance(node, (int, float)):
        try:
            return node * factor
        except OverflowError:
            return math.copysign(1e308, node)
    if isinstance(node, list):
        return [_scale(v, factor) for v in node]
    if isinstance(node, dict):
        return {k: _scale(v, factor) for k, v in node.items()}
    return node


def mutate_json(doc, rng: random.Random, kind: str):
    """A structure-aware mutation of a parsed JSON document: ``(text or bytes, what)``."""
    doc = copy.deepcopy(doc)
    op = rng.choice(["replace", "replace", "delete", "repeat", "scale", "scale", "add",
                     "nest", "domain", "domain", "domain", "text"])
    paths = [p for p, _ in _paths(doc)]
    path = rng.choice(paths)
    where = ".".join(map(str, path)) or "(root)"
    if op == "replace":
        value = copy.deepcopy(rng.choice(INTERESTING))
        doc = _set(doc, path, value)
        what = f"{where} = {json.dumps(value)[:40]}"
    elif op == "delete" and path:
        parent = _get(doc, path[:-1])
        del parent[path[-1]]
        what = f"delete {where}"
    elif op == "repeat":
        lists = [p for p in paths if isinstance(_get(doc, p), list) and _get(doc, p)]
        if not lists:
            return mutate_json(doc, rng, kind)
        p = rng.choice(lists)
        lst = _get(doc, p)
        times = rng.choice([2, 10, 60, 300])
        item = lst[rng.randrange(len(lst))]
        lst.extend(copy.deepcopy(item) for _ in range(times))
        what = f"repeat an item of {'.'.join(map(str, p)) or '(root)'} x{times}"
    elif op == "scale":
        factor = rng.choice(FACTORS)
        doc = _set(doc, path, _scale(_get(doc, path), factor))
        what = f"{where} * {factor:g}"
    elif op == "add":
        target = _get(doc, path)
        if isinstance(target, dict):
            target[rng.choice(["extra", "kind", "mirror", "format", "points"])] = \
                copy.deepcopy(rng.choice(INTERESTING))
            what = f"add a field to {where}"
        elif isinstance(target, list):
            target.insert(rng.randrange(len(target) + 1), copy.deepcopy(rng.choice(INTERESTING)))
            what = f"insert into {where}"
        else:
            return mutate_json(doc, rng, kind)
    elif op == "nest":
        depth = rng.choice([50, 900, 5000, 100000])
        inner = json.dumps(_get(doc, path))
        doc = _set(doc, path, "__NEST__")
        text = json.dumps(doc).replace('"__NEST__"', "[" * depth + inner + "]" * depth, 1)
        return text, f"nest {where} {depth} deep"
    elif op == "domain":
        return (_domain(doc, rng, kind) if kind == "sketch" else _domain_pose(doc, rng))
    else:
        return mutate_text(json.dumps(doc).encode(), rng)
    return json.dumps(doc), what


def _domain(doc, rng: random.Random, _kind):
    """Mutations that know the sketch format: strokes and cameras."""
    strokes = doc.get("strokes") or []
    if not strokes:
        return json.dumps(doc), "no strokes"
    i = rng.randrange(len(strokes))
    s = strokes[i]
    cam = s.get("camera", {})
    op = rng.choice(["long", "far", "one", "taps", "kinds", "up", "eye", "persp", "window",
                     "many", "empty", "mirror"])
    if op == "long":
        n = rng.choice([2000, 20000, 60000])
        pts = s["points"]
        x, y = pts[0]
        walk = [[x + 0.05 * k * math.cos(k / 50.0), y + 0.05 * k] for k in range(n)]
        s["points"] = walk
        what = f"stroke {i}: {n} points"
    elif op == "far":
        a, b = rng.choice([([0, 0], [1e7, 1e7]), ([-1e12, 300], [1e12, 300]),
                           ([1e300, 1e300], [-1e300, -1e300]), ([400, 300], [400, 300])])
        s["points"] = [a, b]
        what = f"stroke {i}: from {a} to {b}"
    elif op == "one":
        s["points"] = s["points"][:1]
        what = f"stroke {i}: one point"
    elif op == "taps":
        for t in strokes:
            t["points"] = t["points"][:1]
        what = "every stroke one point"
    elif op == "kinds":
        s["kind"] = rng.choice(["joint", "move", "remove", "bone", "tap", 3])
        what = f"stroke {i}: kind {s['kind']!r}"
    elif op == "up":
        d = [f - p for f, p in zip(cam.get("focal_point", [0, 0, 0]),
                                   cam.get("position", [0, 0, 1]))]
        cam["view_up"] = d
        what = f"stroke {i}: view_up along the view"
    elif op == "eye":
        cam["position"] = cam.get("focal_point")
        what = f"stroke {i}: camera at its focal point"
    elif op == "persp":
        cam["parallel_projection"] = False
        cam["view_angle"] = rng.choice([179.999, 1e-9, 180, 0])
        what = f"stroke {i}: perspective {cam['view_angle']}"
    elif op == "window":
        cam["window_size"] = rng.choice([[1, 1], [0, 600], [10 ** 9, 10 ** 9], [800.7, 600.2]])
        what = f"stroke {i}: window {cam['window_size']}"
    elif op == "many":
        times = rng.choice([20, 100])
        rng2 = random.Random(rng.random())
        extra = []
        for _ in range(times):
            t = copy.deepcopy(rng2.choice(strokes))
            dx, dy = rng2.gauss(0, 5), rng2.gauss(0, 5)
            t["points"] = [[x + dx, y + dy] for x, y in t["points"]]
            extra.append(t)
        strokes.extend(extra)
        what = f"{times} jittered copies of strokes"
    elif op == "empty":
        doc["strokes"] = []
        what = "no strokes"
    else:
        doc["mirror"] = rng.choice([True, "yes", 1])
        what = f"mirror {doc['mirror']!r}"
    return json.dumps(doc), what


def _domain_pose(doc, rng: random.Random):
    drags = doc.get("drags") or [{"joint": 1, "target": [0, 0, 0]}]
    d = drags[rng.randrange(len(drags))]
    op = rng.choice(["joint", "target", "many", "pivot"])
    if op == "joint":
        d["joint"] = rng.choice([0, 10 ** 6, -1, 2.5, "hips", "", "no such joint", True])
        what = f"drag joint {d['joint']!r}"
    elif op == "target":
        d["target"] = rng.choice([[1e308, 0, 0], [0, 0, 0], [1e-300, 0, 0], [1, 2], "up"])
        what = f"drag target {d['target']!r}"
    elif op == "many":
        doc["drags"] = drags * rng.choice([50, 500])
        what = f"{len(doc['drags'])} drags"
    else:
        d["joint"] = 0
        what = "drag the root"
    doc["drags"] = doc.get("drags", drags)
    return json.dumps(doc), what


def mutate_text(data: bytes, rng: random.Random):
    """A byte-level mutation: truncate, flip, splice non-finite tokens, garbage."""
    op = rng.choice(["truncate", "flip", "tokens", "garbage", "empty", "bom"])
    if op == "truncate" and data:
        k = rng.randrange(len(data))
        return data[:k], f"truncated at byte {k}"
    if op == "flip" and data:
        b = bytearray(data)
        for _ in range(rng.choice([1, 5, 50])):
            b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b), "bytes flipped"
    if op == "tokens":
        text = data.decode("utf-8", "replace")
        for tok in ("NaN", "Infinity", "-Infinity", "1e999", "9" * 500):
            text = text.replace("0.", tok + "0.", 1) if rng.random() < 0.5 else text
        return text.encode(), "non-finite tokens"
    if op == "garbage":
        return data + bytes(rng.randrange(256) for _ in range(64)), "garbage appended"
    if op == "bom":
        return b"\xef\xbb\xbf" + data, "byte-order mark"
    return b"", "empty file"


def mutate_obj(data: bytes, rng: random.Random):
    """A mutation of an OBJ that knows its lines: vertices, faces, indices."""
    lines = data.decode("utf-8", "replace").splitlines()
    vs = [i for i, line in enumerate(lines) if line.startswith("v ")]
    fs = [i for i, line in enumerate(lines) if line.startswith("f ")]
    op = rng.choice(["coord", "index", "drop", "faces", "polygon", "text", "only", "dup"])
    if op == "coord" and vs:
        i = rng.choice(vs)
        parts = lines[i].split()
        parts[rng.randrange(1, len(parts))] = rng.choice(["nan", "inf", "-inf", "1e308", "abc",
                                                          "", "1e-320", "1e31"])
        lines[i] = " ".join(parts)
        what = f"line {i + 1}: {lines[i][:40]}"
    elif op == "index" and fs:
        i = rng.choice(fs)
        parts = lines[i].split()
        parts[rng.randrange(1, len(parts))] = rng.choice(["0", "-1", str(len(vs) + 1), "-99999",
                                                          str(2 ** 40), "x", "1/0/1", "1//"])
        lines[i] = " ".join(parts)
        what = f"line {i + 1}: {lines[i][:40]}"
    elif op == "drop":
        k = rng.choice([1, 10, len(lines) // 2])
        drop = set(rng.sample(range(len(lines)), min(k, len(lines))))
        lines = [line for j, line in enumerate(lines) if j not in drop]
        what = f"{len(drop)} lines dropped"
    elif op == "faces" and fs:
        lines = [line for line in lines if not line.startswith("f ")]
        what = "no faces"
    elif op == "polygon" and fs:
        i = rng.choice(fs)
        n = rng.choice([1, 2, 40])
        idx = [str(rng.randrange(1, len(vs) + 1)) for _ in range(n)]
        lines[i] = "f " + " ".join(idx)
        what = f"line {i + 1}: a face of {n} vertices"
    elif op == "only" and vs:
        lines = [lines[i] for i in vs]
        what = "vertices only"
    elif op == "dup" and fs:
        lines = lines + [lines[i] for i in fs]
        what = "every face twice"
    else:
        out, what = mutate_text(data, rng)
        return out, what
    return ("\n".join(lines) + "\n").encode(), what


# --------------------------------------------------------------------------- cases


def _pose_for(session) -> dict:
    """A plausible pose for a session's rig: two drags of low joint indices."""
    return {"format": "skeletor-pose/1",
            "drags": [{"joint": 2, "target": [0.3, 0.5, 0.1]},
                      {"joint": 4, "target": [-0.2, 0.8, 0.0]}]}


def generate(seeds: Seeds, count: int, seed: int = 0, mix=(0.5, 0.2, 0.3),
             full_rig: float = 0.25) -> list:
    """``count`` cases: ``mix`` the shares of sketch, pose and mesh mutations; a share
    ``full_rig`` of the sketch and mesh cases runs the whole rig with every output, the
    rest stop after the sketch stage (the cheap part of the input contract)."""
    cases = []
    models = sorted(seeds.meshes)
    for i in range(count):
        rng = random.Random(f"{seed}/{i}")
        model = rng.choice(models)
        style, session = rng.choice(seeds.sessions[model])
        r = rng.random()
        kind = "sketch" if r < mix[0] else "pose" if r < mix[0] + mix[1] else "mesh"
        mesh_name, mesh_bytes = "model.obj", seeds.meshes[model][".obj"]
        sketch = json.dumps(session).encode()
        pose = None
        full = rng.random() < full_rig
        if kind == "sketch":
            text, what = mutate_json(session, rng, "sketch")
            sketch = text.encode() if isinstance(text, str) else text
            what = f"{model}.{style}: {what}"
        elif kind == "pose":
            text, what = mutate_json(_pose_for(session), rng, "pose")
            pose = text.encode() if isinstance(text, str) else text
            what = f"{model}.{style} pose: {what}"
            full = True
        else:
            ext = rng.choice([".obj", ".obj", ".obj", ".ply", ".stl", ".off", ".glb"])
            data = seeds.meshes[model][ext]
            data, what = (mutate_obj(data, rng) if ext == ".obj" else mutate_text(data, rng))
            mesh_name, mesh_bytes = f"model{ext}", data
            what = f"{model}{ext}: {what}"
        files = {mesh_name: mesh_bytes, "s.sketch.json": sketch}
        argv = [mesh_name, "--sketch", "s.sketch.json", "--report", "out/report.json"]
        if pose is not None:
            files["p.pose.json"] = pose
            argv += ["--pose", "p.pose.json", "--posed", "out/posed.obj"]
        if full:
            argv += ["--out", "out/rig.glb"]
        else:
            argv += ["--until", "sketch"]
        cases.append(Case(index=i, kind=kind, what=what, files=files, argv=argv))
    return cases


# --------------------------------------------------------------------------- running


class Memo:
    """Caches that make a few hundred in-process cases cheap: a mesh file read before
    (same bytes) is not loaded again, and the same mesh and session are not rigged
    again (pose cases share their rig).  Installed around :func:`run_case` calls."""

    def __init__(self):
        self.meshes, self.rigs = {}, {}

    @contextlib.contextmanager
    def installed(self):
        import hashlib

        from skeletor_core import io as skio
        from skeletor_core import pipeline

        real_load, real_rig = skio.load_mesh_detailed, pipeline.rig

        def load(path):
            key = hashlib.sha1(Path(path).read_bytes()).hexdigest() + os.path.splitext(path)[1]
            if key not in self.meshes:
                self.meshes[key] = real_load(path)
            return self.meshes[key]

        def rig(mesh, session, *args, **kwargs):
            strokes = tuple((s.kind, json.dumps(s.camera.to_dict()), s.points.tobytes())
                            for s in session.strokes)
            key = (id(mesh), strokes, bool(session.mirror), repr(args),
                   repr(sorted(kwargs.items())))
            if key not in self.rigs:
                self.rigs[key] = real_rig(mesh, session, *args, **kwargs)
            return self.rigs[key]

        skio.load_mesh_detailed, pipeline.rig = load, rig
        try:
            yield self
        finally:
            skio.load_mesh_detailed, pipeline.rig = real_load, real_rig


@contextlib.contextmanager
def _time_bound(seconds: float):
    def expired(signum, frame):
        raise CaseTimeout(f"still running after {seconds:g} s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_case(case: Case, folder: Path, time_bound: float = 120.0) -> Outcome:
    """Run one case in ``folder`` (created; the case's files written there) and judge it."""
    from skeletor_core import cli

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "out").mkdir(exist_ok=True)
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    before = {p.relative_to(folder) for p in folder.rglob("*")}
    argv = [str(folder / a) if ("." in a and not a.startswith("-")) else a for a in case.argv]
    err, out = io.StringIO(), io.StringIO()
    code, problems = None, []
    t = time.perf_counter()
    try:
        with _time_bound(time_bound), contextlib.redirect_stderr(err), \
                contextlib.redirect_stdout(out):
            code = cli.main(argv)
    except CaseTimeout as exc:
        problems.append(f"hang: {exc}")
    except SystemExit as exc:  # argparse
        code = exc.code if isinstance(exc.code, int) else 2
    except Exception as exc:  # noqa: BLE001 - what the command let through is the finding
        problems.append(f"a traceback ({type(exc).__name__}: {str(exc)[:100]})")
    seconds = time.perf_counter() - t
    new = sorted(str(p) for p in {p.relative_to(folder) for p in folder.rglob("*")} - before)
    stderr = err.getvalue()
    if code not in (0, 2) and not problems:
        problems.append(f"exit status {code}")
    if code == 2 and len(stderr.strip().splitlines()) != 1:
        problems.append(f"{len(stderr.strip().splitlines())} lines on stderr")
    if code == 2 and not stderr.startswith("skeletor-rig: "):
        problems.append("the message does not start with 'skeletor-rig: '")
    if "Traceback" in stderr:
        problems.append("a traceback")
    if code != 0 and new:
        problems.append(f"left {', '.join(new)}")
    if code == 0 and "out/report.json" not in new:
        problems.append("exit 0 without the report")
    return Outcome(case=case, code=code, stderr=stderr, new_files=new, seconds=seconds,
                   problems=problems)
