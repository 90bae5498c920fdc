"""Peer codes for the gebeam benchmarks: the seed problem P3 (dead-load case) in Exudyn and PyElastica.

The lead benchmark runner (``python -m benchmarks``) imports this module and calls the functions below next
to its own gebeam runs, so that every ratio is measured side by side in one process.  Importing the module
has no side effects: Exudyn and PyElastica are imported lazily inside the functions, and :func:`available`
tells which of them can be imported.

The problem (seed P3, dead load, 3D)
------------------------------------
Cantilever of length ``L = 10`` along +x, clamped at x = 0; section of a solid steel bar of 0.1 m diameter
with the shear correction folded into G (GA = EA)::

    EA = GA = 1.57e9,  EI (both bending axes) = 9.82e5,  GJ = 9.82e5,
    rhoA = 61.7,  rhoI = 3.86e-2 (each bending axis), polar 2 * 3.86e-2.

Tip load DEAD (fixed direction) along +y, ``F(t) = 1e4 sin(2 t)``; start at rest, straight; no damping.
Outputs: the tip displacement ``uy(t)`` and ``ux(t)``.  Reference values: first bending frequency
4.436 rad/s, static tip deflection at F = 1e4 is w/L = 0.30626.

Returned dictionaries
---------------------
Each run returns a dict with the keys ``peer``, ``n_elements``, ``dt``, ``n_steps``, ``wall`` (seconds of
the time integration only), ``per_step`` (= wall / n_steps), ``setup`` (seconds to build the model, not in
``wall``), ``newton_iterations`` (None for an explicit code), ``t``, ``tip_uy``, ``tip_ux`` (numpy arrays)
and a few peer-specific entries documented with each function.
"""

from __future__ import annotations

import contextlib
import io
import math
import time

import numpy as np

# the problem's data are gebeam's (benchmarks/cases.py), so both sides run the same problem
from .cases import EA, EI, F0, GA, GJ, OMEGA, RHO_A, RHO_I, tip_error
from .cases import L as LENGTH

# ---------------------------------------------------------------------------------------------------------
# Problem data (seed P3, dead-load case)
# ---------------------------------------------------------------------------------------------------------
RHO_I_POLAR = 2 * RHO_I
AREA = 7.85e-3             # solid bar of 0.1 m diameter (pi * 0.05**2, rounded as in the seed)
RECORD_INTERVAL = 0.01     # s, sampling of the PyElastica tip history

# Estimated with the seed values: first bending frequency and static large-deflection tip value
FIRST_FREQUENCY = 4.436    # rad/s
STATIC_TIP_W_OVER_L = 0.30626


def available() -> dict:
    """Which peers import in this interpreter: ``{"exudyn": bool, "pyelastica": bool}``."""
    found = {}
    for key, module in (("exudyn", "exudyn"), ("pyelastica", "elastica")):
        try:
            __import__(module)
            found[key] = True
        except Exception:  # noqa: BLE001 - any import failure means "not available"
            found[key] = False
    return found


def tip_force(t: float) -> float:
    """The dead tip force along +y, ``F0 sin(OMEGA t)``."""
    return F0 * math.sin(OMEGA * t)


