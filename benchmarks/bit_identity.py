"""Whether this tree computes what another tree computes, to the bit: ``python -m benchmarks.bit_identity --base TREE``.

In a fresh process of each tree (its ``src`` first on PYTHONPATH): every array of the Discretization
and the System of each built-in example's cases, of the P3 bar at 300 linear, 1,000 quadratic and
200 cubic elements, of the 500-element column and of three mixed models (section ranges by name
and by object, an arc, a polyline, two element orders, a point mass, lumped mass, gravity); then
every array of the results of each example's analysis (dynamic runs cut to 20 steps; with and
without section outputs) and 12 cases of the P4 EI study run as a sweep's worker runs them (one
System updated from case to case).  Prints every array that differs (dtype, shape or bytes) and
the count; exit status 1 if any does.  A check of refactorings that claim the same numbers (docs/
performance.md, section 13.1), not a test: it needs the other tree.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _flat(obj, path, out, depth=0):
    import numpy as np

    import gebeam as gb

    if isinstance(obj, np.ndarray):
        out[path] = (obj.dtype.str, obj.shape, obj.tobytes())
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _flat(v, f"{path}.{k}", out, depth + 1)
    elif isinstance(obj, (list, tuple)) and depth < 6:
        for i, v in enumerate(obj):
            _flat(v, f"{path}[{i}]", out, depth + 1)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, gb.Model) and depth < 6:
        for f in dataclasses.fields(obj):
            if f.name not in ("model", "mesh_key", "section_sets"):
                _flat(getattr(obj, f.name), f"{path}.{f.name}", out, depth + 1)
    elif isinstance(obj, (int, float, bool, str)):
        out[path] = repr(obj)


def _models():
    import gebeam as gb
    from benchmarks.cases import p3_model
    from benchmarks.stability import column
    from gebeam.examples import EXAMPLES
    from gebeam.io.model_file import load_model

    models = {f"{n}/{k}": load_model(c.model_file, list(c.overrides))[0]
              for n, ex in EXAMPLES.items() for k, c in enumerate(ex.cases)}
    models |= {"p3 300 linear": p3_model(300, 1), "p3 1000 quadratic": p3_model(1000, 2),
               "p3 200 cubic": p3_model(200, 3), "column 500": column(500)}
    s1 = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=2, EI2=3, GJ=1, rhoA=1.3, rhoI=(0.1, 0.2, 0.35))
    s2 = gb.Section(EA=2e4, GA1=1e4, GA2=1e4, EI1=5, EI2=3, GJ=1, rhoA=0.7,
                    rhoI=[[0.3, 0.01, 0], [0.01, 0.2, 0], [0, 0, 0.4]])
    for order in (1, 2, 3):
        a = gb.Line("a", (0, 0, 0), (1, 0, 0.2), n_elements=6, order=order, section="s1",
                    orientation=(0, 0.6, 0.8), section_ranges=[(1, 2, "s2"), (4, 4, s2)])
        b = gb.Arc("b", (1, 0, 0.2), (1, 0.7, 0.2), angle=1.2, normal=(0.3, 0, 1), n_elements=5,
                   order=4 - order, section="s1", section_ranges=[(0, 1, "s2")])
        c = gb.Polyline("c", [(1, 0, 0.2), (2, 0, 0.2), (2, 1, 0.5)], n_elements=[2, 3], order=order, section=s1)
        models[f"mixed {order}"] = gb.Model(
            beams=[a, b, c], sections={"s1": s1, "s2": s2}, supports=[gb.Clamped("a.start")],
            masses=[gb.PointMass("b.end", mass=0.4, J=(0.1, 0.1, 0.2))], lumped_mass=order == 2,
            loads=[gb.PointLoad("b.end", force=(0.5, -0.3, 2.0)), gb.Gravity(g=(0, 0, -9.81))])
    return models


def child(path):
    """In this process: every array of the set-up and of the runs, pickled to ``path``."""
    import numpy as np

    import gebeam as gb
    from benchmarks.sweep_overhead import _study
    from gebeam import study
    from gebeam.analysis import run
    from gebeam.examples import EXAMPLES
    from gebeam.io.model_file import load_model

    out = {}
    for name, m in _models().items():
        d = m.discretize()
        arrays = {}
        _flat(d, "disc", arrays)
        s = gb.System(d)
        for k, v in vars(s).items():
            if k != "disc" and not k.startswith("_W") and k != "_mesh_scales":  # work arrays made when used
                _flat(v, f"system.{k}", arrays)
        out[f"set-up {name}"] = arrays
    for name, ex in EXAMPLES.items():
        for k, c in enumerate(ex.cases):
            model, an = load_model(c.model_file, list(c.overrides))
            if an.kind == "dynamic":
                an.t_end = min(an.t_end, 20 * an.dt)
            for sections in (True, False):
                an.sections = sections
                r = run(model, an)
                arrays = {}
                _flat({key: np.asarray(v) for key, v in getattr(r, "data", {}).items()}, "data", arrays)
                for key in ("buckling_factors", "omega"):
                    if hasattr(r, key):
                        _flat(np.asarray(getattr(r, key)), key, arrays)
                fs = getattr(r, "final_state", None)
                if fs is not None:
                    _flat([fs.x, fs.q, fs.v, fs.a, fs.W, fs.A], "final_state", arrays)
                out[f"run {name}/{k} sections={sections}"] = arrays
    st = study.load_study(_study(Path(tempfile.mkdtemp()), 12, 3.0))
    for c in range(12):
        r = study.run_case(st.parts, st.case_overrides(c))
        arrays = {}
        _flat({k: np.asarray(v) for k, v in r["outputs"].items()} | {"it": np.asarray(r["newton_iterations"])},
              "case", arrays)
        out[f"sweep case {c}"] = arrays
    Path(path).write_bytes(pickle.dumps(out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bit_identity", description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=False, help="the other tree (its src is put on PYTHONPATH)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        child(a.child)
        return 0
    if not a.base:
        ap.error("--base TREE is required")
    got = {}
    with tempfile.TemporaryDirectory() as d:
        for tree, src in (("base", Path(a.base) / "src"), ("this", HERE.parent / "src")):
            f = Path(d) / f"{tree}.pkl"
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(src), str(HERE.parent)]))
            subprocess.run([sys.executable, "-m", "benchmarks.bit_identity", "--child", str(f)], cwd=HERE.parent,
                           env=env, check=True, capture_output=True)
            got[tree] = pickle.loads(f.read_bytes())
    bad = n = 0
    for item, arrays in got["base"].items():
        other = got["this"].get(item, {})
        for key in sorted(set(arrays) | set(other)):
            n += 1
            if arrays.get(key) != other.get(key):
                bad += 1
                print(f"differs: {item}: {key}")
    print(f"{len(got['base'])} set-ups and runs, {n} arrays and values compared: {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
