"""The built-in examples as Python builders: each returns ``(Model, Analysis)``.

These are the source the shipped model files (``*.toml`` next to this module) are generated from
(``python -m gebeam.examples.generate``); a test checks that the files and the builders give the
same model and the same results.  Data: ``references.md`` of the project, and where the seed's data
are lost (P1), the project's own choice, documented in :data:`NOTES`.

>>> model, analysis = p4_flying_beam()
>>> model.beams[0].n_elements, analysis.dt
(5, 0.1)
"""

from __future__ import annotations

import math

import numpy as np

from ..amplitudes import Expression, Hat, Rectangular, Sine
from ..analysis import Analysis
from ..integrators import GeneralizedAlpha, Newmark
from ..model import Arc, Clamped, Damping, Hinge, Line, Model, NodeSet, PointLoad, Polyline, PrescribedRotation, Support
from ..section import Section
from ..stability import PathSettings

__all__ = ["BUILDERS", "NOTES", "PLANE_XY", "SPIN_FORMULA", "spin_up_angle", "p1_damped_cantilever", "p2_robot_arm",
           "p3_follower", "p3_dead", "p4_flying_beam", "p4_flying_beam_flexible", "flying_spaghetti_3d",
           "spin_up", "lees_frame", "buckled_column", "deep_arch"]

#: the seed's problems move in the x-y plane: the out-of-plane DOFs of every node are fixed, which
#: makes the 3D model an exact plane model (and keeps round-off out of the plane)
PLANE_XY = ("uz", "rx", "ry")


def _plane():
    return Support("all", PLANE_XY)


def _sym(EA, GA, EI, rhoA, rhoI, name):
    return Section(EA=EA, GA1=GA, GA2=GA, EI1=EI, EI2=EI, GJ=EI, rhoA=rhoA, rhoI=rhoI, name=name)


# ----------------------------------------------------------------------------------------------
def p1_damped_cantilever(dt: float = 0.05) -> tuple[Model, Analysis]:
    """P1: cantilever, tip load pulse then damped free vibration (data chosen by the project)."""
    EA = GA = 1.0e4
    EI = 1.2e3
    rhoA = 1.0
    rhoI = rhoA * EI / EA  # rho I = rho A (I / A): a solid section consistent with EI / EA
    sec = _sym(EA, GA, EI, rhoA, (rhoI, rhoI, 2 * rhoI), "flexible")
    beam = Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=1, section="flexible")
    model = Model(beams=[beam], sections={"flexible": sec},
                  supports=[Clamped("beam.start"), _plane()],
                  loads=[PointLoad("beam.end", force=(0.0, 20.0, 0.0), amplitude=Hat(t_peak=1.0, t1=2.0))],
                  damping=[Damping(mu=0.25, kind="linear", windows=[(6.0, 12.0), (18.0, 24.0)])])
    return model, Analysis(t_end=30.0, dt=dt, integrator=Newmark())


def p2_robot_arm() -> tuple[Model, Analysis]:
    """P2: arm pinned at its left end, driven by a hinge moment pulse (references.md, P2)."""
    sec = _sym(1.0e4, 1.0e4, 1.0e3, 1.0, (10.0, 10.0, 20.0), "arm")
    beam = Line("beam", (0, 0, 0), (10, 0, 0), n_elements=5, order=2, section="arm")
    model = Model(beams=[beam], sections={"arm": sec},
                  supports=[Hinge("beam.start", "z"), _plane()],
                  loads=[PointLoad("beam.start", moment=(0.0, 0.0, 80.0), amplitude=Rectangular(t1=2.5))])
    return model, Analysis(t_end=15.0, dt=5.0e-3, integrator=Newmark())


def _p3(follower: bool) -> tuple[Model, Analysis]:
    sec = _sym(1.57e9, 1.57e9, 9.82e5, 61.7, 3.86e-2, "steel_bar")
    beam = Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=2, section="steel_bar")
    model = Model(beams=[beam], sections={"steel_bar": sec},
                  supports=[Clamped("beam.start"), _plane()],
                  loads=[PointLoad("beam.end", force=(0.0, 1.0e4, 0.0), amplitude=Sine(omega=2.0),
                                   follower=follower)])
    return model, Analysis(t_end=10.0, dt=0.01, integrator=Newmark())


