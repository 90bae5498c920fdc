"""Comparison of the time integrators (docs/integrators.md): accuracy, energy, Newton, wall time.

    python benchmarks/integrators.py table       # the comparison table (P1, P3, P4, right-angle)
    python benchmarks/integrators.py long        # P4 to 100 revolutions, right-angle to t = 100,
                                                 # spin-up to t = 60, for every integrator
    python benchmarks/integrators.py order       # convergence orders, incl. rho_inf = 0 and 0.5
    python benchmarks/integrators.py starts      # Newmark's two Newton starts under ringing accelerations
    python benchmarks/integrators.py all         # everything (about 15 minutes on one core)

Every run uses a fixed step (``max_cuts=0``): a Newton failure is reported as such.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

import gebeam as gb
from gebeam.integrators import EnergyMomentum, GeneralizedAlpha, Newmark

sys.path.insert(0, os.path.dirname(__file__))
import integrator_problems as P  # noqa: E402

SCHEMES = {
    "newmark": lambda: Newmark(),
    "generalized_alpha(0.8)": lambda: GeneralizedAlpha(rho_inf=0.8),
    "generalized_alpha(0.5)": lambda: GeneralizedAlpha(rho_inf=0.5),
    "energy_momentum": lambda: EnergyMomentum(),
}


def run(model, t_end, dt, integ, every=1):
    t = time.perf_counter()
    try:
        r = gb.solve_dynamic(model, t_end, dt, integ, sections=False, max_cuts=0, output_every=every)
        failed = None
    except gb.ConvergenceError as exc:
        r, failed = exc.result, exc.time
    return r, time.perf_counter() - t, failed


def energy_measures(r, t_quiet):
    """(drift after t_quiet relative to the energy then, balance error relative to the peak)."""
    E = r.total_energy
    i = int(np.searchsorted(r.t, t_quiet + 1e-9))  # first step with no load
    drift = float(np.max(np.abs(E[i:] - E[i])) / E[i]) if i < E.size else float("nan")
    balance = float(np.max(np.abs(E - (r.external_work - r.damping_work))) / np.max(E))
    return drift, balance


# (name, builder, t_end, dt, node set, t after which no load acts, reference step divisor)
TABLE = [
    ("P1 damped cantilever, h = 0.25", P.p1_damped_cantilever, 30.0, 0.25, "beam.end", np.inf, 10),
    ("P3 follower load, h = 0.02", lambda: P.p3_cantilever(True), 10.0, 0.02, "beam.end", np.inf, 10),
    ("P4 flying beam EI = 500, h = 0.1", P.p4_flying_beam, 15.0, 0.1, "beam.end", 2.5, 10),
    ("right-angle cantilever, h = 0.05", P.right_angle_cantilever, 30.0, 0.05, "frame.end", 2.0, 10),
]


def table():
    rows = []
    for title, build, t_end, dt, tip, t_quiet, div in TABLE:
        model = build()
        ref, _, _ = run(model, t_end, dt / div, Newmark(), every=div)
        L = float(np.ptp(ref.X, axis=0).max())
        for name, make in SCHEMES.items():
            r, wall, failed = run(model, t_end, dt, make())
            n = min(r.t.size, ref.t.size)
            assert np.allclose(r.t[:n], ref.t[:n])
            err = float(np.max(np.abs(r.x[:n, r.nodes(tip)] - ref.x[:n, ref.nodes(tip)])) / L)
            drift, balance = energy_measures(r, t_quiet)
            its = float(np.mean(r.newton_iterations))
            rows.append((title, name, err, drift, balance, its, wall, failed))
            print(f"| {title} | {name} | {err:.2e} | "
                  f"{'-' if not np.isfinite(drift) else f'{drift:.1e}'} | {balance:.1e} | {its:.2f} | "
                  f"{wall:.1f} | {'' if failed is None else f'fails at t = {failed:.4g}'} |", flush=True)
    return rows


def _fail(failed):
    return "" if failed is None else f", FAILS at t = {failed:.4g}"


def long_runs():
    print("\nP4, 100 revolutions (one takes about 6 s): energy and angular momentum drift after the")
    print("pulse, linear momentum error against the trapezoidal impulse 8 (2.5 + h/2)")
    for EI, dt in ((500.0, 0.1), (250.0, 0.5)):
        model = P.p4_flying_beam(EI)
        for name, make in SCHEMES.items():
            r, wall, failed = run(model, 2.5 + 600.0, dt, make(), every=max(1, int(round(1.0 / dt))))
            i = int(np.searchsorted(r.t, 2.5 + 1e-9))
            E, H = r.total_energy, r.angular_momentum
            if i >= E.size:
                print(f"  EI = {EI:g}, h = {dt:g}, {name}: fails at t = {failed:.4g}", flush=True)
                continue
            imp = 8.0 * (2.5 + dt / 2)
            dE = np.max(np.abs(E[i:] - E[i])) / E[i]
            dH = np.max(np.linalg.norm(H[i:] - H[i], axis=1)) / np.linalg.norm(H[i])
            dp = np.max(np.abs(r.linear_momentum[i:] - [imp, 0, 0])) / imp
            print(f"  EI = {EI:g}, h = {dt:g}, {name}: to t = {r.t[-1]:g}, energy drift {dE:.2e}, "
                  f"angular momentum drift {dH:.2e}, linear momentum error {dp:.1e}, "
                  f"Newton {np.mean(r.newton_iterations):.2f}/step, {wall:.0f} s{_fail(failed)}", flush=True)
    print("\nright-angle cantilever, h = 0.05 to t = 100: energy after the load (t = 2) and at the end")
    model = P.right_angle_cantilever()
    for name, make in SCHEMES.items():
        r, wall, failed = run(model, 100.0, 0.05, make(), every=20)
        E = r.total_energy
        i = int(np.searchsorted(r.t, 2.0 - 1e-9))
        dE = np.max(np.abs(E[i:] - E[i])) / E[i]
        print(f"  {name}: E(2) = {E[i]:.4f}, min {E[i:].min():.4f}, max {E[i:].max():.4f}, "
              f"E(end) = {E[-1]:.4f}, t_end = {r.t[-1]:g}, drift {dE:.1e}, "
              f"Newton {np.mean(r.newton_iterations):.2f}/step, {wall:.0f} s{_fail(failed)}", flush=True)
    print("\nspin-up, h = 0.01 to t = 60: strain energy (max; max after t = 15), kinetic energy at the end")
    model = P.spin_up()
    rigid = 0.5 * 4.0**2 * (1.2 * 10.0**3 / 3 + 1.2e-3 * 10.0)
    for name, make in SCHEMES.items():
        r, wall, failed = run(model, 60.0, 0.01, make(), every=50)
        late = r.t > 15.0
        after = ""
        if late.any():
            after = (f", after 15: {r.strain_energy[late].max():.3f}, "
                     f"kinetic/rigid at the end {r.kinetic_energy[-1] / rigid:.5f}")
        print(f"  {name}: reached t = {r.t[-1]:g}{_fail(failed)}, strain energy max "
              f"{r.strain_energy.max():.3f}{after}, Newton {np.mean(r.newton_iterations):.2f}/step, "
              f"{wall:.0f} s", flush=True)


def orders():
    print("\nconvergence order on the nonlinear 3D cantilever (error at t = 2 vs a step T/2560 run)")
    model = P.nonlinear_3d()
    T = 2.0
    cases = dict(SCHEMES, **{"generalized_alpha(0)": lambda: GeneralizedAlpha(rho_inf=0.0)})
    for name, make in cases.items():
        ref, _, _ = run(model, T, T / 2560, make(), every=10**6)
        hs = np.array([T / 20, T / 40, T / 80, T / 160])
        errs = []
        for h in hs:
            r, _, _ = run(model, T, h, make(), every=10**6)
            errs.append(max(np.max(np.abs(r.x[-1] - ref.x[-1])) / 10.0, P.rotation_error(r.q[-1], ref.q[-1])))
        local = np.diff(np.log(errs)) / np.diff(np.log(hs))
        print(f"  {name}: errors {', '.join(f'{e:.2e}' for e in errs)}; local slopes "
              f"{', '.join(f'{s:.2f}' for s in local)}", flush=True)


def starts():
    """Newmark's Newton starts on a step whose previous angular accelerations ring (alternating in
    sign from node to node, 300 rad/s^2 about x and y, out of the plane of P4's motion), as the
    trapezoidal rule leaves the accelerations of unresolved modes: the iterations of each start
    alone (25 at most), and of the step with both (tests/test_dynamics.py checks the fallback)."""
    from gebeam.system import System

    print("\nNewmark's starts on P4 at t = 0.5 with ringing angular accelerations, h = 0.1")
    model = P.p4_flying_beam()
    nm = Newmark()
    clean = gb.solve_dynamic(model, t_end=0.5, dt=0.1, sections=False).final_state
    system = System(model.discretize())
    noisy = clean.copy()
    noisy.A += 300.0 * (-1.0) ** np.arange(system.n_nodes)[:, None] * np.array([1.0, 1.0, 0.0])
    settings = gb.NewtonSettings(max_iter=25)
    for k, label in ((0, "constant accelerations"), (1, "constant velocities")):
        s0 = noisy.copy()
        s0.aux["newmark_start"] = np.array([float(k)])
        gen = nm.predictors(system, s0, 0.1)
        first = next(gen)
        assert first[0] == k
        nm_one = Newmark()
        nm_one.predictors = lambda system, s0, h, first=first: iter([first])
        _, res, _ = nm_one.step(system, s0, s0.t + 0.1, settings)
        print(f"  {label} alone: converged {res.converged} in {res.iterations} iterations", flush=True)
    st, res, _ = nm.step(system, noisy, noisy.t + 0.1, settings)
    print(f"  both (acceleration start first): converged {res.converged}, {res.iterations} iterations in all, "
          f"next step starts with {'velocities' if st.aux['newmark_start'][0] else 'accelerations'}", flush=True)


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "table"
    if what in ("table", "all"):
        print("| problem | integrator | tip error / L | energy drift | energy balance | Newton its/step "
              "| wall s | |")
        print("|---|---|---|---|---|---|---|---|")
        table()
    if what in ("long", "all"):
        long_runs()
    if what in ("order", "all"):
        orders()
    if what in ("starts", "all"):
        starts()