# ---------------------------------------------------------------------------------------------------------
# Exudyn
# ---------------------------------------------------------------------------------------------------------
def exudyn_p3(n_elements: int, dt: float = 0.01, n_steps: int = 100, t_end: float | None = None,
              modified_newton: bool = True, newton_tolerance: float = 1e-10) -> dict:
    """P3 (dead load) in Exudyn with ``ObjectBeamGeometricallyExact`` elements, implicit trapezoidal Newmark.

    Model
        ``n_elements`` 2-node elements of ``ObjectBeamGeometricallyExact`` (Exudyn's 3D shear-deformable
        geometrically exact beam, SE(3) interpolation; 2 nodes per element is the only order Exudyn has,
        gebeam's P3 uses 3-node quadratic elements).  Nodes are ``NodeRigidBodyEP`` (position + Euler
        parameters, 7 coordinates and one normalisation constraint per node).  Lie-group nodes
        (``NodeRigidBodyRotVecLG``) would avoid the extra constraints, but with this Exudyn version
        (1.13.6) the implicit solver's Newton iteration stagnated in the first step with them (residual
        stuck at ~3 % of its initial value, with sparse or dense solver, Newmark or generalized-alpha),
        so Euler parameters are used.  Section (``exu.BeamSection``): ``stiffnessMatrix`` =
        diag(EA, GA, GA, GJ, EI, EI) (order: axial, two shears, torsion, two bendings, local x along the
        beam), ``inertia`` = diag(rhoI_polar, rhoI, rhoI), ``massPerLength`` = rhoA: the section stiffness
        and inertia of the seed are reproduced exactly.  Clamp: a ``GenericJoint`` with all 6 axes
        constrained between the ground and the first node.  Tip load: ``LoadForceVector`` on the last node
        in global (dead) direction, with a Python ``loadVectorUserFunction`` returning ``[0, F(t), 0]``.

    Solver settings (``exu.SimulationSettings().timeIntegration``)
        * ``generalizedAlpha.useNewmark = True``, ``newmarkBeta = 1/4``, ``newmarkGamma = 1/2``: the plain
          (undamped) trapezoidal Newmark rule, not generalized-alpha (``spectralRadius`` = 1 is also set,
          it is unused with useNewmark);
        * ``generalizedAlpha.useIndex2Constraints = True``: the clamp and Euler-parameter constraints are
          enforced at velocity level; with useNewmark this is exactly Exudyn's ``TrapezoidalIndex2`` solver
          (index-3 constraints need spectralRadius < 1 according to Exudyn's docs);
        * ``linearSolver.solverType = EigenSparse`` (sparse LU);
        * ``newton.useModifiedNewton = modified_newton`` (Exudyn's default True: the Jacobian is kept over
          iterations and steps while the contraction is good, refreshed otherwise; both give the same
          converged result, modified Newton is faster here);
        * Newton tolerance: ``newton.residualMode = 1`` (error = norm of the Newton increment) with
          ``relativeTolerance = absoluteTolerance = newton_tolerance`` (default 1e-10, i.e. 1e-11 of the beam
          length, the value of gebeam's increment criterion ``xtol``).  A residual criterion matching
          gebeam's ``rtol = 1e-9`` of the load (1e-5 N) is not reachable for finer meshes: Exudyn's residual
          has a round-off floor of about 4e-6 N at 10 elements, 1.4e-4 N at 100 and 5e-3 N at 1000
          (EA/le grows with n), the same reason gebeam falls back to its increment test.
        * ``adaptiveStep = False``: a non-converged step raises instead of being silently refined, so every
          run uses exactly ``n_steps`` steps of ``dt``.

    Only ``mbs.SolveDynamic`` is timed (``wall``); building and assembling the model is ``setup``.
    Exudyn's console output is switched off during the run.  Extra keys: ``jacobians`` (number of
    Jacobian evaluations/factorisations), ``setup``.
    """
    import exudyn as exu
    from exudyn.itemInterface import (
        GenericJoint,
        LoadForceVector,
        MarkerBodyRigid,
        MarkerNodeRigid,
        NodeRigidBodyEP,
        ObjectBeamGeometricallyExact,
        ObjectGround,
        SensorNode,
        VGenericJoint,
        VObjectBeamGeometricallyExact,
    )

    if t_end is not None:
        n_steps = int(round(t_end / dt))
    print_state = exu.config.printToConsole
    exu.config.printToConsole = False
    try:
        t_setup = time.perf_counter()
        system_container = exu.SystemContainer()
        mbs = system_container.AddSystem()

        section = exu.BeamSection()
        section.stiffnessMatrix = np.diag([EA, GA, GA, GJ, EI, EI])
        section.inertia = np.diag([RHO_I_POLAR, RHO_I, RHO_I])
        section.massPerLength = RHO_A

        element_length = LENGTH / n_elements
        nodes = [mbs.AddNode(NodeRigidBodyEP(referenceCoordinates=[k * element_length, 0, 0, 1, 0, 0, 0]))
                 for k in range(n_elements + 1)]
        for k in range(n_elements):
            mbs.AddObject(ObjectBeamGeometricallyExact(
                nodeNumbers=[nodes[k], nodes[k + 1]], length=element_length, sectionData=section,
                visualization=VObjectBeamGeometricallyExact(show=False)))

        ground = mbs.AddObject(ObjectGround())
        marker_ground = mbs.AddMarker(MarkerBodyRigid(bodyNumber=ground, localPosition=[0, 0, 0]))
        marker_root = mbs.AddMarker(MarkerNodeRigid(nodeNumber=nodes[0]))
        mbs.AddObject(GenericJoint(markerNumbers=[marker_ground, marker_root], constrainedAxes=[1] * 6,
                                   visualization=VGenericJoint(show=False)))

        marker_tip = mbs.AddMarker(MarkerNodeRigid(nodeNumber=nodes[-1]))

        def tip_load(mbs_, t, load_vector):
            return [0.0, tip_force(t), 0.0]

        mbs.AddLoad(LoadForceVector(markerNumber=marker_tip, loadVector=[0, F0, 0],
                                    loadVectorUserFunction=tip_load))
        sensor = mbs.AddSensor(SensorNode(nodeNumber=nodes[-1], storeInternal=True, writeToFile=False,
                                          outputVariableType=exu.OutputVariableType.Displacement))
        mbs.Assemble()

        settings = exu.SimulationSettings()
        integration = settings.timeIntegration
        integration.numberOfSteps = n_steps
        integration.endTime = n_steps * dt
        integration.adaptiveStep = False
        integration.verboseMode = 0
        integration.generalizedAlpha.useNewmark = True
        integration.generalizedAlpha.newmarkBeta = 0.25
        integration.generalizedAlpha.newmarkGamma = 0.5
        integration.generalizedAlpha.spectralRadius = 1.0
        integration.generalizedAlpha.useIndex2Constraints = True
        integration.newton.useModifiedNewton = modified_newton
        integration.newton.residualMode = 1
        integration.newton.relativeTolerance = newton_tolerance
        integration.newton.absoluteTolerance = newton_tolerance
        settings.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        settings.solution.file.write = False
        settings.solution.sensors.writePeriod = dt
        settings.show.globalTimers = False
        setup = time.perf_counter() - t_setup

        t_solve = time.perf_counter()
        mbs.SolveDynamic(settings, solverType=exu.DynamicSolverType.GeneralizedAlpha)
        wall = time.perf_counter() - t_solve

        counters = mbs.sys["dynamicSolver"].it
        data = np.asarray(mbs.GetSensorStoredData(sensor))
    finally:
        exu.config.printToConsole = print_state

    return {
        "peer": "exudyn", "n_elements": n_elements, "dt": dt, "n_steps": n_steps,
        "wall": wall, "per_step": wall / n_steps, "setup": setup,
        "newton_iterations": int(counters.newtonStepsCount), "jacobians": int(counters.newtonJacobiCount),
        "t": data[:, 0], "tip_uy": data[:, 2], "tip_ux": data[:, 1],
    }