def p3_follower() -> tuple[Model, Analysis]:
    """P3 case (a): follower tip load F0 sin(2t) (stays normal to the tip section)."""
    return _p3(True)


def p3_dead() -> tuple[Model, Analysis]:
    """P3 case (b): dead tip load F0 sin(2t) (fixed direction, +y)."""
    return _p3(False)


def _p4(EI: float, dt: float, t_end: float) -> tuple[Model, Analysis]:
    sec = _sym(1.0e4, 1.0e4, EI, 1.0, (10.0, 10.0, 20.0), "spaghetti")
    beam = Line("beam", (6, 0, 0), (0, 8, 0), n_elements=5, order=2, section="spaghetti")
    pulse = Rectangular(t1=2.5)
    model = Model(beams=[beam], sections={"spaghetti": sec}, supports=[_plane()],
                  loads=[PointLoad("beam.start", force=(8.0, 0.0, 0.0), moment=(0.0, 0.0, -80.0),
                                   amplitude=pulse)])
    return model, Analysis(t_end=t_end, dt=dt, integrator=Newmark())


def p4_flying_beam() -> tuple[Model, Analysis]:
    """P4: free-flying beam, EI = 500, h = 0.1 (references.md, P4)."""
    return _p4(500.0, 0.1, 22.5)


def p4_flying_beam_flexible() -> tuple[Model, Analysis]:
    """P4 variant: EI = 250, h = 0.5.  Runs to t = 10: past it the trapezoidal rule's energy grows
    without bound at this step (the instability Simo & Tarnow 1992 show on this problem)."""
    return _p4(250.0, 0.5, 10.0)


def flying_spaghetti_3d() -> tuple[Model, Analysis]:
    """3D flying spaghetti (Simo & Vu-Quoc 1988; references.md 'Beyond the seed')."""
    sec = _sym(1.0e4, 1.0e4, 500.0, 1.0, (10.0, 10.0, 20.0), "spaghetti")
    beam = Line("beam", (6, 0, 0), (0, 8, 0), n_elements=10, order=2, section="spaghetti")
    p = Hat(t_peak=2.5, t1=5.0)
    model = Model(beams=[beam], sections={"spaghetti": sec},
                  loads=[PointLoad("beam.start", force=(20.0, 0.0, 0.0), moment=(0.0, 100.0, 200.0),
                                   amplitude=p)])
    return model, Analysis(t_end=15.0, dt=0.05, integrator=Newmark())


SPIN_T = 15.0  # spin-up time
SPIN_W = 4.0  # final angular speed (rad/s)

#: the hub angle psi(t) as the model file's formula (1 - cos x written as 2 sin^2(x/2), free of cancellation)
SPIN_FORMULA = "W/T*(t**2/2 - 2*(T/(2*pi))**2*sin(pi*t/T)**2) if t <= T else W*(t - T/2)"


def spin_up_angle(t, T: float = SPIN_T, W: float = SPIN_W):
    """Hub angle psi(t) of the Kane-Ryan-Banerjee spin-up: (W/T)(t^2/2 + (T/2pi)^2 (cos(2pi t/T) - 1))
    for t <= T, W (t - T/2) after (written with 1 - cos x = 2 sin^2(x/2), free of cancellation).

    >>> float(spin_up_angle(15.0)), float(spin_up_angle(20.0))
    (30.0, 50.0)
    """
    t = np.asarray(t, dtype=float)
    c = T / (2.0 * math.pi)
    ramp = (W / T) * (0.5 * t**2 - 2.0 * c * c * np.sin(math.pi * t / T) ** 2)
    return np.where(t <= T, ramp, W * (t - 0.5 * T))


def spin_up() -> tuple[Model, Analysis]:
    """Spin-up manoeuvre (Kane, Ryan & Banerjee 1987): hub angle psi(t) prescribed at the root."""
    sec = Section(EA=2.8e7, GA1=1.0e7, GA2=1.0e7, EI1=1.4e4, EI2=1.4e4, GJ=1.4e4, rhoA=1.2,
                  rhoI=(6.0e-4, 6.0e-4, 1.2e-3), name="kane")
    beam = Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=2, section="kane")  # nodes 0..20
    psi = Expression(SPIN_FORMULA, {"T": SPIN_T, "W": SPIN_W})
    model = Model(beams=[beam], sections={"kane": sec},
                  node_sets=[NodeSet("beam_but_hub", nodes=list(range(1, 21)))],
                  supports=[Support("beam.start", ("ux", "uy", "uz")), Support("beam_but_hub", PLANE_XY)],
                  prescribed=[PrescribedRotation("beam.start", axis=(0.0, 0.0, 1.0), amplitude=psi)])
    return model, Analysis(t_end=30.0, dt=0.02, integrator=GeneralizedAlpha(rho_inf=0.8))


