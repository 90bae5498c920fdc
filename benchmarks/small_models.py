"""Small models fast (issue 19 part 5, issue 16 part 7): two source trees of gebeam side by side in
one run, fresh processes alternating, best of ``--reps``, the kernels JIT-compiled in both
(``GEBEAM_JIT=1``, caches warmed first), and Exudyn's P3 step in the same run.

    python -m benchmarks.small_models BASE_TREE NEW_TREE [--reps 5] [--json PATH] [--only NAME ...]

Cases: the seed's P3 bar in 3D (benchmarks.cases) per step at 10 linear and 10 quadratic elements
(300 steps, every step stored, as benchmarks.side_by_side); the seed's P4 case (the built-in example
p4_flying_beam: 5 quadratic elements, h = 0.1, 150 steps to t = 15, warm ``gb.run``) with its
shipped outputs and as a sweep runs it (sections off), and its compiled step loop alone
(``CompiledNewmark.run``'s own clock, us per step: the loop's arithmetic without the case's
set-up); the P1 and P3 examples' warm wall times;
Exudyn's P3 step at 10 elements (benchmarks.peers, its settings) when it imports.  Writes
``benchmarks/results-small-models.json`` and prints the rows of docs/performance.md's table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CASES = {
    "P3 10 linear, ms per step": ("p3", 10, 1, 300, 1e3),
    "P3 10 quadratic, ms per step": ("p3", 10, 2, 300, 1e3),
    "P4 case (150 steps, shipped outputs), ms": ("p4", 0, 0, 0, 1e3),
    "P4 case (150 steps, no sections, as a sweep), ms": ("p4", 1, 0, 0, 1e3),
    "P4 compiled loop (no sections), us per step": ("p4loop", 1, 0, 0, 1e6),
    "P1 example, s": ("example", "p1_damped_cantilever", 0, 0, 1.0),
    "P3 example (follower case), s": ("example", "p3_follower_vs_dead", 0, 0, 1.0),
}

CHILD = r"""
import json, sys, time
from dataclasses import replace
kind, a, b, c = sys.argv[1:5]
if kind == "p3":
    from benchmarks.cases import gebeam_p3
    gebeam_p3(int(a), int(b), n_steps=2)  # compile / load
    out = min(gebeam_p3(int(a), int(b), n_steps=int(c))["per_step"] for _ in range(3))
elif kind == "exudyn":
    from benchmarks.peers import exudyn_p3
    exudyn_p3(int(a), n_steps=2)
    out = min(exudyn_p3(int(a), n_steps=int(c))["per_step"] for _ in range(3))
else:
    import gebeam as gb
    import gebeam.fast_march as fm
    from gebeam.examples import EXAMPLES, load_case
    p4 = kind in ("p4", "p4loop")
    model, analysis = load_case(EXAMPLES["p4_flying_beam" if p4 else a].cases[0])
    if p4:
        analysis = replace(analysis, t_end=15.0, sections=a != "1")
    loops = []
    run = fm.CompiledNewmark.run
    def counted(self, *args, **kw):
        loops.append(self)
        return run(self, *args, **kw)
    fm.CompiledNewmark.run = counted
    gb.run(model, analysis)
    out = float("inf")
    for _ in range(5 if p4 else 1):
        loops.clear()
        t0 = time.perf_counter()
        res = gb.run(model, analysis)
        t = time.perf_counter() - t0
        if kind == "p4loop":  # the loop's own clock, per step
            t = sum(c.seconds for c in set(loops)) / res.data["newton_iterations"].size
        out = min(out, t)
print(json.dumps(out))
"""


def _run(tree, case):
    env = dict(os.environ, GEBEAM_JIT="1", PYTHONPATH=os.pathsep.join([os.path.join(tree, "src"), os.getcwd()]))
    kind, a, b, c, _ = case
    out = subprocess.run([sys.executable, "-c", CHILD, kind, str(a), str(b), str(c)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("base")
    p.add_argument("new")
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--json", default=os.path.join(os.path.dirname(__file__), "results-small-models.json"))
    p.add_argument("--only", nargs="*", help="run only the cases whose names start with these")
    args = p.parse_args(argv)
    rows = {}
    peer_case = ("exudyn", 10, 0, 300, 1e3)
    try:
        import exudyn  # noqa: F401
        have_exudyn = True
    except ImportError:
        have_exudyn = False
    for name, case in CASES.items():
        if args.only and not any(name.startswith(o) for o in args.only):
            continue
        best = {"base": float("inf"), "new": float("inf")}
        peer = float("inf")
        for _ in range(args.reps):
            for which in ("base", "new"):
                best[which] = min(best[which], _run(getattr(args, which), case))
            if have_exudyn and name.startswith("P3 10 linear"):
                peer = min(peer, _run(args.new, peer_case))
        scale = case[-1]
        rows[name] = {k: v * scale for k, v in best.items()} | {"speedup": best["base"] / best["new"]}
        if peer < float("inf"):
            rows[name] |= {"exudyn": peer * scale, "exudyn_over_new": peer / best["new"],
                           "exudyn_over_base": peer / best["base"]}
        r = rows[name]
        extra = f"  Exudyn {r['exudyn']:.4g} (Exudyn/new {r['exudyn_over_new']:.2f})" if "exudyn" in r else ""
        print(f"| {name} | {r['base']:.4g} | {r['new']:.4g} | {r['speedup']:.2f} |{extra}", flush=True)
    for name in ("P4 case (150 steps, shipped outputs), ms", "P4 case (150 steps, no sections, as a sweep), ms"):
        if name in rows:
            rows[name]["cases_per_second_2_workers"] = 2e3 / rows[name]["new"]
    rows["_meta"] = {"base": os.path.basename(os.path.normpath(args.base)), "reps": args.reps, "exudyn": have_exudyn,
                     "load_average": os.getloadavg(),
                     "note": "best of reps, fresh processes alternating, GEBEAM_JIT=1 in both trees"}
    with open(args.json, "w") as f:
        json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