# ---------------------------------------------------------------------------------------------------------
# PyElastica
# ---------------------------------------------------------------------------------------------------------
# Largest stable fraction of the Gershgorin step bound (see pyelastica_dt), checked on short runs with 10, 40
# and 160 elements (stable at 1.0; unstable at 1.03 with 10 elements).
PYELASTICA_SAFETY = 1.0


def pyelastica_dt(n_elements: int, safety: float = PYELASTICA_SAFETY) -> float:
    """Time step for PyElastica's PositionVerlet on P3: ``safety * 2 / omega_max``, rounded down so that
    the sampling interval ``RECORD_INTERVAL`` (0.01 s) is a whole number of steps.

    ``omega_max`` is a Gershgorin bound on the highest frequency of PyElastica's discretisation (nodes carry
    the translational mass rhoA*le, elements the rotary inertia rhoI*le): the larger row sum of the
    mass-normalised stiffness, for a node ``4 max(EA, GA)/(rhoA le^2)`` and for an element rotation
    ``(4 EI/le^2 + GA)/rhoI``, each plus the shear coupling of translation and rotation,
    ``2 GA/(le sqrt(rhoA rhoI))``.  The ``GA/rhoI`` term (an element rotating against its own shear
    spring) does not shrink with le: for this thick steel bar sqrt(GA/rhoI) = 2.0e5 rad/s, so even 10
    elements need dt of about 1e-5 s (explicit stability, dt < 2/omega_max for the Verlet scheme).
    Measured limits: stable at safety 1.0 for 10, 40 and 160 elements, unstable a few per cent above
    (the bound is within ~3 % of the true limit).
    """
    le = LENGTH / n_elements
    coupling = 2.0 * GA / (le * math.sqrt(RHO_A * RHO_I))
    omega2_node = 4.0 * max(EA, GA) / (RHO_A * le * le) + coupling
    omega2_rotation = (4.0 * max(EI, GJ / 2.0) / (le * le) + GA) / RHO_I + coupling
    dt_max = safety * 2.0 / math.sqrt(max(omega2_node, omega2_rotation))
    return RECORD_INTERVAL / math.ceil(RECORD_INTERVAL / dt_max)