def lees_frame() -> tuple[Model, Analysis]:
    """Lee's frame (Lee, Manuel & Rossow 1968), the standard data: arc-length path through both
    limit points and the snap-back between them."""
    EI, EA = 1440.0, 4320.0  # E = 720, A = 6, I = 2
    rhoA = 6.0  # unit density: only a dynamic run of this file would use it
    sec = Section(EA=EA, GA1=1e3 * EA, GA2=1e3 * EA, EI1=EI, EI2=EI, GJ=EI, rhoA=rhoA, rhoI=(2.0, 2.0, 4.0),
                  name="lee")
    frame = Polyline("frame", [(0, 0, 0), (0, 120, 0), (24, 120, 0), (120, 120, 0)], n_elements=[10, 2, 8],
                     order=2, section="lee")
    model = Model(beams=[frame], sections={"lee": sec},
                  supports=[Hinge("frame.start", "z"), Hinge("frame.end", "z"), _plane()],
                  loads=[PointLoad("load", force=(0.0, -1.0, 0.0))],
                  node_sets=[NodeSet("load", near=[(24.0, 120.0, 0.0)])])
    path = PathSettings(initial_increment=0.3, max_steps=300, stop_dof=("load", "uy"), stop_value=-90.0)
    return model, Analysis(kind="path", path=path)


def buckled_column() -> tuple[Model, Analysis]:
    """A perfect cantilever column under its Euler load times the load factor: the bifurcation on
    the straight path, then the elastica by branch switching."""
    EI, L = 1.0, 1.0
    sec = Section(EA=1e5, GA1=1e5, GA2=1e5, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=(1e-5, 1e-5, 2e-5),
                  name="column")
    column = Line("column", (0, 0, 0), (L, 0, 0), n_elements=8, order=2, section="column")
    P_euler = math.pi**2 * EI / (4 * L**2)
    model = Model(beams=[column], sections={"column": sec}, supports=[Clamped("column.start"), _plane()],
                  loads=[PointLoad("column.end", force=(-P_euler, 0.0, 0.0))])
    path = PathSettings(initial_increment=0.3, max_steps=60, branch_switch=True, max_load_factor=2.5)
    return model, Analysis(kind="path", path=path)


def deep_arch() -> tuple[Model, Analysis]:
    """DaDeppo & Schmidt's (1975) clamped-hinged deep circular arch under a point load at its apex:
    arc-length path over the limit load (8.97 EI/R^2 published), through the snap-through and past
    the second limit point."""
    R, EI, EA = 100.0, 1e6, 1e8  # EA R^2 / EI = 1e6: inextensible to 2e-5 of the limit load
    a0 = math.radians(90.0 + 107.5)  # the hinged end; 215 degrees clockwise to the clamped one
    sec = Section(EA=EA, GA1=EA, GA2=EA, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=(0.01, 0.01, 0.02), name="arch")
    arch = Arc("arch", (R * math.cos(a0), R * math.sin(a0), 0.0), (0.0, 0.0, 0.0), -math.radians(215.0),
               n_elements=20, order=2, section="arch")
    model = Model(beams=[arch], sections={"arch": sec},
                  supports=[Hinge("arch.start", "z"), Clamped("arch.end"), _plane()],
                  loads=[PointLoad("apex", force=(0.0, -EI / R**2, 0.0))],
                  node_sets=[NodeSet("apex", near=[(0.0, R, 0.0)])])
    path = PathSettings(initial_increment=2.0, max_steps=200, stop_dof=("apex", "uy"), stop_value=-1.3 * R)
    return model, Analysis(kind="path", path=path)


#: name -> builder of the model file ``<name>.toml``
BUILDERS = {
    "p1_damped_cantilever": p1_damped_cantilever,
    "p2_robot_arm": p2_robot_arm,
    "p3_follower": p3_follower,
    "p3_dead": p3_dead,
    "p4_flying_beam": p4_flying_beam,
    "p4_flying_beam_flexible": p4_flying_beam_flexible,
    "flying_spaghetti_3d": flying_spaghetti_3d,
    "spin_up": spin_up,
    "lees_frame": lees_frame,
    "buckled_column": buckled_column,
    "deep_arch": deep_arch,
}

