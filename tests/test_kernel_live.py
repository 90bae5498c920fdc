"""The element sweep over an element's live components against the sweep over all six, to the bit.

``kernels.beam_internal`` forms an element's Gauss-point tangent matrices and node-pair blocks for
its live components alone: those free at one of its nodes at least (a plane model's ux, uy, rz).
The rows and columns of the others are zero in the element's blocks anyway (they are fixed at both
nodes of every block), so the sweep must give the matrix the six-component sweep gives once the
fixed DOFs' rows and columns are zeroed: the same entries bit for bit (each is computed by the
same products summed in the same order), the blocks the sweep sets set whole (the tangent is
filled with NaN before it, so that an entry a set-block leaves out shows), and the residual, the
strain energy and the force scales unchanged.  The six-component sweep is the path of every 3D
model; the kernel reference tests (tests/test_kernel_reference.py) check it against an independent
implementation, and this file carries that check over to the live-component path.
"""

from __future__ import annotations

import numpy as np
import pytest

import gebeam as gb
from gebeam.compiled import kernels
from gebeam.system import System


def _system(order, supports, n_elements, condense):
    sec = gb.Section(EA=3.0, GA1=2.0, GA2=2.5, GJ=1.0, EI1=1.5, EI2=0.8, rhoA=1.3, rhoI=(0.7, 0.9, 1.2))
    beam = gb.Line("b", (0.0, 0.0, 0.0), (1.2, 0.3, 0.0), n_elements=n_elements, order=order, section=sec)
    model = gb.Model(beams=[beam], supports=supports)
    return System(model.discretize(), condense=condense, condense_min_elements=1)


def _deformed(system, fixed_components, seed):
    """A state after random increments in the DOFs the model leaves free."""
    rng = np.random.default_rng(seed)
    st = system.initial_state()
    L = system.disc.length
    for _ in range(3):
        dx = np.concatenate([rng.normal(size=(system.n_nodes, 3)) * 0.05 * L,
                             rng.normal(size=(system.n_nodes, 3)) * 0.4], axis=1)
        dx[:, fixed_components] = 0.0
        system.update(st, dx)
    return st


def _sweep(system, st, fixed, want_K):
    """The sweep's residual, tangent (from NaN), couplings and returned sums, with ``fixed``."""
    g = system.disc.groups[0]
    Qg, Kg = st.gauss[0]
    r = np.zeros_like(system.r)
    K = np.full_like(system.K, np.nan)
    Kbi, Kib = (np.full_like(a, np.nan) for a in system.couplings[0])
    vec = np.random.default_rng(3).normal(size=(system.n_nodes, 3))  # an acceleration field
    Kn = np.random.default_rng(4).normal(size=(system.n_nodes, 3, 3))  # rotational-inertia blocks
    own = np.zeros((g.conn.shape[0], g.conn.shape[1]), dtype=bool)
    own[:, 0] = True
    own[-1, -1] = True
    out = kernels.beam_internal(st.x, g.conn, Qg, Kg, g.K0, g.Gamma0, g.N, g.dNds, g.wJ, g.C, system.dof0, fixed, r,
                                K, system.block_bandwidth, want_K, system._empty_sect, g.Me, vec, 7.0, Kn, own,
                                system._first_writers[0], Kbi, Kib)
    return out, r, K, Kbi, Kib


def _zero_fixed(K, Kbi, Kib, system, fixed):
    """The rows and columns of fixed DOFs zeroed in the band's blocks that the sweep writes (the
    others are NaN whole) and in the couplings (nothing else changed)."""
    K = K.copy()
    bw, nn = system.block_bandwidth, K.shape[0]
    fixed_pos = fixed.reshape(nn, 6)
    for i in range(nn):
        for d in range(-bw, bw + 1):
            if 0 <= i + d < nn and not np.isnan(K[i, bw + d]).all():
                K[i, bw + d][fixed_pos[i], :] = 0.0
                K[i, bw + d][:, fixed_pos[i + d]] = 0.0
    Kbi, Kib = Kbi.copy(), Kib.copy()
    conn = system.disc.groups[0].conn
    for e in range(Kbi.shape[0]):
        ends = [system.dof0[conn[e, 0]], system.dof0[conn[e, -1]]]
        inner = [system.dof0[n] for n in conn[e, 1:-1]]
        rows_b = np.concatenate([fixed[d:d + 6] for d in ends])
        cols_i = np.concatenate([fixed[d:d + 6] for d in inner])
        Kbi[e][rows_b, :] = 0.0
        Kbi[e][:, cols_i] = 0.0
        Kib[e][cols_i, :] = 0.0
        Kib[e][:, rows_b] = 0.0
    return K, Kbi, Kib


PLANE = [2, 3, 4]  # uz, rx, ry: a plane model's fixed components (3 live)
CASES = [
    # order, supports, elements, condensed, the components fixed everywhere
    (2, [gb.Support("b", dofs=["uz", "rx", "ry"])], 5, False, PLANE),  # the seed's P4: k = 3, no support
    (1, [gb.Support("b", dofs=["uz", "rx", "ry"]), gb.Clamped("b.start")], 4, False, PLANE),  # a clamp
    (3, [gb.Support("b", dofs=["uz", "rx", "ry"]), gb.Support("b.end", dofs=["ux"])], 3, True, PLANE),  # condensed
    (2, [gb.Support("b", dofs=["uz"]), gb.Clamped("b.end")], 3, True, [2]),  # k = 5, condensed
]
IDS = ["plane-order2", "plane-clamped-order1", "plane-condensed-order3", "uz-fixed-condensed-order2"]


@pytest.mark.parametrize("order,supports,n_elements,condense,fixed_components", CASES, ids=IDS)
def test_live_components_sweep_equals_full_sweep(order, supports, n_elements, condense, fixed_components):
    system = _system(order, supports, n_elements, condense)
    fixed = system.fixed
    assert fixed.reshape(-1, 6)[:, fixed_components].all()  # the components are fixed at every node
    st = _deformed(system, fixed_components, seed=order)
    for want_K in (True, False):
        out_live, r_live, K_live, Kbi_live, Kib_live = _sweep(system, st, fixed, want_K)
        out_full, r_full, K_full, Kbi_full, Kib_full = _sweep(system, st, np.zeros_like(fixed), want_K)
        # the residual's fixed entries are left alone with either
        r_full[fixed] = 0.0
        assert np.array_equal(r_live, r_full)
        assert out_live[0] == out_full[0]  # strain energy
        assert out_live[1:] == out_full[1:]  # the force scales (of all entries, fixed or not)
        if not want_K:
            continue
        K_full, Kbi_full, Kib_full = _zero_fixed(K_full, Kbi_full, Kib_full, system, fixed)
        # bit for bit, NaN where no element writes (the band's corners) in both
        assert np.array_equal(K_live, K_full, equal_nan=True)
        assert np.array_equal(Kbi_live, Kbi_full, equal_nan=True)
        assert np.array_equal(Kib_live, Kib_full, equal_nan=True)
        if condense:
            assert Kbi_live.size and not np.isnan(Kbi_live).any()
        written = ~np.isnan(K_live)
        assert written.any() and np.abs(K_live[written]).max() > 1.0  # a real tangent was compared
