"""The arc-length step of two source trees side by side in one run:
``python -m benchmarks.stability_side_by_side BASE_TREE NEW_TREE [--reps 5] [--elements 1000]``.

The case of ``benchmarks.stability`` (path): a cantilever under a tip force to large deflection,
quadratic elements, the path to load factor 1 at a fixed arc length, with the stability indicator
(``critical_points`` on: the tangent factorised at every converged point and its inertia counted)
and without it; and, in the same process, the load steps of the same mesh, so that each tree's
ratio of an arc-length step to a load step is of one process.  Fresh processes, the two trees
alternating, best of ``--reps``, CPU time of the process (one BLAS thread: the machine is
shared, and CPU time is what the code costs); the kernels JIT-compiled in both (``GEBEAM_JIT=1``,
warmed first).  Prints the table and writes ``benchmarks/results-stability-side-by-side.json``.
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
from benchmarks.stability import cantilever
ne, n_steps = int(sys.argv[1]), int(sys.argv[2])
gb.solve_static(cantilever(4), n_steps=2); gb.solve_path(cantilever(4), max_steps=2)  # compile / load
model = cantilever(ne)
system = gb.System(model.discretize())
state = system.initial_state()
b0 = system.stiffness(state).factor().solve(system.load_vector(state).reshape(-1)).reshape(-1, 6)
w2 = np.array([1.0 / system.disc.length**2] * 3 + [1.0] * 3)
ds0 = float(np.sqrt(np.sum(w2 * b0 * b0))) / n_steps
kw = dict(arc_length=ds0, max_arc_length=ds0, max_steps=3 * n_steps, max_load_factor=1.0)
out = {"file": gb.__file__}
for name, fn in (("static", lambda: gb.solve_static(model, n_steps=n_steps)),
                 ("path", lambda: gb.solve_path(model, **kw)),
                 ("path_no_indicator", lambda: gb.solve_path(model, critical_points=False, **kw))):
    t0 = time.process_time()
    r = fn()
    dt = time.process_time() - t0
    out[name] = {"s": dt, "steps": int(r.newton_iterations.size), "iterations": int(np.sum(r.newton_iterations))}
print(json.dumps(out))
"""


def _run(tree, ne, n_steps):
    env = dict(os.environ, GEBEAM_JIT="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([os.path.join(tree, "src"), os.getcwd()]))
    out = subprocess.run([sys.executable, "-c", CHILD, str(ne), str(n_steps)], env=env, capture_output=True,
                         text=True, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    if not os.path.realpath(r.pop("file")).startswith(os.path.realpath(tree)):  # the tree's gebeam, not another
        raise RuntimeError(f"the child did not import gebeam from {tree}")
    return r


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.stability_side_by_side")
    p.add_argument("base")
    p.add_argument("new")
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--elements", type=int, default=1000)
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--json", default=str(HERE / "results-stability-side-by-side.json"))
    a = p.parse_args(argv)
    trees = {"base": a.base, "new": a.new}
    runs = {k: [] for k in trees}
    for _ in range(a.reps):
        for k, tree in trees.items():  # alternating
            runs[k].append(_run(tree, a.elements, a.steps))
    best = {}
    for k, rs in runs.items():
        best[k] = {name: min(r[name]["s"] for r in rs) for name in ("static", "path", "path_no_indicator")}
        r0 = rs[0]
        best[k]["steps"] = {name: r0[name]["steps"] for name in ("static", "path", "path_no_indicator")}
        best[k]["iterations"] = {name: r0[name]["iterations"] for name in ("static", "path", "path_no_indicator")}
        st = best[k]["static"] / best[k]["steps"]["static"]
        for name in ("path", "path_no_indicator"):
            best[k][f"{name}_per_load_step"] = best[k][name] / best[k]["steps"][name] / st
    print(f"{a.elements} quadratic elements, best of {a.reps} (fresh processes, alternating)")
    print("| tree | load steps, s | path, s | path without the indicator, s | path step / load step | "
          "without the indicator |")
    print("|---|---|---|---|---|---|")
    for k, b in best.items():
        print(f"| {k} | {b['static']:.3f} | {b['path']:.3f} | {b['path_no_indicator']:.3f} | "
              f"{b['path_per_load_step']:.2f} | {b['path_no_indicator_per_load_step']:.2f} |")
    ratio = {name: best["new"][name] / best["base"][name] for name in ("static", "path", "path_no_indicator")}
    print(f"new / base: load steps {ratio['static']:.2f}, path {ratio['path']:.2f}, "
          f"without the indicator {ratio['path_no_indicator']:.2f}")
    Path(a.json).write_text(json.dumps({"elements": a.elements, "reps": a.reps, "best": best, "new_over_base": ratio,
                                        "runs": runs}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