#: comment block written at the head of each model file
NOTES = {
    "p1_damped_cantilever": """\
P1. Damped cantilever (Simo & Vu-Quoc 1986, Part II; seed Problem 1, Figs. 2-4).
The seed's beam data, load history and damping coefficient were in a figure that is lost.  THE DATA
BELOW ARE THIS PROJECT'S OWN CHOICE, made to reproduce what the seed's text says of the problem:
  - L = 10, 10 linear elements, clamped at x = 0, moving in the x-y plane;
  - EA = GA = 1e4, EI = 1.2e3 (GJ = EI), rhoA = 1, rhoI = rhoA EI/EA = 0.12 (diag(0.12, 0.12, 0.24));
  - tip load along +y, a hat pulse 0 -> 20 at t = 1 -> 0 at t = 2, then free vibration;
  - velocity damping (seed eq. 25, force -mu M v) with mu = 0.25 on 6 <= t <= 12 and 18 <= t <= 24.
This gives a maximum tip deflection of 5.2 (52% of L) at t = 2.25 (the seed's Fig. 2 caption), a
first period of about 5 s, and an amplitude that decays only while damping is on.
Newmark beta = 1/4, gamma = 1/2, h = 0.05 (the example also runs h = 0.25: --set analysis.dt=0.25).""",
    "p2_robot_arm": """\
P2. Rotating arm driven by a moment at its hinge (Simo & Vu-Quoc 1986, Part II; seed Problem 2, Fig. 5).
Data recovered from public re-implementations (references.md): L = 10, EA = GA = 1e4, EI = GJ = 1e3,
rhoA = 1, rhoI = diag(10, 10, 20); hinge about z at x = 0; hinge moment M = 80 about z on [0, 2.5];
5 quadratic elements; Newmark beta = 1/4, gamma = 1/2, h = 5e-3, t to 15.  Plane motion (x-y).
Check: angular momentum about the hinge after the pulse = 80 (2.5 + h/2) = 200.2 (trapezoidal rule).""",
    "p3_follower": """\
P3(a). Cantilever under a FOLLOWER tip load F0 sin(2t) (Campos 1995; seed Problem 3, Figs. 6-7).
L = 10, EA = GA = 1.57e9, EI = 9.82e5, rhoA = 61.7, rhoI = 3.86e-2 (solid steel bar, 0.1 m diameter),
F0 = 1e4 normal to the tip section.  Time span, mesh and step are not given by the seed: t in [0, 10],
10 quadratic elements, Newmark beta = 1/4, gamma = 1/2, h = 0.01 (h = 0.02 is unstable for this stiff bar:
its first axial mode is 792 rad/s).  Plane motion (x-y).  Case (b) is p3_dead.toml.""",
    "p3_dead": """\
P3(b). Cantilever under a DEAD tip load F0 sin(2t) along +y (Campos 1995; seed Problem 3, Figs. 6-7).
Same bar, mesh and step as p3_follower.toml; only the load kind differs.""",
    "p4_flying_beam": """\
P4. Free-flying beam ('flying spaghetti', Simo & Vu-Quoc 1986, Part II; seed Problem 4, Fig. 9a).
L = 10, EA = GA = 1e4, EI = 500, rhoA = 1, rhoI = diag(10, 10, 20); straight from (6, 0) to (0, 8), at rest;
at (6, 0) a force 8 along +x and a moment 80 about -z, constant on [0, 2.5] (closed), dead; no supports.
5 quadratic elements, Newmark beta = 1/4, gamma = 1/2, h = 0.1, t to 22.5 (the chord has turned two
revolutions at t = 21.9).  Plane motion.
Check: linear momentum after the pulse = 8 (2.5 + h/2) = 20.4 along +x (trapezoidal rule).""",
    "p4_flying_beam_flexible": """\
P4 variant (seed Fig. 9b): as p4_flying_beam.toml with EI = 250 and h = 0.5.
Runs to t = 10 (about 0.8 of a revolution): at this step the trapezoidal rule's energy grows without
bound a little later (about t = 10.5; the instability Simo & Tarnow 1992 show on this problem), so the
seed's 'two revolutions' are out of reach at h = 0.5; at h = 0.5 the angular momentum also oscillates
by up to 15% about its value (Newmark on SO(3) keeps it only to O(h^2)).""",
    "flying_spaghetti_3d": """\
3D flying spaghetti (Simo & Vu-Quoc 1988; references.md 'Beyond the seed').
L = 10, EA = GA = 1e4, EI1 = EI2 = GJ = 500, rhoA = 1, rhoI = diag(10, 10, 20); straight from (6, 0, 0) to
(0, 8, 0), at rest; at (6, 0, 0) the hat pulse p(t) (0 -> 1 at t = 2.5 -> 0 at t = 5) times a force 20 along
x and moments 100 about y and 200 about z (dead).  10 quadratic elements, Newmark beta = 1/4,
gamma = 1/2, h = 0.05, t to 15.  Check: linear momentum after the pulse = 20 * 2.5 = 50 along x.""",
    "spin_up": """\
Spin-up manoeuvre (Kane, Ryan & Banerjee 1987; Simo & Vu-Quoc 1986).
L = 10, EA = 2.8e7, GA = 1e7, EI = GJ = 1.4e4, rhoA = 1.2, rhoI = diag(6e-4, 6e-4, 1.2e-3) (6e-4 per bending
axis, the polar one their sum); root on the hub axis, hub angle prescribed:
psi(t) = (W/T)(t^2/2 + (T/2pi)^2 (cos(2 pi t/T) - 1)) for t <= T, W (t - T/2) after, T = 15, W = 4 rad/s,
given as a formula (an "expression" amplitude).  10 quadratic elements, t to 30, h = 0.02.
Integrator: Lie-group generalised-alpha, rho_inf = 0.8.  The trapezoidal rule (Newmark 1/4, 1/2) is not
used here: with this very stiff bar (axial modes near 1e4 rad/s) its energy grows without bound during
the spin-up (at t = 17 with h = 0.02; without the plane constraint at t = 9).  Plane motion (x-y).""",
    "lees_frame": """\
Lee's frame (Lee, Manuel & Rossow 1968; Schweizerhof & Wriggers 1986), the standard data: a column and a
beam of L = 120, hinged at both supports (0, 0) and (120, 120), rigid corner; E = 720, A = 6, I = 2
(EI = 1440, EA = 4320), shear rigid (GA = 1e3 EA); a dead load P = 1 x the load factor down at 24 from the
corner.  20 quadratic elements.  Arc-length path-following (Crisfield, docs/stability.md) until the loaded
point has gone 90 down: over the limit load (published 18.5 EI/L^2 = 1.85; computed 1.8557), the
snap-back of the deflection, the second limit point (-0.94) and the stiffening branch.  Plane (x-y).
rhoA, rhoI (unit density) matter only for a dynamic run of this file.""",
    "buckled_column": """\
A perfect cantilever column (clamped at x = 0, L = 1, EI = 1, EA = GA = 1e5) under an axial tip load
equal to its Euler load pi^2 EI / (4 L^2) times the load factor.  8 quadratic elements.  The path
stays straight until the bifurcation at the load factor 1 (found on the path, with its mode), then
branch switching follows the elastica (L sqrt(P/EI) = K(sin(alpha/2)), alpha the tip rotation) up to
2.5 times the Euler load.  Plane (x-y).""",
    "deep_arch": """\
The clamped-hinged deep circular arch (DaDeppo & Schmidt, J. Appl. Mech. 42 (1975) 894-896; Simo &
Vu-Quoc 1986, sec. 7.3): radius R = 100 about the origin, opening 215 degrees symmetric about the apex
(0, R), hinged at its left end (197.5 degrees) and clamped at its right one (-17.5 degrees); EI = 1e6,
EA = GA = 1e8 (DaDeppo & Schmidt's rod is inextensible and shear rigid: EA R^2 / EI = 1e6 changes the
limit load by 2e-5); a dead load P = EI / R^2 x the load factor down at the apex, so the load factor is
P R^2 / EI.  20 quadratic elements.  Arc-length path-following (Crisfield, docs/stability.md) until the
apex has gone 1.3 R down: over the limit load (published 8.97; computed 8.9755), the snap-through with
the apex going down and towards the hinge, and the second limit point (-0.731).  Plane (x-y).
rhoA, rhoI matter only for a dynamic run of this file.""",
}
