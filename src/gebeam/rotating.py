"""Beams in a frame rotating at a constant rate: steady state, modes, Campbell diagrams.

A frame turns at the constant angular velocity ``Omega = speed * axis`` about an axis through
``origin`` (a rotor's hub; blades built by :func:`blade` with a hub radius and a precone).  In
that frame a material point at ``y = x - origin`` with relative velocity v and acceleration a has
the absolute acceleration ``a + 2 Omega x v + Omega x (Omega x y)`` (Coriolis and centripetal), so
the translational inertia of the consistent mass becomes

    f = M (x) [a + 2 skew(Omega) v + skew(Omega)^2 y]                           (Me (x) S: S 3x3)

and a section whose relative rotation is R, with relative material angular velocity W and
acceleration A, turns absolutely with ``W + Omega_m``, ``Omega_m = R^T Omega``, so its inertial
moment (seed eq. 14 with the absolute angular velocity, ``d Omega_m / dt = Omega_m x W``) is

    m = R [J (A + Omega_m x W) + (W + Omega_m) x J (W + Omega_m)].

The steady state (``v = a = 0``, ``W = A = 0``) is a static problem: the elastic forces balance
the centrifugal loads ``-M (x) skew(Omega)^2 y`` and the moments ``-Omega x (J_s Omega)``
(``J_s = R J R^T``: the propeller moment), with the loads of the model (dead loads are fixed in
the rotating frame).  Linearised about it in spatial rotation increments theta (``W = R^T
theta'``, ``A = R^T theta''``):

    K_frame = M (x) skew(Omega)^2                                          spin softening
              + per node  -skew(m0) - skew(J_s Omega) skew(Omega) + skew(Omega) J_s skew(Omega)
    C_frame = M (x) 2 skew(Omega)                                          Coriolis
              + per node  J_s skew(Omega) + skew(Omega) J_s - skew(J_s Omega)   gyroscopic

(``m0 = Omega x J_s Omega``), beside the tangent stiffness of the stretched state, whose
tension gives the centrifugal stiffening.  The modes are those of the quadratic problem with
``K + K_frame``, ``C + C_frame`` and M (:func:`gebeam.modal.modes_of_operators`).

Transient runs in the rotating frame (:func:`solve_dynamic`): the integrators' assembly adds the
frame's inertial forces with the velocities and angular velocities of the moving state,

    f = M (x) [2 skew(Omega) v + skew(Omega)^2 y]
    m = R [J (Omega_m x W) + W x J Omega_m + Omega_m x J W + Omega_m x J Omega_m]

and their tangent (:meth:`RotatingFrame.tangent`), of which ``K_frame`` and ``C_frame`` above are
the parts at rest: one source for the modes and the transient runs.

>>> import numpy as np, gebeam as gb
>>> sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1e-8)
>>> b = gb.rotating.blade("blade", length=1.0, n_elements=10, order=2, section=sec)
>>> model = gb.Model(beams=[b], supports=[gb.Clamped("blade.start")])
>>> m = gb.rotating.rotating_modes(model, gb.rotating.Rotation(speed=6.0), n_modes=2)
>>> round(float(m.omega[1]), 2)  # flap, against 7.3604 (Hodges & Rutkowski 1981, lambda = 6)
7.36
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import so3
from .compiled import kernels, kernels_frame
from .linalg import SystemMatrix
from .modal import ModalResult, modes_of_operators
from .model import Line
from .newton import NewtonSettings, newton
from .system import State, System

__all__ = ["Rotation", "blade", "RotatingFrame", "steady_state", "solve_dynamic", "rotating_modes", "campbell",
           "per_rev_lines"]


def _unit(v, what):
    v = np.asarray(v, float).reshape(-1)
    n = np.linalg.norm(v)
    if v.shape != (3,) or not np.isfinite(n) or n == 0:
        raise ValueError(f"{what} must be 3 finite numbers, not all zero, got {v!r}")
    return v / n


@dataclass
class Rotation:
    """A frame turning at ``speed`` (rad/s) about ``axis`` through ``origin``."""

    speed: float = 0.0
    axis: tuple = (0.0, 0.0, 1.0)
    origin: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not np.isfinite(self.speed):
            raise ValueError(f"rotation speed must be finite, got {self.speed!r}")
        self.axis = tuple(_unit(self.axis, "rotation axis"))
        o = np.asarray(self.origin, float).reshape(-1)
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise ValueError(f"rotation origin must be 3 finite numbers, got {self.origin!r}")
        self.origin = tuple(o)

    @property
    def omega(self) -> np.ndarray:
        return float(self.speed) * np.asarray(self.axis)

    def at(self, speed: float) -> Rotation:
        return Rotation(float(speed), self.axis, self.origin)


def blade(name, length, hub_radius=0.0, precone=0.0, n_elements=10, order=2, section=None, axis=(0, 0, 1),
          radial=(1, 0, 0), origin=(0, 0, 0), orientation=None) -> Line:
    """A straight blade from the hub: it starts at ``hub_radius`` along ``radial`` from ``origin``
    and leans out of the plane of rotation by the precone angle ``precone`` (radians, towards
    ``axis``)."""
    a = _unit(axis, "axis")
    e = np.asarray(radial, float)
    e = _unit(e - np.dot(e, a) * a, "radial (normal to the axis)")
    if not (np.isfinite(length) and length > 0):
        raise ValueError(f"blade {name!r}: length must be > 0, got {length!r}")
    start = np.asarray(origin, float) + float(hub_radius) * e
    d = np.cos(precone) * e + np.sin(precone) * a
    return Line(name, start, start + float(length) * d, n_elements=n_elements, order=order, section=section,
                orientation=orientation)


class RotatingFrame:
    """The inertial terms of the rotating frame (see the module) for one :class:`System`."""

    def __init__(self, system: System, rotation: Rotation):
        self.system = system
        self.rotation = rotation
        s = system
        # the translational mass's node blocks m_ab (a 1x1 per 6x6 block), nothing fixed, once
        s.begin()
        s.tangent_for_adding()
        nofix = np.zeros_like(s.fixed)
        zero = np.zeros((s.n_nodes, 3))
        for g, (Kbi, Kib) in zip(s.disc.groups, s.couplings):
            kernels.mass_apply(g.conn, g.Me, zero, 1.0, s.dof0, nofix, s.r, s.K, s.block_bandwidth, True, Kbi, Kib)
        if s._point_conn.size:  # point masses (gb.PointMass) turn with the frame too
            kernels.mass_apply(s._point_conn, s._point_Me, zero, 1.0, s.dof0, nofix, s.r, s.K, s.block_bandwidth,
                               True, s._empty_me, s._empty_me)
        self._m_band = s.K[..., 0, 0].copy()
        self._no_D = np.zeros((1, 3, 3))
        self._m_coup = [(Kbi[:, ::6, ::6].copy(), Kib[:, ::6, ::6].copy()) if Kbi.size else None
                        for Kbi, Kib in s.couplings]
        s.begin()

    @property
    def Omega(self):
        return self.rotation.omega

    def _zero(self) -> SystemMatrix:
        s = self.system
        return SystemMatrix(s, np.zeros_like(s.K), [(np.zeros_like(p), np.zeros_like(q)) for p, q in s.couplings])

    def _add_translational(self, K, couplings, S):
        """Add ``M (x) S`` for a 3x3 S to the band ``K`` and the condensed ``couplings``, fixed rows
        and columns left out (:mod:`gebeam.kernels_frame`)."""
        s = self.system
        S = np.ascontiguousarray(S, dtype=float)
        kernels_frame.add_translational(self._m_band, S, s.fixed, K, s.block_bandwidth)
        for g, (Kbi, Kib), mc in zip(s.disc.groups, couplings, self._m_coup):
            if mc is not None:
                kernels_frame.add_translational_couplings(g.conn, s.dof0, mc[0], mc[1], S, s.fixed, Kbi, Kib)

    def _add_nodal(self, K, B):
        """Add nodal 3x3 rotational blocks B (n, 3, 3) to the diagonal blocks of the band ``K``."""
        s = self.system
        free = ~s.fixed_by_node[:, 3:]
        K[s.perm, s.block_bandwidth, 3:, 3:] += B * (free[:, :, None] & free[:, None, :])

    def translational(self, S) -> SystemMatrix:
        """``M (x) S`` for a 3x3 S, fixed rows and columns zero."""
        A = self._zero()
        self._add_translational(A.blocks, A.couplings, S)
        return A

    def _nodal(self, state: State, D=None, cv: float = 0.0, ck: float = 1.0):
        """The sections' frame moments ``m = R g`` (n, 3), ``g = J (Omega_m x W) + W x J Omega_m +
        Omega_m x J W + Omega_m x J Omega_m`` (the module's inertial moment less the frame-free
        ``R (J A + W x J W)``), and, if ``D`` is given, their derivatives (n, 3, 3) in spatial
        rotation increments theta with ``dW = cv D theta``: ``ck (-skew(m) + R G_O R^T skew(Omega))
        + cv R G_W D``, ``G_W = dg/dW = J skew(Omega_m) - skew(J Omega_m) + skew(Omega_m) J`` and
        ``G_O = dg/dOmega_m = skew(W) J - J skew(W) - skew(J W) - skew(J Omega_m) + skew(Omega_m) J``
        (``dOmega_m = R^T skew(Omega) theta``).  ``ck`` weights the configuration's part at held
        velocities."""
        n = self.system.n_nodes
        m, B = np.empty((n, 3)), np.empty((n, 3, 3))
        want = D is not None
        kernels_frame.frame_nodal(state.q, state.W, self.system.disc.J_node, np.ascontiguousarray(self.Omega),
                                  np.ascontiguousarray(D if want else self._no_D, dtype=float), float(cv), float(ck),
                                  want, m, B)
        return m, (B if want else None)

    def forces(self, state: State) -> np.ndarray:
        """The frame's inertial forces and moments (n, 6) in node order: ``M (x) (2 skew(Omega) v
        + skew(Omega)^2 y)`` and the sections' frame moments (:meth:`_nodal`); at a steady state
        (at rest in the frame) ``M (x) skew(Omega)^2 y`` and ``Omega x J_s Omega``; zero on fixed
        DOFs."""
        s = self.system
        Om = so3.skew(self.Omega)
        y = state.x - np.asarray(self.rotation.origin)
        f = np.zeros((s.n_nodes, 6))
        f[:, :3] = (s.mass_matrix @ (y @ (Om @ Om).T + 2.0 * state.v @ Om.T))
        f[:, 3:] = self._nodal(state)[0]
        f[s.fixed_by_node] = 0.0
        return f

    def tangent(self, state: State, D, cv: float, ck: float = 1.0) -> SystemMatrix:
        """The derivative of :meth:`forces` in the increments, the velocities depending on them as
        ``dv = cv du``, ``dW = cv D dtheta``: ``M (x) (ck skew(Omega)^2 + 2 cv skew(Omega))`` and
        the nodal blocks of :meth:`_nodal`.  The stiffness (``cv = 0``), the velocity operator
        (``ck = 0``, ``cv = 1``, ``D = R^T``) and the integrators' tangent are its special cases."""
        A = self._zero()
        self._add_tangent(A.blocks, A.couplings, state, D, cv, ck)
        return A

    def _add_tangent(self, K, couplings, state: State, D, cv: float, ck: float = 1.0):
        Om = so3.skew(self.Omega)
        self._add_translational(K, couplings, ck * (Om @ Om) + 2.0 * cv * Om)
        self._add_nodal(K, self._nodal(state, D, cv, ck)[1])

    def _tied(self, A: SystemMatrix) -> SystemMatrix:
        """An operator apart with the system's ties (gb.Tie) eliminated, as the system's own
        operators are (``T^T A T``, zeros on the slaves' diagonal); the assembly's share
        (:meth:`add_to_assembly`) is eliminated with the rest by ``System.finish``."""
        s = self.system
        if s._tie_c.size:
            s.eliminate_ties(0.0, K=A.blocks, r=np.zeros(s.ndof))
        return A

    def stiffness(self, state: State) -> SystemMatrix:
        """``d forces / dx`` at held velocities (see the module: spin softening, and the propeller
        moment's turning)."""
        return self._tied(self.tangent(state, np.zeros((self.system.n_nodes, 3, 3)), 0.0))

    def gyroscopic(self, state: State) -> SystemMatrix:
        """The frame's velocity operator ``d forces / d(v, omega)``: Coriolis ``M (x) 2
        skew(Omega)`` and the sections' gyroscopic blocks ``R G_W R^T`` (at rest: ``J_s
        skew(Omega) + skew(Omega) J_s - skew(J_s Omega)``)."""
        Rt = np.transpose(so3.quat_to_matrix(state.q), (0, 2, 1))
        return self._tied(self.tangent(state, Rt, 1.0, 0.0))

    def add_to_assembly(self, state: State, want_K=True, D=None, cv: float = 0.0):
        """Add the frame's forces to the system's residual (and their tangent, the velocities
        depending on the increments through ``cv`` and ``D`` as in :meth:`tangent`; a static
        problem: ``cv = 0``) between ``System.begin`` and ``System.finish``; returns the squared
        sizes of the forces and moments."""
        s = self.system
        f = self.forces(state)
        r = s.r.reshape(-1, 6)
        r[s.perm] += f
        if want_K:  # straight into the system's tangent
            couplings = s.tangent_for_adding()
            self._add_tangent(s.K, couplings, state, np.zeros((s.n_nodes, 3, 3)) if D is None else D, cv)
        return float(np.sum(f[:, :3] ** 2)), float(np.sum(f[:, 3:] ** 2))


