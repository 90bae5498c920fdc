"""Problems of the integrator comparison (docs/integrators.md) and of tests/test_integrators.py.

Data from ``references.md`` and issue 6; P1 as chosen by the project (the example
``p1_damped_cantilever``).  Each builder returns a :class:`gebeam.Model`.
"""

from __future__ import annotations

import math

import numpy as np

import gebeam as gb

PLANE = ("uz", "rx", "ry")  # in-plane motion in (x, y)


def _sym(EA, GA, EI, rhoA, rhoI):
    return gb.Section(EA=EA, GA1=GA, GA2=GA, EI1=EI, EI2=EI, GJ=EI, rhoA=rhoA, rhoI=rhoI)


def p1_damped_cantilever():
    """P1: 10 linear elements, L = 10, EA = GA = 1e4, EI = 1.2e3, rhoA = 1, rhoI = 0.12; tip force
    20 Hat(1, 2) along y; damping mu = 0.25 on [6, 12] and [18, 24]; in-plane."""
    rhoI = 1.2e3 / 1e4
    sec = _sym(1e4, 1e4, 1.2e3, 1.0, (rhoI, rhoI, 2 * rhoI))
    return gb.Model(beams=[gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=1, section=sec)],
                    supports=[gb.Clamped("beam.start"), gb.Support("all", PLANE)],
                    loads=[gb.PointLoad("beam.end", force=(0, 20, 0), amplitude=gb.Hat(t_peak=1.0, t1=2.0))],
                    damping=[gb.Damping(mu=0.25, kind="linear", windows=[(6.0, 12.0), (18.0, 24.0)])])


def p3_cantilever(follower=True):
    """P3: steel bar L = 10, 10 quadratic elements, tip load 1e4 sin(2t) along y (follower or dead)."""
    sec = _sym(1.57e9, 1.57e9, 9.82e5, 61.7, 3.86e-2)
    return gb.Model(beams=[gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=2, section=sec)],
                    supports=[gb.Clamped("beam.start"), gb.Support("all", PLANE)],
                    loads=[gb.PointLoad("beam.end", force=(0, 1e4, 0), amplitude=gb.Sine(omega=2.0),
                                        follower=follower)])


def p4_flying_beam(EI=500.0):
    """P4: free beam (6, 0) - (0, 8), 5 quadratic elements, EA = GA = 1e4, rhoA = 1,
    rhoI = diag(10, 10, 20); force (8, 0) and moment -80 about z on [0, 2.5] (dead)."""
    sec = _sym(1e4, 1e4, EI, 1.0, (10.0, 10.0, 20.0))
    return gb.Model(beams=[gb.Line("beam", (6, 0, 0), (0, 8, 0), n_elements=5, order=2, section=sec)],
                    loads=[gb.PointLoad("beam.start", force=(8, 0, 0), moment=(0, 0, -80),
                                        amplitude=gb.Rectangular(t1=2.5))])


def right_angle_cantilever(n_per_leg=5, order=2):
    """Right-angle cantilever (Simo & Vu-Quoc 1988; issue 6): legs 10 + 10, clamped at (0, 0, 0), elbow at
    (0, 10, 0), tip at (-10, 10, 0); EA = GA = 1e6, EI = GJ = 1e3, rhoA = 1, rhoI = diag(10, 10, 20);
    elbow force along z: 50 t on [0, 1], 50 (2 - t) on [1, 2], zero after."""
    sec = _sym(1e6, 1e6, 1e3, 1.0, (10.0, 10.0, 20.0))
    beam = gb.Polyline("frame", [(0, 0, 0), (0, 10, 0), (-10, 10, 0)], n_elements=n_per_leg, order=order,
                       section=sec)
    return gb.Model(beams=[beam], node_sets=[gb.NodeSet("elbow", near=[(0, 10, 0)])],
                    supports=[gb.Clamped("frame.start")],
                    loads=[gb.PointLoad("elbow", force=(0, 0, 50.0), amplitude=gb.Hat(t_peak=1.0, t1=2.0))])


SPIN_T, SPIN_W = 15.0, 4.0


def spin_up_angle(t, T=SPIN_T, W=SPIN_W):
    """psi(t) = (W/T)(t^2/2 + (T/2pi)^2 (cos(2 pi t/T) - 1)) for t <= T, W (t - T/2) after."""
    c = T / (2.0 * math.pi)
    if t <= T:
        return (W / T) * (0.5 * t * t - 2.0 * c * c * math.sin(math.pi * t / T) ** 2)
    return W * (t - 0.5 * T)


def spin_up(n_elements=10, order=2):
    """Spin-up (Kane, Ryan & Banerjee 1987): L = 10, EA = 2.8e7, GA = 1e7, EI = GJ = 1.4e4, rhoA = 1.2,
    rhoI = diag(6e-4, 6e-4, 1.2e-3); root pinned, its rotation about z prescribed as psi(t)."""
    sec = gb.Section(EA=2.8e7, GA1=1e7, GA2=1e7, EI1=1.4e4, EI2=1.4e4, GJ=1.4e4, rhoA=1.2,
                     rhoI=(6e-4, 6e-4, 1.2e-3))
    return gb.Model(beams=[gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=n_elements, order=order,
                                   section=sec)],
                    supports=[gb.Support("beam.start", ("ux", "uy", "uz")), gb.Support("all", PLANE)],
                    prescribed=[gb.PrescribedRotation("beam.start", axis=(0, 0, 1), amplitude=spin_up_angle)])


def nonlinear_3d():
    """A smooth nonlinear 3D problem for convergence orders: a cantilever L = 10 (4 quadratic elements,
    EA = GA = 1e4, EI = GJ = 500, rhoA = 1, rhoI = diag(10, 10, 20)) under a tip force and a tip moment
    out of every plane, amplitude sin(t) (tip rotations of order 1 rad)."""
    sec = _sym(1e4, 1e4, 500.0, 1.0, (10.0, 10.0, 20.0))
    return gb.Model(beams=[gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=4, order=2, section=sec)],
                    supports=[gb.Clamped("beam.start")],
                    loads=[gb.PointLoad("beam.end", force=(0, 30, 20), moment=(60, 0, 80),
                                        amplitude=gb.Sine(omega=1.0))])


def rotation_error(q, q_ref):
    """Largest nodal rotation angle between two sets of quaternions."""
    from gebeam import so3

    return float(np.max(np.linalg.norm(so3.rotvec_from_quat(so3.quat_mul(q, so3.quat_conj(q_ref))), axis=-1)))
