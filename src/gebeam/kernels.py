"""Compiled element and nodal kernels: internal forces, consistent tangents, inertia, updates.

Each kernel loops over all elements (or nodes) in compiled code and scatters straight into the
global residual ``r`` and the band storage ``ab`` of the tangent (LAPACK ``gbsv`` layout,
``ab[kl + ku + i - j, j] = K[i, j]``).  Rows and columns of fixed DOFs are skipped; the caller puts
ones on their diagonal.  ``dof0[node]`` is the first global DOF of a node (ux uy uz rx ry rz).

Formulation (Simo 1985; Simo & Vu-Quoc 1986): at every Gauss point the section rotation Lambda and
the material curvature K are kept and updated with the interpolated spatial increments, seed eq.
(20)-(21): ``Lambda <- exp(sum N_I dtheta_I) Lambda`` and ``K <- K + Lambda^T dexp(dth) dth'``.
Strains are ``Gamma = Lambda^T phi' - Lambda0^T X'`` and ``K - K0`` (zero in the reference state,
also for curved beams); resultants ``[N; M] = C [Gamma; K - K0]`` (eq. 12), spatial ``n = Lambda N``,
``m = Lambda M``.  The tangent is the sum of the material part ``B^T (Pi C Pi^T) B`` and the
geometric part (eq. 23), with ``B_I = [[N_I' 1, N_I skew(phi')], [0, N_I' 1]]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .so3 import dexpmat, hat, qexp, qmat, qmul, qnormalize


@njit(cache=True)
def _add(ab, kl, ku, fixed, i, j, v):
    if fixed[i] or fixed[j]:
        return
    ab[kl + ku + i - j, j] += v


@njit(cache=True)
def beam_internal(x, conn, Qg, Kg, K0, Gamma0, N, dNds, wJ, C, dof0, fixed, r, ab, kl, ku,
                  want_K, sect):
    """Internal forces (+ tangent) of one element group.  Returns (strain energy, sum of squares of
    element translational forces, same for moments) -- the last two give the residual's scale.
    If ``sect`` has shape (ne, nq, 18) it receives [Gamma, K-K0, N, M, n, m] per Gauss point."""
    ne, nen = conn.shape
    nq = N.shape[0]
    energy = 0.0
    ref_u = 0.0
    ref_r = 0.0
    want_sect = sect.shape[0] == ne
    fe = np.zeros((nen, 6))
    Ke = np.zeros((nen * 6, nen * 6))
    eye = np.eye(3)
    for e in range(ne):
        fe[:] = 0.0
        if want_K:
            Ke[:] = 0.0
        for g in range(nq):
            dphi = np.zeros(3)
            for a in range(nen):
                dphi += dNds[e, g, a] * x[conn[e, a]]
            Lam = qmat(Qg[e, g])
            eps = np.empty(6)
            eps[:3] = Lam.T @ dphi - Gamma0[e, g]
            eps[2] -= 1.0
            eps[3:] = Kg[e, g] - K0[e, g]
            S = C[e] @ eps  # material N, M (eq. 12)
            nsp = Lam @ S[:3]
            msp = Lam @ S[3:]
            w = wJ[e, g]
            energy += 0.5 * w * (eps @ S)
            if want_sect:
                sect[e, g, 0:6] = eps
                sect[e, g, 6:12] = S
                sect[e, g, 12:15] = nsp
                sect[e, g, 15:18] = msp
            nxp = np.cross(nsp, dphi)
            for a in range(nen):
                Na = N[g, a]
                dNa = dNds[e, g, a]
                fe[a, :3] += w * dNa * nsp
                fe[a, 3:] += w * (dNa * msp + Na * nxp)
            if not want_K:
                continue
            # spatial stiffness c = Pi C Pi^T in 3x3 blocks
            c11 = Lam @ C[e, :3, :3] @ Lam.T
            c12 = Lam @ C[e, :3, 3:] @ Lam.T
            c21 = Lam @ C[e, 3:, :3] @ Lam.T
            c22 = Lam @ C[e, 3:, 3:] @ Lam.T
            P = hat(dphi)
            c11P = c11 @ P
            c21P = c21 @ P
            Pc11 = P @ c11
            Pc12 = P @ c12
            Pc11P = Pc11 @ P
            nh = hat(nsp)
            mh = hat(msp)
            ndp = np.outer(nsp, dphi) - (nsp @ dphi) * eye
            for a in range(nen):
                Na = N[g, a]
                dNa = dNds[e, g, a]
                for b in range(nen):
                    Nb = N[g, b]
                    dNb = dNds[e, g, b]
                    ia = 6 * a
                    ib = 6 * b
                    for i in range(3):
                        for j in range(3):
                            uu = dNa * dNb * c11[i, j]
                            ut = dNa * (Nb * c11P[i, j] + dNb * c12[i, j]) - dNa * Nb * nh[i, j]
                            tu = -Na * dNb * Pc11[i, j] + dNa * dNb * c21[i, j] + Na * dNb * nh[i, j]
                            tt = (-Na * (Nb * Pc11P[i, j] + dNb * Pc12[i, j])
                                  + dNa * (Nb * c21P[i, j] + dNb * c22[i, j])
                                  - dNa * Nb * mh[i, j] + Na * Nb * ndp[i, j])
                            Ke[ia + i, ib + j] += w * uu
                            Ke[ia + i, ib + 3 + j] += w * ut
                            Ke[ia + 3 + i, ib + j] += w * tu
                            Ke[ia + 3 + i, ib + 3 + j] += w * tt
        for a in range(nen):
            da = dof0[conn[e, a]]
            for i in range(6):
                if i < 3:
                    ref_u += fe[a, i] * fe[a, i]
                else:
                    ref_r += fe[a, i] * fe[a, i]
                if not fixed[da + i]:
                    r[da + i] += fe[a, i]
            if want_K:
                for b in range(nen):
                    db = dof0[conn[e, b]]
                    for i in range(6):
                        for j in range(6):
                            _add(ab, kl, ku, fixed, da + i, db + j, Ke[6 * a + i, 6 * b + j])
    return energy, ref_u, ref_r


@njit(cache=True)
def update_gauss(conn, N, dNds, Qg, Kg, dth):
    """Seed eq. (21) in incremental form: interpolate the nodal spatial rotation increments ``dth``
    (n, 3) to the Gauss points and update their rotation and curvature."""
    ne, nen = conn.shape
    nq = N.shape[0]
    for e in range(ne):
        for g in range(nq):
            th = np.zeros(3)
            dth_s = np.zeros(3)
            for a in range(nen):
                th += N[g, a] * dth[conn[e, a]]
                dth_s += dNds[e, g, a] * dth[conn[e, a]]
            q = qnormalize(qmul(qexp(th), Qg[e, g]))
            Qg[e, g] = q
            Kg[e, g] += qmat(q).T @ (dexpmat(th) @ dth_s)


@njit(cache=True)
def update_nodes(x, q, dx):
    """Nodal update: ``x += du``, ``q <- exp(dtheta) q`` (multiplicative, seed 'configuración
    ajustada')."""
    for i in range(x.shape[0]):
        for k in range(3):
            x[i, k] += dx[i, k]
        q[i] = qnormalize(qmul(qexp(dx[i, 3:]), q[i]))


@njit(cache=True)
def mass_apply(conn, Me, vec, coef, dof0, fixed, r, ab, kl, ku, want_K):
    """Translational consistent mass: ``r += M vec`` and ``K += coef M`` (M = Me (x) 1_3)."""
    ne, nen = conn.shape
    for e in range(ne):
        for a in range(nen):
            da = dof0[conn[e, a]]
            for b in range(nen):
                m = Me[e, a, b]
                db = dof0[conn[e, b]]
                nb = conn[e, b]
                for i in range(3):
                    if not fixed[da + i]:
                        r[da + i] += m * vec[nb, i]
                    if want_K:
                        _add(ab, kl, ku, fixed, da + i, db + i, coef * m)


@njit(cache=True)
def mass_times(conn, Me, vec, out):
    """``out += M vec`` for the translational mass (momentum, kinetic energy)."""
    ne, nen = conn.shape
    for e in range(ne):
        for a in range(nen):
            for b in range(nen):
                out[conn[e, a]] += Me[e, a, b] * vec[conn[e, b]]


@njit(cache=True)
def rot_inertia(q, W, A, J, D, ca, cv, mu, dof0, fixed, r, ab, kl, ku, want_K):
    """Nodal rotational inertia (seed eqs. 10, 14, 18) plus angular damping ``mu``.

    Moment ``m = R (J A + W x J W) + mu R J W`` with R the node's rotation from the reference, W, A
    its material angular velocity and acceleration and J its inertia in reference axes.  The
    integrator gives ``dA = ca D dtheta`` and ``dW = cv D dtheta`` for a spatial iterative rotation
    ``dtheta`` (Newmark: D = R_n^T T(theta), ca = 1/(beta h^2), cv = gamma/(beta h)); the tangent is
    ``-skew(m) + R [ca J + cv (skew(W) J - skew(J W)) + mu cv J] D``.
    """
    n = q.shape[0]
    for i in range(n):
        R = qmat(q[i])
        JW = J[i] @ W[i]
        mm = J[i] @ A[i] + np.cross(W[i], JW) + mu * JW
        msp = R @ mm
        d = dof0[i] + 3
        for k in range(3):
            if not fixed[d + k]:
                r[d + k] += msp[k]
        if want_K:
            Kt = R @ ((ca * J[i] + cv * (hat(W[i]) @ J[i] - hat(JW)) + mu * cv * J[i]) @ D[i]) - hat(msp)
            for k in range(3):
                for l in range(3):
                    _add(ab, kl, ku, fixed, d + k, d + l, Kt[k, l])


@njit(cache=True)
def add_blocks(nodes, rows_off, cols_off, blocks, dof0, fixed, ab, kl, ku):
    """Add 3x3 ``blocks[k]`` at (node DOF + rows_off, node DOF + cols_off) of each node."""
    for k in range(nodes.shape[0]):
        d = dof0[nodes[k]]
        for i in range(3):
            for j in range(3):
                _add(ab, kl, ku, fixed, d + rows_off + i, d + cols_off + j, blocks[k, i, j])