def steady_state(system: System, rotation: Rotation, state: State | None = None, *, time: float = 0.0,
                 factor: float = 1.0, newton_settings: NewtonSettings | None = None, max_cuts: int = 12) -> State:
    """The steady state of ``system`` in the frame of ``rotation`` under the model's loads at
    ``factor`` (time ``time``), by Newton from ``state`` (default the reference); the speed is
    raised from the start state's in steps, halved where Newton fails (``max_cuts`` times)."""
    from .integrators import _increment_norm, _relative
    from .solver import ConvergenceError

    settings = newton_settings or NewtonSettings()
    st0 = (state or system.initial_state()).copy()
    start = float(st0.aux.get("rotation_speed", 0.0)) if state is not None else 0.0
    target = float(rotation.speed)
    done, step, cuts = start, target - start, 0
    while True:
        sp = done + step if abs(target - done) > abs(step) else target
        frame = RotatingFrame(system, rotation.at(sp))
        st = st0.copy()
        if system.prescribed:
            system.update(st, system.prescribed_increment(st, time, factor))

        def evaluate(want_K=True, st=st, frame=frame):
            system.begin(want_K)
            _, ru, rr = system.internal(st, want_K)
            fu, fr = system.external(st, time, factor, want_K)
            cu, cr = frame.add_to_assembly(st, want_K)
            system.finish()
            return (system.r, None, *_relative(system, ru + fu + cu, rr + fr + cr))

        res = newton(evaluate, lambda K, r: system.solve(), lambda dx, st=st: system.update(st, dx),
                     _increment_norm(system), settings)
        if res.converged and st.is_finite():
            st0, done = st, sp
            st0.aux["rotation_speed"] = np.float64(sp)
            if sp == target:
                st0.t = float(time)
                return st0
            continue
        cuts += 1
        if cuts > max_cuts:
            raise ConvergenceError(f"the steady state at rotation speed {target:g} rad/s did not converge (reached "
                                   f"{done:g} rad/s; {res.message or 'no convergence'})")
        step = 0.5 * (sp - done)


