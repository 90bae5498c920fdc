"""Modal analysis benchmarks: ``python -m benchmarks.modal [--quick] [--json FILE]``.

  modes     the lowest 20 modes of the seed's P3 bar (benchmarks.cases) meshed with 10,000
            elements (quadratic and linear), against the time of 20 Newton iterations of the same
            mesh (its P3 Newmark run's assembly + solve per iteration, measured in the same process)
  campbell  a 50-point Campbell diagram of a 100-element blade (quadratic elements, 6 modes per
            speed: steady state, operators, quadratic eigenproblem, MAC tracking)

Best of ``--reps`` after a warm-up run (the kernels compiled or loaded first).  Not a timed test:
nothing here asserts a time.

OpenBLAS runs single-threaded here (``OPENBLAS_NUM_THREADS=1`` unless set): ARPACK's
orthogonalisations are BLAS-2 products over its Krylov basis, and on this shared 2-core machine
OpenBLAS's threads made them 3 times slower (the 10,000-element eigensolve 10.9 s against 3.9 s,
the Campbell diagram 22.5 s against 7.4 s); ``--blas-threads 0`` leaves OpenBLAS its default.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
if __name__ == "__main__" and "--blas-threads" not in " ".join(sys.argv):
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy loads OpenBLAS
elif __name__ == "__main__":
    n = sys.argv[sys.argv.index("--blas-threads") + 1]
    if n != "0":
        os.environ["OPENBLAS_NUM_THREADS"] = n

import gebeam as gb  # noqa: E402
from benchmarks.cases import gebeam_p3, p3_model  # noqa: E402
from gebeam.rotating import Rotation, blade, campbell  # noqa: E402


def best(fn, reps):
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def modes_case(n_elements, order, reps):
    model = p3_model(n_elements, order)
    gb.solve_modal(p3_model(10, order), n_modes=4)  # warm-up: kernels
    t_modes, m = best(lambda: gb.solve_modal(model, n_modes=20), reps)
    run = min((gebeam_p3(n_elements, order, n_steps=5) for _ in range(reps)),
              key=lambda r: r["per_element_iteration"])
    # assembly + residual + solve per Newton iteration (the compiled step loop's whole time per
    # iteration on small meshes, benchmarks.cases.gebeam_p3)
    per_iteration = run["assembly_solve_per_element_iteration"] * n_elements
    # frequencies of the two lowest bending modes against the Euler-Bernoulli cantilever's
    exact = 1.8751040687**2 * np.sqrt(9.82e5 / (61.7 * 10.0**4))
    return {"n_elements": n_elements, "order": order, "ndof": 6 * (order * n_elements + 1), "modes": 20,
            "modal_time": t_modes, "newton_iteration_time": per_iteration,
            "ratio_to_20_iterations": t_modes / (20 * per_iteration),
            "first_frequency_rel_error": float(abs(m.omega[0] - exact) / exact)}


def campbell_case(n_points, n_elements, reps):
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=3.0, GJ=1.0, rhoA=1.0, rhoI=(1e-6, 1e-6, 2e-6))
    model = gb.Model(beams=[blade("blade", 1.0, hub_radius=0.1, precone=0.05, n_elements=n_elements, order=2,
                                  section=sec)], supports=[gb.Clamped("blade.start")])
    speeds = np.linspace(0.0, 12.0, n_points)
    campbell(model, Rotation(), speeds[:2], n_modes=6)  # warm-up
    t, sw = best(lambda: campbell(model, Rotation(), speeds, n_modes=6), reps)
    return {"points": n_points, "n_elements": n_elements, "modes": 6, "wall": t,
            "min_mac": float(sw.mac[1:].min())}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="tiny sizes (checks that it runs)")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--json", default=str(HERE / "results-modal.json"))
    p.add_argument("--blas-threads", default="1", help="OpenBLAS threads (0: its default)")
    a = p.parse_args(argv)
    sizes = [(200, 2), (200, 1)] if a.quick else [(10000, 2), (10000, 1)]
    reps = 1 if a.quick else a.reps
    out = {"quick": a.quick, "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"), "modes": [],
           "campbell": None}
    print("| elements | order | DOFs | 20 modes [s] | Newton iteration [s] | modes / 20 iterations |")
    print("|---|---|---|---|---|---|")
    for n, order in sizes:
        r = modes_case(n, order, reps)
        out["modes"].append(r)
        print(f"| {n:,} | {order} | {r['ndof']:,} | {r['modal_time']:.3f} | {r['newton_iteration_time']:.4f} | "
              f"{r['ratio_to_20_iterations']:.2f} |")
    c = campbell_case(5 if a.quick else 50, 10 if a.quick else 100, reps)
    out["campbell"] = c
    print(f"\nCampbell diagram, {c['points']} speeds, {c['n_elements']} elements, {c['modes']} modes: "
          f"{c['wall']:.2f} s (smallest MAC between neighbouring points {c['min_mac']:.3f})")
    Path(a.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
