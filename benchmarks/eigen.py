"""The eigensolver targets of issues 17 (part 8) and 18 (part 7), side by side in one run:
``python -m benchmarks.eigen [--base TREE] [--block] [--only CASE] [--reps 3] [--quick] [--phases] [--json F]``.

  buckling  the lowest 10 buckling modes of a 10,000-element column (benchmarks.stability's column:
            quadratic elements, condensed, 120,006 DOFs; ``gb.solve_buckling(model, n_modes=10)``)
            against 10 Newton iterations of that mesh
  modes     the lowest 20 vibration modes of the seed's P3 bar with 10,000 quadratic elements
            (benchmarks.cases; ``gb.solve_modal(model, n_modes=20)``) against 20 Newton
            iterations of that mesh

The eigen side is the whole call a user makes: the mesh, the System, the operators' assembly, the
factorisation and the eigensolve.  A Newton iteration is what ``integrators.Static.solve_step``
does per iteration on the same System (same model, mesh and element order): one assembly of
residual and tangent (``begin``, ``internal``, ``external``, ``finish``) and one solve
(``System.solve``: condensation, block band LU, back-substitution), at the model's reference state;
the configuration update (a few percent of an iteration) is left out, which makes the target no
easier.  The n iterations are timed as one block.  The mesh and the System's construction
(``gb.System(model.discretize())``), which the eigen side includes and the Newton side does not,
are timed apart as well, and a second ratio leaves them out (best eigen minus best set-up).

Each measurement runs in a fresh process (``GEBEAM_JIT=1``, kernels compiled or loaded by a
warm-up on a small and on the measured mesh first), eigen and Newton alternating inside it, best of
``--reps`` each; with ``--base TREE`` (a source tree of gebeam, e.g. a worktree of the commit
before) the same measurements of that tree alternate with this one's, so that the ratios before
and after come from one run; ``--block`` adds this tree with the block eigensolver
(``eigensolver="block"``, gebeam.eigen).  OpenBLAS single-threaded (see benchmarks/modal.py).  Prints a
markdown table and writes the numbers to JSON (default ``benchmarks/results-eigen.json``).
``--phases`` also times the eigen call's phases (the functions listed in ``PHASES``, wrapped
in the child; those a tree lacks are left out) and prints them per tree: a breakdown of the same
runs, with the wrappers' small cost in them.  Nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys, time
import numpy as np
import gebeam as gb
from benchmarks.cases import p3_model
from benchmarks.stability import column

case, ne, reps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
kw = {"eigensolver": sys.argv[4]} if len(sys.argv) > 4 and sys.argv[4] else {}  # the tree's default where not given
PHASES = {}
if len(sys.argv) > 5:  # --phases: the wall time of the named functions inside the eigen call
    import functools, importlib
    def _wrap(owner, name, label):
        f = getattr(owner, name)
        @functools.wraps(f)
        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                PHASES[label] = PHASES.get(label, 0.0) + time.perf_counter() - t0
        setattr(owner, name, timed)
    for spec in sys.argv[5].split(","):
        path, name = spec.rsplit(".", 1)
        mod, _, cls = path.partition(":")
        owner = importlib.import_module(mod)
        owner = getattr(owner, cls) if cls else owner
        if hasattr(owner, name):
            _wrap(owner, name, (cls + "." if cls else "") + name)
if case == "buckling":
    make, n = column, 10
    def eig(model):
        return np.real(gb.solve_buckling(model, n_modes=n, **kw).buckling_factors)
else:
    make, n = (lambda k: p3_model(k, 2)), 20
    def eig(model):
        return gb.solve_modal(model, n_modes=n, **kw).omega
model = make(ne)
system = gb.System(model.discretize())
state = system.initial_state()

def newton_iterations():
    for _ in range(n):  # as integrators.Static.solve_step's evaluate(True) + system.solve()
        system.begin(True)
        system.internal(state, True)
        system.external(state, 0.0, 1.0, True)
        system.finish()
        system.solve()

eig(make(8)); newton_iterations()  # kernels compiled or loaded, memory touched
best = {"eigen": np.inf, "newton": np.inf, "setup": np.inf}
phases = {}
for _ in range(reps):
    PHASES.clear()
    t0 = time.perf_counter(); values = eig(model); dt = time.perf_counter() - t0
    if dt < best["eigen"]:
        best["eigen"], phases = dt, dict(PHASES)
    t0 = time.perf_counter(); newton_iterations(); best["newton"] = min(best["newton"], time.perf_counter() - t0)
    t0 = time.perf_counter(); gb.System(model.discretize()); dt = time.perf_counter() - t0
    best["setup"] = min(best["setup"], dt)
print(json.dumps(best | {"n": n, "ndof": system.ndof, "values": [float(v) for v in values]}
                 | ({"phases": phases} if len(sys.argv) > 5 else {})))
"""