def solve_dynamic(model, rotation: Rotation, t_end: float, dt: float, integrator=None, *, initial_state=None,
                  perturbation=None, newton=None, **options):
    """A transient run in the frame of ``rotation`` (turning at a constant rate): the equations of
    the relative motion, with the frame's centrifugal, Coriolis and gyroscopic terms in the
    residual and their consistent tangent (:meth:`RotatingFrame.tangent`, the same terms as the
    rotating modes' ``K_frame``, ``C_frame``).  Positions, rotations, velocities and the results
    are those relative to the frame; the model's loads are fixed in it; the frame's inertial
    forces count as loads in the reported ``external_work`` (Coriolis does no work), so the energy
    balance of the relative motion closes.

    ``initial_state``: a state of the model's system, default the steady state at this speed
    (:func:`steady_state`); ``perturbation`` (n, 6): nodal increments (ux..rz per node) added to it
    first, e.g. a small multiple of a rotating mode's shape.  ``integrator``: Newmark (default) or
    generalised-alpha; ``options`` go to :func:`gebeam.solver.solve_dynamic` (``output_every``,
    ``sections``, ``tolerance``, ...).  ``info["rotation"]`` records the frame.

    >>> import gebeam as gb
    >>> sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1e-8)
    >>> model = gb.Model(beams=[blade("blade", 1.0, n_elements=4, section=sec)], supports=[gb.Clamped("blade.start")])
    >>> r = solve_dynamic(model, Rotation(speed=6.0), t_end=0.1, dt=0.05)  # at rest at the steady state
    >>> bool(np.abs(r.data["v"]).max() < 1e-9)
    True
    """
    from .integrators import EnergyMomentum
    from .solver import solve_dynamic as _solve_dynamic

    if isinstance(integrator, EnergyMomentum):
        raise ValueError("energy_momentum does not run in a rotating frame: use newmark or generalized_alpha")
    system = System(model.discretize())
    settings = newton if isinstance(newton, NewtonSettings) else None
    state = (steady_state(system, rotation, newton_settings=settings) if initial_state is None
             else initial_state.copy())
    state.dynamic = False  # accelerations from the balance in the frame
    if perturbation is not None:
        dx = np.array(perturbation, float).reshape(system.n_nodes, 6)
        dx[system.fixed_by_node] = 0.0
        system.update(state, dx)
    system.frame = RotatingFrame(system, rotation)
    # the frame travels with the state (a restart goes on in it: frame_of_state)
    state.aux["rotating_frame"] = np.r_[float(rotation.speed), rotation.axis, rotation.origin]
    res = _solve_dynamic(model, t_end, dt, integrator, newton, initial_state=state, system=system, **options)
    res.info["rotation"] = {"speed": float(rotation.speed), "axis": list(rotation.axis),
                            "origin": list(rotation.origin)}
    return res


