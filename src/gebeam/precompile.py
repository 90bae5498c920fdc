"""Compile every numba kernel into numba's cache before a batch of runs (``gebeam compile --jit``).

An installation normally runs the kernels built ahead of time (:mod:`gebeam.aot`) and compiles
nothing. Without that build (``GEBEAM_JIT=1``, ``GEBEAM_NO_AOT=1`` at install, no C compiler) a
first run on a machine compiles the kernels it needs (8 to 9 s for a Newmark run) and numba caches
them (``cache=True``): later processes load them in a few tenths of a second. Jobs started in
parallel on such an installation would each compile the same kernels; :func:`compile_kernels` does
it once, by running two small models through every compiled path: the static solver and the three
integrators, path-following, buckling and modes (the kept factorisations), linear and quadratic elements (a
group large enough to be condensed), dead and follower loads, damping (velocity and strain-rate), a
rotating frame, the stored outputs, and the compiled step loop (``gebeam.fast_march``).
``tests/test_precompile.py`` checks that the built-in examples then compile nothing.
"""

from __future__ import annotations

import time
from dataclasses import replace

__all__ = ["compile_kernels"]


def compile_kernels() -> float:
    """Run the small models (numba compiles or loads every kernel); returns the seconds taken."""
    import gebeam as gb
    from gebeam.integrators import INTEGRATORS, GeneralizedAlpha
    from gebeam.system import System

    t0 = time.perf_counter()
    sec = gb.Section(EA=1e4, GA1=5e3, GA2=5e3, EI1=10.0, EI2=12.0, GJ=8.0, rhoA=1.0, rhoI=(0.01, 0.012, 0.02))
    arm = gb.Line("arm", (0, 0, 0), (1, 0, 0), n_elements=System.CONDENSE_MIN_ELEMENTS, order=2, section=sec)
    mast = gb.Line("mast", (1, 0, 0), (1, 0.5, 0), n_elements=2, order=1, section=sec)
    model = gb.Model(beams=[arm, mast], supports=[gb.Clamped("arm.start")],
                     loads=[gb.PointLoad("mast.end", force=(0, 0, 0.01), moment=(0.001, 0, 0), follower=True),
                            gb.PointLoad("arm.end", force=(0, 0.01, 0))],
                     damping=[gb.Damping(mu=0.1, kind="linear"), gb.Damping(mu=0.1, kind="angular")])
    gb.solve_static(model, n_steps=1)
    # path-following and buckling: the kept factorisations (block LU, its solves and checks)
    gb.solve_path(model, max_steps=2, initial_increment=0.5)
    gb.solve_buckling(model, n_modes=2)
    # undamped modes: the stiffness' symmetry test and Lanczos on the kept factorisation
    gb.solve_modal(gb.Model(beams=[arm, mast], supports=[gb.Clamped("arm.start")]), n_modes=2)
    for integrator in INTEGRATORS.values():
        gb.solve_dynamic(model, t_end=0.02, dt=0.01, integrator=integrator())
    # the compiled step loop (gebeam.fast_march: one element group), condensed and not, and the
    # kernels it calls with the argument types it passes
    for order, condense in ((1, False), (2, False), (2, True)):
        beam = replace(arm, order=order, n_elements=3)
        one = replace(model, beams=[beam], loads=[replace(ld, nodes="arm.end") for ld in model.loads])
        system = System(one.discretize(), condense=condense)
        for integrator in (gb.Newmark(), GeneralizedAlpha()):
            gb.solve_dynamic(one, t_end=0.02, dt=0.01, integrator=integrator, system=system)
    # strain-rate damping (gebeam.kernels_damping) and a rotating frame (gebeam.kernels_frame)
    from gebeam.rotating import Rotation, solve_dynamic

    model.damping = [gb.Damping(mu=1e-3, kind="stiffness")]
    solve_dynamic(model, Rotation(speed=1.0), t_end=0.02, dt=0.01)
    return time.perf_counter() - t0
