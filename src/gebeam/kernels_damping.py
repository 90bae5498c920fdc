"""Compiled kernel of the stiffness-proportional (strain-rate) damping of the rod.

A viscous section stress proportional to the material strain rates (Rayleigh's stiffness-
proportional damping, the Kelvin-Voigt rod):

    [N_d; M_d] = mu_k C [dGamma/dt; dK/dt],      C = diag(GA1, GA2, EA, EI1, EI2, GJ) (or full)

The material strain rates of ``Gamma = Lambda^T phi' - Lambda0^T X'`` and ``K = axial(Lambda^T
Lambda')`` follow from the velocities exactly (``dLambda/dt = skew(w) Lambda``, w the spatial
angular velocity): ``dGamma/dt = Lambda^T (v' - w x phi')`` and ``dK/dt = Lambda^T w'``.  In
spatial form, with ``c = Pi C Pi^T`` (Pi = diag(Lambda, Lambda)) and the spatial rates
``s = [v' - w x phi'; w']``, the spatial damping stresses are ``sigma = [n_d; m_d] = mu_k c s``.
They are zero under any rigid motion (v = v0 + w x x, w constant along the beam: ``v' = w x phi'``,
``w' = 0``): the damping is objective.  The velocities v and w are interpolated from the nodes as
the increments are (seed eq. 20), the nodal ``w_I = R_I W_I``.  Their virtual work has the form of
the elastic one (seed eq. 15), so the nodal forces are

    f_a = int N_a' n_d,      m_a = int N_a' m_d + N_a n_d x phi',

and their power ``int s . sigma = mu_k int s^T c s >= 0`` is the dissipation.

Tangent.  The integrator gives the velocities' dependence on the iterative increments
(``dv = cv du``; ``dW = cv D dtheta``, D per node: Newmark and generalised-alpha ``R0^T
T(theta)``); the spatial ``w_I = R_I W_I`` then varies as ``dw_I = E_I dtheta_I`` with ``E_I = cv
R_I D_I - skew(w_I)`` (the second term: the turning of the section at held material W).  With
``theta_g = sum N_b dtheta_b``, ``dc = Theta c - c Theta`` (Theta = diag(skew(theta_g),
skew(theta_g))), the linearised stresses per node b are::

    d sigma / du_b     = mu_k N_b' c[:, :3] (cv 1 - skew(w_g))
    d sigma / dtheta_b = N_b (-[skew(n_d); skew(m_d)] + mu_k c [skew(s_g); skew(s_k)])
                         + mu_k (N_b c[:, :3] skew(phi') + N_b' c[:, 3:]) E_b

and the element tangent ``K_ab = int N_a' [d sigma] + N_a [0; -skew(phi') d n_d + N_b' skew(n_d) (u
columns)]``.  The terms from the configuration at held velocities (every term but the ``cv`` ones)
carry the factor ``ck``: ``ck = 1`` in the dynamics; ``ck = 0``, ``cv = 1``, ``D_I = R_I^T`` gives
the velocity operator ``dr/d(v, omega)`` of the modal analyses (``mu_k`` times the material
stiffness at rest), ``cv = 0``, ``ck = 1`` the stiffness of a moving state at held velocities.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _qmat_into, _skew


@njit(cache=True, nogil=True)
def node_rates(q, W, D, cv, ck, w, E):
    """Per node: the spatial angular velocity ``w = R W`` and ``E = cv R D - ck skew(w)``, the
    derivative of w with respect to the node's spatial iterative rotation."""
    R = np.zeros((3, 3))
    for i in range(q.shape[0]):
        _qmat_into(q[i], R)
        for k in range(3):
            w[i, k] = R[k, 0] * W[i, 0] + R[k, 1] * W[i, 1] + R[k, 2] * W[i, 2]
        for k in range(3):
            for l in range(3):
                E[i, k, l] = cv * (R[k, 0] * D[i, 0, l] + R[k, 1] * D[i, 1, l] + R[k, 2] * D[i, 2, l])
        w0, w1, w2 = ck * w[i, 0], ck * w[i, 1], ck * w[i, 2]
        E[i, 0, 1] += w2
        E[i, 0, 2] -= w1
        E[i, 1, 0] -= w2
        E[i, 1, 2] += w0
        E[i, 2, 0] += w1
        E[i, 2, 1] -= w0