def frame_of_state(model, state: State) -> System:
    """A :class:`System` of ``model`` in the rotating frame a state of :func:`solve_dynamic`
    records (``state.aux["rotating_frame"]``: speed, axis, origin), for a restart."""
    v = np.asarray(state.aux["rotating_frame"], float)
    system = System(model.discretize())
    system.frame = RotatingFrame(system, Rotation(float(v[0]), tuple(v[1:4]), tuple(v[4:7])))
    return system


def rotating_modes(model, rotation: Rotation, n_modes: int = 10, *, system: System | None = None,
                   state: State | None = None, rayleigh=(0.0, 0.0), newton_settings=None, start=None) -> ModalResult:
    """The modes of ``model`` spinning with ``rotation`` about its steady state: centrifugal
    stiffening (the tension of the steady state), spin softening and Coriolis coupling; a
    :class:`~gebeam.modal.ModalResult` (``info["rotation_speed"]``, ``info["steady_state"]``).
    ``state``: a start for the steady state's Newton (e.g. the one of a nearby speed)."""
    system = system or System(model.discretize())
    st = steady_state(system, rotation, state, newton_settings=newton_settings)
    frame = RotatingFrame(system, rotation)
    K = system.stiffness(st) + frame.stiffness(st)
    M = system.mass(st)
    C = system.damping_gyroscopic(st) + frame.gyroscopic(st)
    alpha, beta = (float(v) for v in rayleigh)
    if alpha:
        C = C + alpha * M
    if beta:
        from .modal import _without_fixed_diagonal

        C = C + beta * _without_fixed_diagonal(system, system.stiffness(st))
    info = {"about": "rotating steady state", "rotation_speed": float(rotation.speed),
            "rotation_axis": list(rotation.axis), "rotation_origin": list(rotation.origin),
            "rayleigh": [alpha, beta]}
    start = None if start is None else np.asarray(start).reshape(len(start), -1).T
    out = modes_of_operators(system, st, K, C, M, n_modes, info=info, start=start)
    out.info["steady_state"] = st
    return out