def _pyelastica_build(n_elements: int, dt: float, record_every: int, clamp: str = "node"):
    """Build and finalize the PyElastica simulator for P3; returns (simulator, stepper, record dict).

    ``clamp="node"``: the rod spans [0, L] and ``OneEndFixedBC`` fixes node 0 and the director of element 0
    (PyElastica's usual cantilever).  Since the directors live at element centres, the root element
    cannot bend and the beam is in effect clamped at x = le/2: a first-order (1/n) error in the deflection.
    ``clamp="centre"``: the rod starts half an element behind the support, at x = -le/2 with
    le = L/(n - 1/2), so the fixed director of element 0 sits at x = 0 and the free length is L.
    """
    import elastica as ea

    class Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.CallBacks):
        pass

    class TipSineForce(ea.NoForces):
        """Dead force ``[0, F0 sin(OMEGA t), 0]`` on the last node (EndpointForces only ramps, not sines)."""

        def apply_forces(self, system, time=0.0):
            system.external_forces[1, -1] += F0 * math.sin(OMEGA * time)

    class TipRecorder(ea.CallBackBaseClass):
        """Stores time and tip displacement every ``step_skip`` steps."""

        def __init__(self, step_skip: int, record: dict):
            super().__init__()
            self.step_skip = step_skip
            self.record = record

        def make_callback(self, system, time, current_step: int):
            if current_step % self.step_skip == 0:
                self.record["t"].append(float(time))
                self.record["x"].append(system.position_collection[0, -1] - LENGTH)
                self.record["y"].append(system.position_collection[1, -1])

    radius = math.sqrt(AREA / math.pi)
    density = RHO_A / AREA
    if clamp == "node":
        start, rod_length = 0.0, LENGTH
    elif clamp == "centre":
        le = LENGTH / (n_elements - 0.5)
        start, rod_length = -0.5 * le, n_elements * le
    else:
        raise ValueError(f"clamp must be 'node' or 'centre', not {clamp!r}")
    rod = ea.CosseratRod.straight_rod(
        n_elements, start=np.array([start, 0.0, 0.0]), direction=np.array([1.0, 0.0, 0.0]),
        normal=np.array([0.0, 1.0, 0.0]), base_length=rod_length, base_radius=radius, density=density,
        youngs_modulus=EA / AREA, shear_modulus=GA / AREA)
    # PyElastica builds S = diag(27/28 G A, 27/28 G A, E A), B = diag(E I, E I, G 2I) and J = rho I le from a
    # circular section; overwrite them with the seed's section values (local d1, d2 in the section, d3 along
    # the rod), so that EA, GA, EI, GJ, rhoA, rhoI are reproduced exactly.
    rod.shear_matrix[...] = 0.0
    rod.bend_matrix[...] = 0.0
    for k, value in enumerate((GA, GA, EA)):
        rod.shear_matrix[k, k, :] = value
    for k, value in enumerate((EI, EI, GJ)):
        rod.bend_matrix[k, k, :] = value
    rod.mass_second_moment_of_inertia[...] = 0.0
    rod.inv_mass_second_moment_of_inertia[...] = 0.0
    for k, value in enumerate((RHO_I, RHO_I, RHO_I_POLAR)):
        rod.mass_second_moment_of_inertia[k, k, :] = value * rod.rest_lengths
        rod.inv_mass_second_moment_of_inertia[k, k, :] = 1.0 / (value * rod.rest_lengths)

    simulator = Simulator()
    simulator.append(rod)
    simulator.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    simulator.add_forcing_to(rod).using(TipSineForce)
    record = {"t": [], "x": [], "y": []}
    simulator.collect_diagnostics(rod).using(TipRecorder, step_skip=record_every, record=record)
    simulator.finalize()
    return simulator, ea.PositionVerlet(), record


