"""The cost of the strain-rate damping's kernel and of the rotating frame's terms in the
integrators' assembly, against the plain assembly of the same mesh, timed side by side in one run.

    python -m benchmarks.damping_frame [--reps 7]

One Newton evaluation of Newmark's step (residual and tangent: System.begin, internal_inertia,
external, finish) of a cantilever of 1,000 and 10,000 quadratic elements (condensed), at a moving
iterate: plain; with ``Damping(kind="stiffness")`` (its own element sweep, gebeam.kernels_damping);
in a rotating frame (gebeam.rotating.RotatingFrame, NumPy over the nodes and the band).  The
variants alternate, best of ``--reps``, kernels compiled first.  Writes
benchmarks/results-damping-frame.json.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def _setup(n, variant):
    import gebeam as gb
    from gebeam.rotating import RotatingFrame, Rotation
    from gebeam.system import System

    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.5, GJ=1.0, rhoA=1.0, rhoI=1e-4)
    damping = [gb.Damping(mu=1e-3, kind="stiffness")] if variant == "strain-rate damping" else []
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=n, order=2, section=sec)],
                     supports=[gb.Clamped("b.start")], damping=damping)
    system = System(model.discretize())
    if variant == "rotating frame":
        system.frame = RotatingFrame(system, Rotation(speed=3.0))
    rng = np.random.default_rng(0)
    s0 = system.initial_state()
    dx = 1e-3 * rng.normal(size=(system.n_nodes, 6))
    dx[system.fixed_by_node] = 0.0
    system.update(s0, dx)
    s0.v[:], s0.W[:] = rng.normal(size=(system.n_nodes, 3)), rng.normal(size=(system.n_nodes, 3))
    nm, h = gb.Newmark(), 1e-3
    st = s0.copy()
    system.update(st, 0.1 * dx)
    ca, cv = 1.0 / (nm.beta * h * h), nm.gamma / (nm.beta * h)

    def evaluate():
        D, _ = nm._kinematics(st, s0, h)
        system.begin()
        system.internal_inertia(st, D, ca, cv)
        system.external(st, 0.0)
        system.finish()

    return evaluate


VARIANTS = ("plain", "strain-rate damping", "rotating frame")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=7)
    args = p.parse_args(argv)
    out = {"note": "one Newmark evaluation (residual + tangent), ms, best of reps, variants alternating",
           "reps": args.reps, "cases": {}}
    for n in (1000, 10000):
        runs = {v: _setup(n, v) for v in VARIANTS}
        for f in runs.values():  # compile, warm
            f()
        best = dict.fromkeys(VARIANTS, np.inf)
        for _ in range(args.reps):
            for v, f in runs.items():
                t0 = time.perf_counter()
                f()
                best[v] = min(best[v], time.perf_counter() - t0)
        case = {v: 1e3 * best[v] for v in VARIANTS}
        case.update({f"{v} / plain": best[v] / best["plain"] for v in VARIANTS[1:]})
        out["cases"][f"{n} quadratic elements"] = case
        print(n, json.dumps(case))
    path = os.path.join(os.path.dirname(__file__), "results-damping-frame.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print("written", path)


if __name__ == "__main__":
    main()
