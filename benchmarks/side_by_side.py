"""Two source trees of gebeam timed side by side in one run: fresh processes alternating, best of
``--reps``, the kernels JIT-compiled in both (``GEBEAM_JIT=1``, caches warmed first) so that the
comparison is of the code, not of the ahead-of-time build.

    python -m benchmarks.side_by_side BASE_TREE NEW_TREE [--reps 3]

Cases: the seed's P3 bar in 3D (benchmarks.cases), per step at 10 linear elements, assembly +
solve per element and Newton iteration at 1,000 and 10,000 quadratic and 10,000 linear elements,
and the warm wall time of the P1 and P3 examples' runs.  Prints each tree's best and the ratio
new / base.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CASES = {
    "P3 10 linear, ms per step": ("p3", 10, 1, 300, "per_step", 1e3),
    "P3 1,000 quadratic, us per element-iteration": ("p3", 1000, 2, 30, "assembly_solve_per_element_iteration", 1e6),
    "P3 10,000 quadratic, us per element-iteration": ("p3", 10000, 2, 10, "assembly_solve_per_element_iteration", 1e6),
    "P3 10,000 linear, us per element-iteration": ("p3", 10000, 1, 10, "assembly_solve_per_element_iteration", 1e6),
    "P1 example, s": ("example", "p1_damped_cantilever", 0, 0, "wall", 1.0),
    "P3 example (follower case), s": ("example", "p3_follower_vs_dead", 0, 0, "wall", 1.0),
}

CHILD = r"""
import json, sys, time
kind, a, b, c, key = sys.argv[1:6]
if kind == "p3":
    from benchmarks.cases import gebeam_p3
    gebeam_p3(int(a), int(b), n_steps=2)  # compile / load
    out = gebeam_p3(int(a), int(b), n_steps=int(c))[key]
else:
    import gebeam as gb
    from gebeam.examples import EXAMPLES, load_case
    model, analysis = load_case(EXAMPLES[a].cases[0])
    gb.run(model, analysis)
    t0 = time.perf_counter()
    gb.run(model, analysis)
    out = time.perf_counter() - t0
print(json.dumps(out))
"""


def _run(tree, case):
    env = dict(os.environ, GEBEAM_JIT="1", PYTHONPATH=os.pathsep.join([os.path.join(tree, "src"), os.getcwd()]))
    kind, a, b, c, key, _ = case
    out = subprocess.run([sys.executable, "-c", CHILD, kind, str(a), str(b), str(c), key], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("base")
    p.add_argument("new")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--json")
    args = p.parse_args(argv)
    rows = {}
    for name, case in CASES.items():
        best = {"base": float("inf"), "new": float("inf")}
        for _ in range(args.reps):
            for which in ("base", "new"):
                best[which] = min(best[which], _run(getattr(args, which), case))
        scale = case[-1]
        rows[name] = {k: v * scale for k, v in best.items()} | {"ratio": best["new"] / best["base"]}
        r = rows[name]
        print(f"{name:50s} base {r['base']:9.4g}  new {r['new']:9.4g}  new/base {r['ratio']:.3f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