def _pyelastica_steps(simulator, stepper, dt: float, n_steps: int, t0: float = 0.0) -> float:
    """``n_steps`` PositionVerlet steps (what ``elastica.integrate`` does, without its progress bar/print)."""
    t = np.float64(t0)
    dt = np.float64(dt)
    for _ in range(n_steps):
        t = stepper.step(simulator, t, dt)
    return float(t)


def pyelastica_p3(n_elements: int, t_end: float = 10.0, dt: float | None = None,
                  safety: float = PYELASTICA_SAFETY, clamp: str = "centre") -> dict:
    """P3 (dead load) in PyElastica: ``CosseratRod``, ``OneEndFixedBC``, explicit ``PositionVerlet``.

    Model
        ``elastica.CosseratRod.straight_rod`` with ``n_elements`` elements along +x (normal +y), radius
        sqrt(A/pi) and density rhoA/A (so the nodal masses are rhoA*le); the stiffness matrices and the
        rotary inertia PyElastica derives from a circular section (with its 27/28 shear factor and G*2I
        torsion) are overwritten by the seed's EA, GA, EI, GJ and rhoI (see ``_pyelastica_build``).  Clamp:
        ``OneEndFixedBC`` on node 0 and the director of element 0 (``clamp`` "node": PyElastica's usual
        cantilever, in effect clamped at x = le/2, first-order error; "centre": the rod starts half an
        element behind the support so the fixed director sits at x = 0, see ``_pyelastica_build``; the
        default, because with "node" PyElastica needs ~32x more elements for 0.01 m: errors over t in [0, 2]
        of 1.49, 0.81, 0.42, 0.21, 0.11, 0.054 m for n = 10 ... 320, against 0.020 and 0.0042 m for n = 10
        and 20 with "centre").
        Tip load: a small ``NoForces`` subclass adding ``F0 sin(OMEGA t)`` along global +y on the last node (dead load;
        ``EndpointForces`` only supports a linear ramp).  No damping: the symplectic PositionVerlet is
        stable without it below its step limit, and none of PyElastica's dampers was needed.

    Time step
        ``dt`` defaults to :func:`pyelastica_dt` ``(n_elements, safety)``, the largest stable step found
        (``safety`` = 1: the Gershgorin bound 2/omega_max itself); it is made a divisor of the 0.01 s sampling
        interval.  An unstable run is reported with ``"stable": False`` (non-finite or > L tip motion).

    ``wall`` times the stepping loop only; building/finalizing the simulator and a 5-step warm-up on a
    separate copy (numba compilation) are ``setup``.  The tip is sampled every 0.01 s (``t``, ``tip_uy``,
    ``tip_ux``).  ``newton_iterations`` is None (explicit).
    """
    if dt is None:
        dt = pyelastica_dt(n_elements, safety)
    n_steps = int(round(t_end / dt))
    record_every = max(1, int(round(RECORD_INTERVAL / dt)))

    t_setup = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        warm_sim, warm_stepper, _ = _pyelastica_build(n_elements, dt, record_every, clamp)
        _pyelastica_steps(warm_sim, warm_stepper, dt, 5)
        simulator, stepper, record = _pyelastica_build(n_elements, dt, record_every, clamp)
    setup = time.perf_counter() - t_setup

    t_run = time.perf_counter()
    with np.errstate(all="ignore"):
        _pyelastica_steps(simulator, stepper, dt, n_steps)
    wall = time.perf_counter() - t_run

    tip_uy = np.asarray(record["y"])
    tip_ux = np.asarray(record["x"])
    stable = bool(np.all(np.isfinite(tip_uy)) and np.all(np.abs(tip_uy) < LENGTH)
                  and np.all(np.abs(tip_ux) < LENGTH))
    return {
        "peer": "pyelastica", "n_elements": n_elements, "dt": dt, "n_steps": n_steps,
        "wall": wall, "per_step": wall / n_steps, "setup": setup, "newton_iterations": None,
        "stable": stable, "clamp": clamp, "t": np.asarray(record["t"]), "tip_uy": tip_uy, "tip_ux": tip_ux,
    }


