"""The model: beams and their geometry, node sets, supports, loads, damping, initial conditions.

Everything here is a plain dataclass that only describes the problem; :mod:`gebeam.mesh` turns a
:class:`Model` into arrays and the solvers never see these objects.

>>> import gebeam as gb
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1e2, EI2=1e2, GJ=1e2, rhoA=1.0, rhoI=1.0)
>>> m = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=2, section=sec)],
...              supports=[gb.Clamped("beam.start")],
...              loads=[gb.PointLoad("beam.end", force=(0, -1.0, 0))])
>>> m.discretize().n_nodes
21
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .amplitudes import Amplitude, Constant, as_amplitude
from .section import Section

__all__ = [
    "Line", "Polyline", "Arc", "NodeSet", "PointLoad", "DistributedLoad", "Gravity",
    "Support", "Clamped", "Pinned", "Hinge", "PrescribedDisplacement", "PrescribedRotation",
    "Damping", "InitialVelocity", "Model", "DOF_NAMES",
]

DOF_NAMES = ("ux", "uy", "uz", "rx", "ry", "rz")


def _vec3(v, what):
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be 3 finite numbers, got {v!r}")
    return a


# ----------------------------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------------------------
@dataclass
class _Beam:
    name: str
    n_elements: int = 1
    order: int = 1
    section: object = None  # Section or the name of one in Model.sections
    orientation: Sequence[float] | None = None  # approximate direction of the section axis t1
    section_ranges: list = field(default_factory=list)  # [(first, last, section)], element indices

    def _check(self):
        if not isinstance(self.n_elements, (int, np.integer)) or self.n_elements < 1:
            raise ValueError(f"beam {self.name!r}: n_elements must be an integer >= 1")
        if self.order not in (1, 2, 3):
            raise ValueError(f"beam {self.name!r}: order must be 1, 2 or 3")


@dataclass
class Line(_Beam):
    """A straight beam from ``start`` to ``end``.

    ``orientation`` is the approximate direction of the section axis t1 (default: the global axis
    least aligned with the beam, turned normal to it); t3 is the tangent and t2 = t3 x t1.
    """

    start: Sequence[float] = (0.0, 0.0, 0.0)
    end: Sequence[float] = (1.0, 0.0, 0.0)

    def __init__(self, name, start, end, n_elements=1, order=1, section=None, orientation=None,
                 section_ranges=None):
        super().__init__(name, n_elements, order, section, orientation, list(section_ranges or []))
        self.start, self.end = tuple(_vec3(start, "start")), tuple(_vec3(end, "end"))
        self._check()
        if np.linalg.norm(np.subtract(self.end, self.start)) == 0.0:
            raise ValueError(f"beam {name!r} has zero length")


@dataclass
class Polyline(_Beam):
    """A beam through ``points``; each segment gets ``n_elements`` elements (int or one per segment).
    The kinks are shared nodes, so a polyline is a frame (an L-frame, a portal frame)."""

    points: Sequence[Sequence[float]] = ()

    def __init__(self, name, points, n_elements=1, order=1, section=None, orientation=None,
                 section_ranges=None):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
            raise ValueError(f"polyline {name!r}: points must be at least two finite (x, y, z)")
        if np.any(np.linalg.norm(np.diff(pts, axis=0), axis=1) == 0.0):
            raise ValueError(f"polyline {name!r} has a zero-length segment")
        ne = np.broadcast_to(np.asarray(n_elements), (pts.shape[0] - 1,))
        if np.any(ne < 1):
            raise ValueError(f"polyline {name!r}: n_elements must be >= 1 per segment")
        super().__init__(name, int(ne.sum()), order, section, orientation, list(section_ranges or []))
        self.points = [tuple(p) for p in pts]
        self.segment_elements = [int(n) for n in ne]
        self._check()


@dataclass
class Arc(_Beam):
    """A circular arc from ``start``, turning by ``angle`` (rad, right-handed about ``normal``)
    around ``center``.  The section axis t1 defaults to ``normal`` (out of the arc's plane)."""

    start: Sequence[float] = (1.0, 0.0, 0.0)
    center: Sequence[float] = (0.0, 0.0, 0.0)
    angle: float = np.pi / 2
    normal: Sequence[float] = (0.0, 0.0, 1.0)

    def __init__(self, name, start, center, angle, normal=(0.0, 0.0, 1.0), n_elements=1, order=1,
                 section=None, orientation=None, section_ranges=None):
        super().__init__(name, n_elements, order, section, orientation, list(section_ranges or []))
        self.start, self.center = tuple(_vec3(start, "start")), tuple(_vec3(center, "center"))
        self.normal = tuple(_vec3(normal, "normal") / np.linalg.norm(normal))
        self.angle = float(angle)
        r = np.subtract(self.start, self.center)
        if np.linalg.norm(r) == 0.0 or self.angle == 0.0:
            raise ValueError(f"arc {name!r} has zero length (radius or angle zero)")
        if abs(np.dot(r, self.normal)) > 1e-9 * np.linalg.norm(r):
            raise ValueError(f"arc {name!r}: start - center must be normal to the arc's normal")
        self._check()


@dataclass
class NodeSet:
    """A named set of nodes, by global node index (``nodes``) or nearest to points (``near``)."""

    name: str
    nodes: Sequence[int] | None = None
    near: Sequence[Sequence[float]] | None = None

    def __post_init__(self):
        if (self.nodes is None) == (self.near is None):
            raise ValueError(f"node set {self.name!r}: give exactly one of nodes or near")


# ----------------------------------------------------------------------------------------------
# loads
# ----------------------------------------------------------------------------------------------
@dataclass
class PointLoad:
    """Force and moment on each node of a node set, times ``amplitude(t)``.

    Dead (``follower=False``): fixed spatial directions.  Follower: the vectors are given in the
    reference configuration and turn with the node's rotation (seed eq. 24 gives their stiffness).
    """

    nodes: str
    force: Sequence[float] = (0.0, 0.0, 0.0)
    moment: Sequence[float] = (0.0, 0.0, 0.0)
    amplitude: Amplitude = field(default_factory=Constant)
    follower: bool = False

    def __post_init__(self):
        self.force = tuple(_vec3(self.force, "force"))
        self.moment = tuple(_vec3(self.moment, "moment"))
        self.amplitude = as_amplitude(self.amplitude)


@dataclass
class DistributedLoad:
    """Force and moment per unit reference length on the elements of beam ``beam`` (or all beams
    with ``beam="all"``), times ``amplitude(t)``; consistent nodal loads.  Follower loads turn
    with the nodes' rotations."""

    beam: str = "all"
    force: Sequence[float] = (0.0, 0.0, 0.0)
    moment: Sequence[float] = (0.0, 0.0, 0.0)
    amplitude: Amplitude = field(default_factory=Constant)
    follower: bool = False

    def __post_init__(self):
        self.force = tuple(_vec3(self.force, "force"))
        self.moment = tuple(_vec3(self.moment, "moment"))
        self.amplitude = as_amplitude(self.amplitude)


@dataclass
class Gravity:
    """Gravity: a dead distributed force rhoA * g on all elements, times ``amplitude(t)``."""

    g: Sequence[float] = (0.0, -9.81, 0.0)
    amplitude: Amplitude = field(default_factory=Constant)

    def __post_init__(self):
        self.g = tuple(_vec3(self.g, "g"))
        self.amplitude = as_amplitude(self.amplitude)


# ----------------------------------------------------------------------------------------------
# supports and prescribed motion
# ----------------------------------------------------------------------------------------------
def _dof_list(dofs):
    if isinstance(dofs, str):
        dofs = [d.strip() for d in dofs.split(",")] if dofs != "all" else list(DOF_NAMES)
    out = []
    for d in dofs:
        if d not in DOF_NAMES:
            raise ValueError(f"unknown DOF {d!r}; DOFs are {', '.join(DOF_NAMES)}")
        out.append(d)
    if len(set(out)) != len(out):
        raise ValueError(f"DOF listed twice in {dofs!r}")
    return tuple(out)


@dataclass
class Support:
    """Fix the DOFs ``dofs`` (names from ux uy uz rx ry rz, or "all") on a node set.

    Rotation DOFs are the components of the spatial rotation increment: fixing rx, ry leaves the
    rotation about z free (a hinge about z); fixing all three clamps the rotation.
    """

    nodes: str
    dofs: Sequence[str] = DOF_NAMES

    def __post_init__(self):
        self.dofs = _dof_list(self.dofs)


def Clamped(nodes: str) -> Support:
    """All six DOFs fixed."""
    return Support(nodes, DOF_NAMES)


def Pinned(nodes: str) -> Support:
    """Translations fixed, rotations free (a ball joint)."""
    return Support(nodes, ("ux", "uy", "uz"))


def Hinge(nodes: str, axis: str = "z") -> Support:
    """Translations fixed and rotation free only about the global ``axis`` ("x", "y" or "z")."""
    if axis not in ("x", "y", "z"):
        raise ValueError("a hinge axis must be x, y or z")
    return Support(nodes, ("ux", "uy", "uz") + tuple("r" + a for a in "xyz" if a != axis))


@dataclass
class PrescribedDisplacement:
    """Displacement history ``u_dof(t) = amplitude(t)`` of a translation DOF on a node set."""

    nodes: str
    dof: str = "ux"
    amplitude: Amplitude = field(default_factory=Constant)

    def __post_init__(self):
        if self.dof not in DOF_NAMES[:3]:
            raise ValueError(f"prescribed displacement DOF must be ux, uy or uz, not {self.dof!r}")
        self.amplitude = as_amplitude(self.amplitude)


@dataclass
class PrescribedRotation:
    """Rotation of a node set by the angle ``amplitude(t)`` about the fixed ``axis`` (all three
    rotation DOFs prescribed), e.g. a hub turned by psi(t)."""

    nodes: str
    axis: Sequence[float] = (0.0, 0.0, 1.0)
    amplitude: Amplitude = field(default_factory=Constant)

    def __post_init__(self):
        a = _vec3(self.axis, "axis")
        if np.linalg.norm(a) == 0.0:
            raise ValueError("prescribed rotation axis must be non-zero")
        self.axis = tuple(a / np.linalg.norm(a))
        self.amplitude = as_amplitude(self.amplitude)


# ----------------------------------------------------------------------------------------------
# damping and initial conditions
# ----------------------------------------------------------------------------------------------
@dataclass
class Point:
    """A node of its own, outside every element, at ``position``; node set ``name``.  It carries a
    :class:`PointMass` or, tied to a beam node by a :class:`Tie`, the node of a joint."""

    name: str
    position: Sequence[float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("a point needs a name")
        self.position = tuple(float(v) for v in _vec3(self.position, "point position"))


@dataclass
class PointMass:
    """A rigid point mass on each node of a node set: ``mass`` and the rotational inertia ``J``
    about the node in global reference axes (three principal values on x, y, z, or a symmetric
    3x3 matrix).  Gravity acts on its mass."""

    nodes: str
    mass: float = 0.0
    J: Sequence = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not (np.isfinite(self.mass) and self.mass >= 0.0):
            raise ValueError(f"point mass must be finite and >= 0, got {self.mass}")
        J = np.asarray(self.J, float)
        J = np.diag(J) if J.shape == (3,) else J
        if J.shape != (3, 3) or not np.all(np.isfinite(J)) or not np.allclose(J, J.T):
            raise ValueError("point mass J must be three values or a symmetric 3x3 matrix")
        if np.linalg.eigvalsh(J).min() < -1e-12 * max(np.abs(J).max(), 1e-300):
            raise ValueError("point mass J must be positive semi-definite")
        self.J = tuple(tuple(float(v) for v in row) for row in J)  # a value (models compare equal)


@dataclass
class Tie:
    """A linear multi-point constraint: the DOFs ``dofs`` of each node of ``nodes`` equal those of
    the node of ``to`` with the same place in its set (both sets of one size).  Eliminated from
    the system (u_nodes = u_to), so the band stays a band; tying all six DOFs of two coincident
    nodes is the same as merging them into one node."""

    nodes: str
    to: str
    dofs: Sequence[str] = DOF_NAMES

    def __post_init__(self):
        self.dofs = _dof_list(self.dofs)
        if self.nodes == self.to:
            raise ValueError("a tie needs two different node sets")


@dataclass
class Damping:
    """Internal damping: proportional to velocity (seed eq. 25), a force ``-mu M v`` with M the
    translational mass (``kind="linear"``, mu in 1/time) or a moment ``-mu J omega`` with J the
    rotational inertia (``kind="angular"``); or proportional to the material strain rates
    (``kind="stiffness"``, mu in time), the section stresses ``mu C (dGamma/dt, dK/dt)`` with C the
    section stiffness (Rayleigh's stiffness-proportional damping: a mode of frequency omega gets
    the damping ratio ``mu omega / 2``; :mod:`gebeam.kernels_damping`).  Active on the time
    ``windows`` [(t0, t1), ...] (always if empty)."""

    mu: float = 0.0
    kind: str = "linear"
    windows: Sequence[Sequence[float]] = ()

    def __post_init__(self):
        if self.kind not in ("linear", "angular", "stiffness"):
            raise ValueError(f"damping kind must be 'linear', 'angular' or 'stiffness', got {self.kind!r}")
        if not (np.isfinite(self.mu) and self.mu >= 0.0):
            raise ValueError("damping mu must be >= 0 and finite")
        w = [tuple(map(float, x)) for x in self.windows]
        if any(len(x) != 2 or not x[1] >= x[0] for x in w):
            raise ValueError("damping windows must be pairs (t0, t1) with t1 >= t0")
        self.windows = w

    def active(self, t: float) -> bool:
        return not self.windows or any(a <= t <= b for a, b in self.windows)


@dataclass
class InitialVelocity:
    """Initial velocity of a node set: a rigid field ``v = v0 + omega x (x - about)`` and angular
    velocity ``omega`` (spatial)."""

    nodes: str = "all"
    v: Sequence[float] = (0.0, 0.0, 0.0)
    omega: Sequence[float] = (0.0, 0.0, 0.0)
    about: Sequence[float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        self.v = tuple(_vec3(self.v, "v"))
        self.omega = tuple(_vec3(self.omega, "omega"))
        self.about = tuple(_vec3(self.about, "about"))


# ----------------------------------------------------------------------------------------------
@dataclass
class Model:
    """A complete beam model.

    ``sections`` maps names to :class:`Section` for beams that name their section; beams may also
    hold a :class:`Section` directly.  Node sets are created for every beam (``<beam>``,
    ``<beam>.start``, ``<beam>.end``), ``all``, and the user's :class:`NodeSet` list.
    """

    beams: list
    sections: dict = field(default_factory=dict)
    node_sets: list = field(default_factory=list)
    supports: list = field(default_factory=list)
    loads: list = field(default_factory=list)
    damping: list = field(default_factory=list)
    initial: list = field(default_factory=list)
    prescribed: list = field(default_factory=list)
    lumped_mass: bool = False
    points: list = field(default_factory=list)  # Point: nodes outside the elements
    masses: list = field(default_factory=list)  # PointMass
    constraints: list = field(default_factory=list)  # Tie

    def __post_init__(self):
        if not self.beams:
            raise ValueError("a model needs at least one beam")
        names = [b.name for b in self.beams]
        if len(set(names)) != len(names):
            raise ValueError(f"beam names must be unique: {names}")
        for b in self.beams:
            for s in [b.section] + [r[2] for r in b.section_ranges]:
                if isinstance(s, str) and s not in self.sections:
                    raise ValueError(f"beam {b.name!r} names undefined section {s!r}")
                if s is None:
                    raise ValueError(f"beam {b.name!r} has no section")
                if not isinstance(s, (str, Section)):
                    raise TypeError(f"beam {b.name!r}: section must be a Section or a name")
        # prescribed items may come in supports too; keep them apart
        moved = [s for s in self.supports if isinstance(s, (PrescribedDisplacement, PrescribedRotation))]
        if moved:
            self.supports = [s for s in self.supports if s not in moved]
            self.prescribed = list(self.prescribed) + moved

    def section_of(self, s) -> Section:
        return self.sections[s] if isinstance(s, str) else s

    def discretize(self):
        """The finite-element arrays of this model (:class:`gebeam.mesh.Discretization`)."""
        from .mesh import discretize

        return discretize(self)
