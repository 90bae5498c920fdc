"""Cost of the stability analyses (issue 17, part 8): ``python -m benchmarks.stability [--quick] [--json F]``.

  path      one arc-length step against one load step on the same mesh: a cantilever under a tip
            force to large deflection, quadratic elements, the same load increments; the arc-length
            step with and without the stability indicator (the extra factorisation at every
            converged point), per step and per Newton iteration
  buckling  the lowest 10 buckling modes of a 10,000-element column (quadratic elements, condensed)
            against 10 Newton iterations of that mesh (the target: at most their time)

Prints a markdown table and writes the numbers to JSON (default ``benchmarks/results-stability.json``).
Nothing here asserts a time (``--quick``: tiny sizes, to check that it runs).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import gebeam as gb  # noqa: E402


def cantilever(ne):
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0)
    beam = gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=ne, order=2, section=sec)
    return gb.Model(beams=[beam], supports=[gb.Clamped("b.start")],
                    loads=[gb.PointLoad("b.end", force=(0, -3.0, 0))])


def column(ne):
    sec = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=1.0, EI2=2.0, GJ=1.0)
    col = gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=ne, order=2, section=sec)
    return gb.Model(beams=[col], supports=[gb.Clamped("c.start")],
                    loads=[gb.PointLoad("c.end", force=(-1.0, 0, 0))])


def _best(reps, fn):
    best = None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        if best is None or dt < best[0]:
            best = (dt, out)
    return best


def path_vs_load_step(ne, n_steps, reps):
    model = cantilever(ne)
    gb.solve_static(cantilever(4), n_steps=2)  # kernels loaded or compiled before timing
    gb.solve_path(cantilever(4), max_steps=2)
    t_static, st = _best(reps, lambda: gb.solve_static(model, n_steps=n_steps))
    inc = 1.0 / n_steps
    # a fixed arc length (the first step's, from the same load increment) so that both make the
    # same number of comparable steps
    system = gb.System(model.discretize())
    state = system.initial_state()
    b0 = system.stiffness(state).factor().solve(system.load_vector(state).reshape(-1)).reshape(-1, 6)
    w2 = np.array([1.0 / system.disc.length**2] * 3 + [1.0] * 3)
    ds0 = inc * float(np.sqrt(np.sum(w2 * b0 * b0)))
    kw = dict(arc_length=ds0, max_arc_length=ds0, max_steps=3 * n_steps, max_load_factor=1.0)
    t_path, pa = _best(reps, lambda: gb.solve_path(model, **kw))
    t_path0, pa0 = _best(reps, lambda: gb.solve_path(model, critical_points=False, **kw))
    it_s, it_p, it_p0 = (int(np.sum(r.newton_iterations)) for r in (st, pa, pa0))
    n_s, n_p, n_p0 = st.newton_iterations.size, pa.newton_iterations.size, pa0.newton_iterations.size
    return {"elements": ne, "load_steps": n_s, "path_steps": n_p, "static_s": t_static, "path_s": t_path,
            "path_no_indicator_s": t_path0, "static_iterations": it_s, "path_iterations": it_p,
            "ratio_per_step": (t_path / n_p) / (t_static / n_s),
            "ratio_per_step_no_indicator": (t_path0 / n_p0) / (t_static / n_s),
            "ratio_per_iteration": (t_path / it_p) / (t_static / it_s),
            "ratio_per_iteration_no_indicator": (t_path0 / it_p0) / (t_static / it_s),
            "final_load_factor": float(pa.load_factor[-1])}


def buckling_vs_newton(ne, reps):
    model = column(ne)
    gb.solve_buckling(column(8), n_modes=3)  # warm-up
    t_buck, res = _best(reps, lambda: gb.solve_buckling(model, n_modes=10))
    # Newton iterations of the same mesh: a static step under a lateral tip load large enough for
    # several iterations; the time per iteration from its total
    sec = model.beams[0].section
    lateral = gb.Model(beams=[gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=ne, order=2, section=sec)],
                       supports=[gb.Clamped("c.start")], loads=[gb.PointLoad("c.end", force=(0, -2.0, 0))])
    t_st, st = _best(reps, lambda: gb.solve_static(lateral, n_steps=1))
    iters = int(np.sum(st.newton_iterations))
    per_iter = t_st / iters
    return {"elements": ne, "buckling_10_modes_s": t_buck, "newton_iteration_s": per_iter,
            "ratio_to_10_iterations": t_buck / (10 * per_iter),
            "factors": [float(f) for f in np.real(res.buckling_factors)]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.stability")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=str(HERE / "results-stability.json"))
    args = ap.parse_args(argv)
    reps = 1 if args.quick else 3
    sizes = [20] if args.quick else [100, 1000]
    path = [path_vs_load_step(ne, 4 if args.quick else 10, reps) for ne in sizes]
    buck = buckling_vs_newton(200 if args.quick else 10000, reps)
    print("| elements | load steps | path steps | path / load step | without the indicator | "
          "per Newton iteration | without the indicator |")
    print("|---|---|---|---|---|---|---|")
    for r in path:
        print(f"| {r['elements']} | {r['load_steps']} | {r['path_steps']} | {r['ratio_per_step']:.2f} | "
              f"{r['ratio_per_step_no_indicator']:.2f} | {r['ratio_per_iteration']:.2f} | "
              f"{r['ratio_per_iteration_no_indicator']:.2f} |")
    print()
    print(f"buckling, {buck['elements']} elements: lowest 10 modes {buck['buckling_10_modes_s']:.3f} s; "
          f"one Newton iteration {buck['newton_iteration_s']:.4f} s; ratio to 10 iterations "
          f"{buck['ratio_to_10_iterations']:.2f} (target <= 1)")
    Path(args.json).write_text(json.dumps({"quick": args.quick, "path": path, "buckling": buck}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