def pyelastica_fastest_equal_accuracy(reference_t, reference_uy, tol: float = 0.01, t_end: float = 10.0,
                                      element_counts=(10, 20, 40, 80, 160, 320), budget: float = 120.0,
                                      safety: float = PYELASTICA_SAFETY, clamp: str = "centre") -> dict:
    """The cheapest PyElastica run whose tip deflection is within ``tol`` (absolute, metres) of a reference.

    For each element count in ``element_counts`` (ascending), the run uses the largest stable step
    (:func:`pyelastica_dt` with ``safety``; if that run turns out unstable it is retried once at half the
    safety); the step error of Verlet at the stability limit is far below ``tol``, so the mesh decides the
    accuracy and the first count that meets ``tol`` is the fastest (a finer mesh costs more per step and
    needs a smaller or equal step).  The search stops there.  Before each full run a 200-step calibration
    estimates its wall time (``clamp`` as in :func:`pyelastica_p3`); a run estimated above ``budget``
    seconds is skipped (recorded with ``"skipped": True``) and the search ends.

    Returns the chosen run's dict (see :func:`pyelastica_p3`) with ``"error"`` added and ``"tried"``: a
    list of ``{"n", "dt", "wall", "error"}`` for every run (``wall`` is the estimate for skipped ones).
    If no run meets ``tol``, the most accurate run is returned with ``"met_tol": False``.
    """
    tried = []
    best = None
    for n in element_counts:
        run = None
        for factor in (1.0, 0.5):
            dt = pyelastica_dt(n, safety * factor)
            calibration = pyelastica_p3(n, t_end=200 * dt, dt=dt, clamp=clamp)
            estimate = calibration["per_step"] * t_end / dt
            if estimate > budget:
                tried.append({"n": n, "dt": dt, "wall": estimate, "error": None, "skipped": True})
                break
            run = pyelastica_p3(n, t_end=t_end, dt=dt, clamp=clamp)
            run["error"] = tip_error(run, reference_t, reference_uy, t_end)
            tried.append({"n": n, "dt": dt, "wall": run["wall"], "error": run["error"], "skipped": False})
            if run["stable"]:
                break
        if run is None or tried[-1].get("skipped"):
            break
        if best is None or run["error"] < best["error"]:
            best = run
        if run["error"] <= tol:
            break
    if best is None:
        return {"peer": "pyelastica", "met_tol": False, "tried": tried}
    best = dict(best)
    best["met_tol"] = best["error"] <= tol
    best["tried"] = tried
    return best


# ---------------------------------------------------------------------------------------------------------
# Own check (not used by the benchmark runner)
# ---------------------------------------------------------------------------------------------------------
if __name__ == "__main__":
    print("available:", available())
    from .cases import gebeam_p3

    gebeam_p3(10, 2, n_steps=5)  # numba warm-up
    gebeam_run = gebeam_p3(10, 2, t_end=1.0)
    print(f"gebeam     10 quadratic el.: uy(1) = {gebeam_run['tip_uy'][-1]:.5f}  "
          f"per_step = {gebeam_run['per_step'] * 1e3:.3f} ms")
    exudyn_run = exudyn_p3(10, dt=0.01, n_steps=100)
    print(f"exudyn     10 linear el.:    uy(1) = {exudyn_run['tip_uy'][-1]:.5f}  "
          f"per_step = {exudyn_run['per_step'] * 1e3:.3f} ms  Newton iterations = {exudyn_run['newton_iterations']}"
          f"  max |uy - gebeam| = {tip_error(exudyn_run, gebeam_run['t'], gebeam_run['tip_uy']):.4f}")
    elastica_run = pyelastica_p3(10, t_end=1.0)
    print(f"pyelastica 10 el., dt = {elastica_run['dt']:.3g}: uy(1) = {elastica_run['tip_uy'][-1]:.5f}  "
          f"per_step = {elastica_run['per_step'] * 1e6:.2f} us  "
          f"max |uy - gebeam| = {tip_error(elastica_run, gebeam_run['t'], gebeam_run['tip_uy']):.4f}")