def campbell(model, rotation: Rotation, speeds, n_modes: int = 6, rayleigh=(0.0, 0.0), newton_settings=None):
    """A Campbell diagram: the modes at each rotation speed of ``speeds`` (rad/s, increasing),
    each steady state solved from the previous one, tracked by MAC; a
    :class:`~gebeam.modal_sweep.ModalSweep` whose parameter is the rotation speed
    (:func:`per_rev_lines` gives the 1P, 2P, ... excitation lines)."""
    from .modal_sweep import track

    speeds = np.asarray(speeds, float)
    if speeds.ndim != 1 or speeds.size < 1 or not np.all(np.isfinite(speeds)):
        raise ValueError("speeds must be a non-empty list of finite numbers")
    if np.any(np.diff(speeds) <= 0):
        raise ValueError("speeds must increase")
    system = System(model.discretize())
    results, state = [], None
    for w in speeds:
        r = rotating_modes(model, rotation.at(w), n_modes, system=system, state=state, rayleigh=rayleigh,
                           newton_settings=newton_settings, start=None if not results else results[-1].shapes)
        state = r.info.pop("steady_state")
        results.append(r)
    sw = track(results, speeds, "rotation_speed")
    sw.info = {"n_modes": int(n_modes), "rotation_axis": list(rotation.axis),
               "rotation_origin": list(rotation.origin)}
    return sw


def per_rev_lines(speeds, orders=(1, 2, 3, 4, 5, 6)) -> dict:
    """The excitation lines of a Campbell diagram: ``{"1P": f, "2P": ...}``, frequency in Hz of
    k times the rotation speed (rad/s) at each speed."""
    speeds = np.asarray(speeds, float)
    return {f"{k}P": k * speeds / (2 * np.pi) for k in orders}
