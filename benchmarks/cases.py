"""The benchmark problems, run in gebeam (the peers' side is in :mod:`benchmarks.peers`).

P3 of the seed (Campos 1995): a cantilever L = 10, clamped at x = 0, EA = GA = 1.57e9,
EI = GJ = 9.82e5, rhoA = 61.7, rhoI = 3.86e-2 (a solid steel bar of 0.1 m diameter), dead tip load
1e4 sin(2t) along +y, in 3D (no plane constraints), Newmark beta = 1/4, gamma = 1/2, h = 0.01,
gebeam's default Newton settings (relative residual 1e-9 of the force scale).
"""

from __future__ import annotations

import time

import numpy as np

import gebeam as gb

L = 10.0
EA = GA = 1.57e9
EI = GJ = 9.82e5
RHO_A = 61.7
RHO_I = 3.86e-2
F0 = 1e4  # tip force amplitude, along +y: F0 sin(OMEGA t)
OMEGA = 2.0


def p3_model(n_elements: int, order: int = 1) -> gb.Model:
    """P3, dead load, 3D."""
    sec = gb.Section(EA=EA, GA1=GA, GA2=GA, EI1=EI, EI2=EI, GJ=GJ, rhoA=RHO_A,
                     rhoI=(RHO_I, RHO_I, 2 * RHO_I))
    beam = gb.Line("beam", (0, 0, 0), (L, 0, 0), n_elements=n_elements, order=order, section=sec)
    return gb.Model(beams=[beam], supports=[gb.Clamped("beam.start")],
                    loads=[gb.PointLoad("beam.end", force=(0, F0, 0), amplitude=gb.Sine(omega=OMEGA))])


def gebeam_p3(n_elements: int, order: int = 1, dt: float = 0.01, n_steps: int = 100,
              t_end: float | None = None, sections: bool = False) -> dict:
    """Run P3 in gebeam; times the time stepping alone (``wall``) and the set-up (mesh, band
    ordering) apart, like the peers' runs; ``timings`` is where the time stepping's time went
    (the result's ``info["timings"]``)."""
    t_end = dt * n_steps if t_end is None else t_end
    t0 = time.perf_counter()
    res = gb.solve_dynamic(p3_model(n_elements, order), t_end=t_end, dt=dt, sections=sections)
    total = time.perf_counter() - t0
    wall = float(res.info["wall_time"])
    steps = int(res.data["newton_iterations"].size)
    its = int(res.data["newton_iterations"].sum())
    tm = dict(res.info["timings"])
    return {"peer": "gebeam", "order": order, "n_elements": n_elements, "dt": dt, "n_steps": steps,
            "wall": wall, "setup": total - wall, "per_step": wall / steps, "newton_iterations": its,
            "per_element_iteration": wall / its / n_elements, "timings": tm,
            # the measure, "per element per Newton iteration (assembly and solve)": the
            # assembly of residual and tangent, the residuals evaluated alone (one per step, at
            # the converged state) and the linear solves; where the compiled step loop ran
            # (small meshes, gebeam.fast_march), which does not time them apart, its whole time
            "assembly_solve_per_element_iteration": (tm["assembly"] + tm["residual"] + tm["solve"]
                                                     + tm.get("compiled_loop", 0.0)) / its / n_elements,
            "compiled_steps": int(res.info.get("compiled_steps", 0)),
            "t": res.t, "tip_uy": res.history("beam.end", "uy"), "tip_ux": res.history("beam.end", "ux")}


def tip_error(run: dict, ref_t, ref_uy, t_end: float | None = None) -> float:
    """Largest |tip uy - reference| over the reference's times (in [0, t_end] if given, and up to
    the run's end), the run interpolated linearly onto them; inf for an unstable run (a peer's
    explicit run marks itself ``stable = False``) or a non-finite history."""
    ref_t, ref_uy = np.asarray(ref_t, dtype=float), np.asarray(ref_uy, dtype=float)
    if t_end is not None:
        keep = ref_t <= t_end + 1e-12
        ref_t, ref_uy = ref_t[keep], ref_uy[keep]
    if not run.get("stable", True) or not np.all(np.isfinite(run["tip_uy"])):
        return float("inf")
    keep = ref_t <= run["t"][-1] + 1e-12
    return float(np.max(np.abs(np.interp(ref_t[keep], run["t"], run["tip_uy"]) - ref_uy[keep])))


def gebeam_fastest_equal_accuracy(ref_t, ref_uy, tol: float = 0.01, t_end: float = 10.0) -> dict:
    """The fastest gebeam run of P3 to ``t_end`` whose tip deflection stays within ``tol`` of the
    reference: meshes of 2 to 10 quadratic elements, steps from 0.02 down.  A run counts only if
    the next smaller step on the same mesh is within ``tol`` too, so that a chance cancellation of
    the space and time errors (seen at coarse meshes and steps) is not taken for accuracy.  Each
    run is timed once (warm)."""
    steps = (0.02, 0.014, 0.01, 0.007, 0.005, 0.0035, 0.0025, 0.0018)
    tried = []
    best = None
    for n in (2, 3, 4, 5, 10):
        runs = []
        for dt in steps:
            try:
                run = gebeam_p3(n, 2, dt=dt, t_end=t_end)
            except gb.ConvergenceError:
                run = None
            err = tip_error(run, ref_t, ref_uy) if run is not None else np.inf
            tried.append({"n_elements": n, "order": 2, "dt": dt, "wall": run["wall"] if run else None,
                          "error": err})
            runs.append((run, err))
            if len(runs) >= 2 and runs[-1][1] <= tol and runs[-2][1] <= tol:
                cand = runs[-2][0]
                if best is None or cand["wall"] < best["wall"]:
                    best = cand
                break
    if best is None:
        raise RuntimeError(f"no gebeam run reached the accuracy {tol}: {tried}")
    return {**best, "error": tip_error(best, ref_t, ref_uy), "tried": tried}


def p3_reference(t_end: float = 10.0):
    """Converged P3 tip deflection on a 0.01 grid, and the estimated time error of its finer run.

    40 quadratic elements (space error about 1e-5 m: 20 and 40 elements differ by 3.8e-5 m at
    h = 0.00125), Richardson extrapolation of h = 0.0025 and 0.00125 in time (Newmark is second
    order: the extrapolated value's error is far below the h = 0.00125 run's, whose own error,
    |extrapolated - it|, is returned: measured 4.7e-4 m to t = 10, 5% of the 0.01 asked of the
    runs)."""
    coarse = gebeam_p3(40, 2, dt=0.0025, t_end=t_end)
    fine = gebeam_p3(40, 2, dt=0.00125, t_end=t_end)
    uc, uf = coarse["tip_uy"][::4], fine["tip_uy"][::8]
    return coarse["t"][::4], (4.0 * uf - uc) / 3.0, float(np.max(np.abs(uf - (4.0 * uf - uc) / 3.0)))