# --phases: the functions timed inside the eigen call (module[:class].function; those a tree lacks
# are left out): the assemblies, the factorisations, the operators' set-up, the eigensolver and the
# results, so that a tree's eigen time can be read phase by phase (nested ones are included in
# their callers': _lanczos in _standard_pairs, CholeskyFactor.back in _standard_pairs)
PHASES = ",".join([
    "gebeam.model:Model.discretize", "gebeam.system:System.__init__", "gebeam.system:System.stiffness",
    "gebeam.system:System.update", "gebeam.linalg:Factorization.__init__", "gebeam.linalg:Factorization.cholesky",
    "gebeam.linalg:Factorization.solve", "gebeam.linalg:CholeskyFactor.factor", "gebeam.linalg:CholeskyFactor.solve",
    "gebeam.linalg:SystemMatrix.is_symmetric", "gebeam.linalg:SystemMatrix.symmetrize",
    "gebeam.linalg:SystemMatrix.ordered_csr", "gebeam.linalg:SystemMatrix.symmetric_difference_csr",
    "gebeam.linalg:SystemMatrix.__isub__", "gebeam.linalg:SystemMatrix.__imul__", "gebeam.system:System.matrix",
    "gebeam.buckling._standard_pairs", "gebeam.eigen._lanczos", "gebeam.linalg:CholeskyFactor.back",
    "gebeam.linalg:CholeskyFactor.forward", "gebeam.solver:Recorder.store"])


def _run(tree, case, ne, reps, eigensolver=None, phases=False):
    env = dict(os.environ, GEBEAM_JIT="1", OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "1"),
               PYTHONPATH=os.pathsep.join([str(Path(tree) / "src"), str(HERE.parent)]))
    extra = [eigensolver or ""] + ([PHASES] if phases else [])
    out = subprocess.run([sys.executable, "-c", CHILD, case, str(ne), str(reps)] + extra, env=env, capture_output=True,
                         text=True, check=True, cwd=str(HERE.parent))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.eigen", description=__doc__.splitlines()[0])
    p.add_argument("--base", help="a source tree of gebeam to measure alongside this one")
    p.add_argument("--reps", type=int, default=3, help="repetitions inside each process")
    p.add_argument("--runs", type=int, default=2, help="fresh processes per tree and case (best kept)")
    p.add_argument("--quick", action="store_true", help="tiny sizes (checks that it runs)")
    p.add_argument("--block", action="store_true",
                   help="also this tree with the block eigensolver (eigensolver=\"block\")")
    p.add_argument("--only", choices=("buckling", "modes"),
                   help="one case alone (default: both); the JSON keeps the other case's record")
    p.add_argument("--phases", action="store_true",
                   help="also time the eigen call's phases (the functions of PHASES; prints them per tree)")
    p.add_argument("--json", default=str(HERE / "results-eigen.json"))
    a = p.parse_args(argv)
    ne = 200 if a.quick else 10000
    reps, runs = (1, 1) if a.quick else (a.reps, a.runs)
    trees = {"this": (str(HERE.parent), None)} | ({"this, block": (str(HERE.parent), "block")} if a.block else {})
    trees |= {"base": (a.base, None)} if a.base else {}
    out = {"quick": a.quick, "elements": ne, "reps": reps, "runs": runs, "cases": {}}
    print("| case | tree | DOFs | eigen [s] | of which mesh + System [s] | n Newton iterations [s] | "
          "ratio (target <= 1) | without mesh + System |")
    print("|---|---|---|---|---|---|---|---|")
    for case in (a.only,) if a.only else ("buckling", "modes"):
        best = {}
        for _ in range(runs):
            for name, (tree, eigensolver) in trees.items():  # the trees alternate
                r = _run(tree, case, ne, reps, eigensolver, a.phases)
                b = best.setdefault(name, r)
                if r["eigen"] < b["eigen"] and "phases" in r:
                    b["phases"] = r["phases"]
                for k in ("eigen", "newton", "setup"):
                    b[k] = min(b[k], r[k])
        for name, b in best.items():
            b["ratio"] = b["eigen"] / b["newton"]
            b["ratio_without_setup"] = (b["eigen"] - b["setup"]) / b["newton"]
            print(f"| {case} {b['n']} modes | {name} | {b['ndof']:,} | {b['eigen']:.3f} | {b['setup']:.3f} | "
                  f"{b['newton']:.3f} | {b['ratio']:.2f} | {b['ratio_without_setup']:.2f} |", flush=True)
        if a.phases:
            for name, b in best.items():
                print(f"phases of {case}, {name} (its best eigen call of the run it was best in, ms): "
                      + ", ".join(f"{k} {1e3 * v:.1f}" for k, v in sorted(b.get("phases", {}).items(),
                                                                        key=lambda kv: -kv[1])), flush=True)
        out["cases"][case] = best
    if a.only and Path(a.json).exists():  # one case measured: the other's record kept, each with its run's settings
        kept = json.loads(Path(a.json).read_text())
        settings = kept.pop("settings", {})
        for case in kept.get("cases", {}):
            if case != a.only:
                settings.setdefault(case, {k: kept.get(k) for k in ("quick", "elements", "reps", "runs")})
        settings[a.only] = {k: out[k] for k in ("quick", "elements", "reps", "runs")}
        out = {**out, "cases": {**kept.get("cases", {}), **out["cases"]}, "settings": settings}
    Path(a.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