@njit(cache=True, nogil=True)
def strain_rate_damping(x, v, w, E, conn, Qg, N, dNds, wJ, C, mu, cv, ck, dof0, fixed, r, K, bw, want_K,
                        Kbi, Kib):
    """Add the strain-rate damping forces of one element group to ``r`` and, if ``want_K``, their
    tangent to ``K`` (added, never set: it runs after the element sweep; a condensed group's
    end-interior couplings are added to ``Kbi``, ``Kib``).  ``w`` and ``E`` are the nodes' spatial
    angular velocities and their derivatives (:func:`node_rates`).  Returns (dissipated power,
    sum of squares of the element damping forces, same for the moments)."""
    ne, nen = conn.shape
    nq = N.shape[0]
    cond = Kbi.shape[0] == ne
    power = 0.0
    ref_u = 0.0
    ref_r = 0.0
    fe = np.zeros((nen, 6))
    Ke = np.zeros((6 * nen, 6 * nen))
    dphi = np.zeros(3)
    dv = np.zeros(3)
    wg = np.zeros(3)
    dw = np.zeros(3)
    s = np.zeros(6)
    sig = np.zeros(6)
    Lam = np.zeros((3, 3))
    PC = np.zeros((6, 6))
    c = np.zeros((6, 6))
    P = np.zeros((3, 3))  # skew(phi')
    Sn = np.zeros((3, 3))  # skew(n_d)
    Sm = np.zeros((3, 3))  # skew(m_d)
    Ss = np.zeros((3, 3))  # skew(s_gamma)
    Sk = np.zeros((3, 3))  # skew(s_kappa)
    Mw = np.zeros((3, 3))
    Au = np.zeros((6, 3))  # mu c[:, :3] (cv 1 - ck skew(w_g)): d sigma/du_b per N_b'
    At = np.zeros((6, 3))  # ck (-[Sn; Sm] + mu c [Ss; Sk]): d sigma/dtheta_b per N_b
    cP = np.zeros((6, 3))  # mu c[:, :3] P
    Db = np.zeros((6, 6))  # d sigma / d(u_b, theta_b)
    PD = np.zeros((3, 6))  # skew(phi') Db[:3]
    for e in range(ne):
        fe[:] = 0.0
        if want_K:
            Ke[:] = 0.0
        for g in range(nq):
            for k in range(3):
                dphi[k] = 0.0
                dv[k] = 0.0
                wg[k] = 0.0
                dw[k] = 0.0
            for a in range(nen):
                na = conn[e, a]
                d = dNds[e, g, a]
                n_ = N[g, a]
                for k in range(3):
                    dphi[k] += d * x[na, k]
                    dv[k] += d * v[na, k]
                    wg[k] += n_ * w[na, k]
                    dw[k] += d * w[na, k]
            # spatial strain rates s = [v' - w x phi'; w']
            s[0] = dv[0] - (wg[1] * dphi[2] - wg[2] * dphi[1])
            s[1] = dv[1] - (wg[2] * dphi[0] - wg[0] * dphi[2])
            s[2] = dv[2] - (wg[0] * dphi[1] - wg[1] * dphi[0])
            s[3] = dw[0]
            s[4] = dw[1]
            s[5] = dw[2]
            _qmat_into(Qg[e, g], Lam)
            for I in range(6):  # c = Pi C Pi^T
                bi = 3 * (I // 3)
                i = I % 3
                for J in range(6):
                    PC[I, J] = Lam[i, 0] * C[e, bi, J] + Lam[i, 1] * C[e, bi + 1, J] + Lam[i, 2] * C[e, bi + 2, J]
            for I in range(6):
                for J in range(6):
                    bj = 3 * (J // 3)
                    j = J % 3
                    c[I, J] = PC[I, bj] * Lam[j, 0] + PC[I, bj + 1] * Lam[j, 1] + PC[I, bj + 2] * Lam[j, 2]
            wq = wJ[e, g]
            for I in range(6):
                acc = 0.0
                for J in range(6):
                    acc += c[I, J] * s[J]
                sig[I] = mu * acc
                power += wq * s[I] * sig[I]
            nx0 = sig[1] * dphi[2] - sig[2] * dphi[1]  # n_d x phi'
            nx1 = sig[2] * dphi[0] - sig[0] * dphi[2]
            nx2 = sig[0] * dphi[1] - sig[1] * dphi[0]
            for a in range(nen):
                dNa = dNds[e, g, a] * wq
                Na = N[g, a] * wq
                for k in range(3):
                    fe[a, k] += dNa * sig[k]
                fe[a, 3] += dNa * sig[3] + Na * nx0
                fe[a, 4] += dNa * sig[4] + Na * nx1
                fe[a, 5] += dNa * sig[5] + Na * nx2
            if not want_K:
                continue
            _skew(dphi[0], dphi[1], dphi[2], P)
            _skew(sig[0], sig[1], sig[2], Sn)
            _skew(sig[3], sig[4], sig[5], Sm)
            _skew(s[0], s[1], s[2], Ss)
            _skew(s[3], s[4], s[5], Sk)
            _skew(-ck * wg[0], -ck * wg[1], -ck * wg[2], Mw)  # cv 1 - ck skew(w_g)
            Mw[0, 0] = cv
            Mw[1, 1] = cv
            Mw[2, 2] = cv
            for I in range(6):
                for j in range(3):
                    Au[I, j] = mu * (c[I, 0] * Mw[0, j] + c[I, 1] * Mw[1, j] + c[I, 2] * Mw[2, j])
                    cP[I, j] = mu * (c[I, 0] * P[0, j] + c[I, 1] * P[1, j] + c[I, 2] * P[2, j])
                    acc = 0.0
                    for k in range(3):
                        acc += c[I, k] * Ss[k, j] + c[I, 3 + k] * Sk[k, j]
                    sk = Sn[I, j] if I < 3 else Sm[I - 3, j]
                    At[I, j] = ck * (mu * acc - sk)
            for b in range(nen):
                nb = conn[e, b]
                Nb = N[g, b]
                dNb = dNds[e, g, b]
                for I in range(6):
                    for j in range(3):
                        Db[I, j] = dNb * Au[I, j]
                        acc = 0.0
                        for k in range(3):
                            acc += (Nb * cP[I, k] + dNb * mu * c[I, 3 + k]) * E[nb, k, j]
                        Db[I, 3 + j] = Nb * At[I, j] + acc
                for i in range(3):  # skew(phi') d n_d, once per node b
                    for J in range(6):
                        PD[i, J] = P[i, 0] * Db[0, J] + P[i, 1] * Db[1, J] + P[i, 2] * Db[2, J]
                for a in range(nen):
                    dNa = dNds[e, g, a] * wq
                    Na = N[g, a] * wq
                    ra = 6 * a
                    cb = 6 * b
                    for i in range(3):
                        for J in range(6):
                            Ke[ra + i, cb + J] += dNa * Db[i, J]
                            Ke[ra + 3 + i, cb + J] += dNa * Db[3 + i, J] - Na * PD[i, J]
                    f = ck * Na * dNb
                    for i in range(3):
                        for j in range(3):
                            Ke[ra + 3 + i, cb + j] += f * Sn[i, j]
        for a in range(nen):
            da = dof0[conn[e, a]]
            for i in range(6):
                if i < 3:
                    ref_u += fe[a, i] * fe[a, i]
                else:
                    ref_r += fe[a, i] * fe[a, i]
                if not fixed[da + i]:
                    r[da + i] += fe[a, i]
        if not want_K:
            continue
        for a in range(nen):
            da = dof0[conn[e, a]]
            Ia = da // 6
            a_in = cond and 0 < a < nen - 1
            for b in range(nen):
                db = dof0[conn[e, b]]
                b_in = cond and 0 < b < nen - 1
                if a_in != b_in:  # end-interior coupling of a condensed element
                    if b_in:
                        dst = Kbi[e]
                        ro = 0 if a == 0 else 6
                        co = 6 * (b - 1)
                    else:
                        dst = Kib[e]
                        ro = 6 * (a - 1)
                        co = 0 if b == 0 else 6
                    for i in range(6):
                        if fixed[da + i]:
                            continue
                        for j in range(6):
                            if not fixed[db + j]:
                                dst[ro + i, co + j] += Ke[6 * a + i, 6 * b + j]
                    continue
                blk = K[Ia, bw + db // 6 - Ia]
                for i in range(6):
                    if fixed[da + i]:
                        continue
                    for j in range(6):
                        if not fixed[db + j]:
                            blk[i, j] += Ke[6 * a + i, 6 * b + j]
    return power, ref_u, ref_r
