"""Compiled kernels of the energy-momentum conserving scheme (:class:`~gebeam.integrators.EnergyMomentum`).

Over a step from ``t_n`` to ``t_n+1`` every rotation increment is parametrised by its Cayley (Gibbs)
vector ``tau = 2 tan(phi/2) e`` (``R_n+1 = cay(tau) R_n``, spatial).  With it the three identities
that make the scheme conserve hold exactly, for any step size:

* section strains: with ``Lbar = (L_n + L_n+1)/2`` (an average of matrices, not a rotation) and
  ``c = (phi'_n + phi'_n+1)/2``,  ``Gamma_n+1 - Gamma_n = Lbar^T (dphi' - tau x c)`` -- the
  Simo, Tarnow & Doblaré (1995) midpoint form; the curvature increment is
  ``K_n+1 - K_n = L_n^T D_R(tau) tau'`` with ``cay(tau)^T d cay(tau) = skew(D_R(tau) d tau)``,
  ``D_R = 4/(4 + |tau|^2) (1 - skew(tau)/2)``.  With the mean stress ``Sbar = C (eps_n + eps_n+1)/2``
  (exact for the quadratic stored energy) the strain-energy change is exactly the work of the
  nodal forces ``f_I = int N_I' Lbar Nbar`` and moments ``m_I = int N_I' D_R^T L_n Mbar + N_I
  (Lbar Nbar) x c`` on the increments ``(dx_I, tau_I)``, and ``sum (xbar_I x f_I + m_I) = 0``.
* nodal rigid-body inertia (Simo & Wong 1991, Cayley form): ``L_n^T L_n+1 = cay(h Wbar)``,
  ``Wbar = (W_n + W_n+1)/2``, moment ``(pi_n+1 - pi_n)/h`` with ``pi = R J W``; its kinetic energy
  changes by exactly ``m . tau``.
* translations: ``x_n+1 - x_n = h vbar`` and force ``M (v_n+1 - v_n)/h``.

The Gauss-point rotations and curvatures of ``t_n+1`` are recomputed from those of ``t_n`` at every
Newton iteration (``Q_n+1 = cay(sum N_I tau_I) Q_n``), so the strains depend on the end
configuration only.  Tangents are exact (checked against finite differences in the tests).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _add, scatter_tangent
from .so3 import hat, qmat, qmul, qnormalize


# small dense products in plain loops (numba's ``@`` calls BLAS, whose call overhead dominates at 3x3)
@njit(cache=True, inline="always")
def _mm(A, B):
    n, k = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for l in range(k):
            a = A[i, l]
            for j in range(m):
                out[i, j] += a * B[l, j]
    return out


@njit(cache=True, inline="always")
def _mtm(A, B):
    k, n = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for l in range(k):
        for i in range(n):
            a = A[l, i]
            for j in range(m):
                out[i, j] += a * B[l, j]
    return out


@njit(cache=True, inline="always")
def _mv(A, v):
    n, k = A.shape
    out = np.zeros(n)
    for i in range(n):
        for l in range(k):
            out[i] += A[i, l] * v[l]
    return out


@njit(cache=True, inline="always")
def _mtv(A, v):
    k, n = A.shape
    out = np.zeros(n)
    for l in range(k):
        for i in range(n):
            out[i] += A[l, i] * v[l]
    return out


@njit(cache=True, inline="always")
def _dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True, nogil=True)
def _cay_factor(t):
    return 4.0 / (4.0 + t[0] * t[0] + t[1] * t[1] + t[2] * t[2])


@njit(cache=True, nogil=True)
def cayley_increments(q0, q1, tau, G):
    """Spatial Cayley vectors ``tau`` (n, 3) of ``q1 q0^-1`` and ``G = d tau / d theta`` (n, 3, 3)
    for left perturbations ``q1 <- exp(dtheta) q1``: ``G = 1 - skew(tau)/2 + tau tau^T / 4``."""
    for i in range(q0.shape[0]):
        a = q1[i]
        b = q0[i]
        # q1 * conj(q0)
        w = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
        vx = -a[0] * b[1] + a[1] * b[0] - a[2] * b[3] + a[3] * b[2]
        vy = -a[0] * b[2] + a[1] * b[3] + a[2] * b[0] - a[3] * b[1]
        vz = -a[0] * b[3] - a[1] * b[2] + a[2] * b[1] + a[3] * b[0]
        if w < 0.0:
            w, vx, vy, vz = -w, -vx, -vy, -vz
        tau[i, 0] = 2.0 * vx / w
        tau[i, 1] = 2.0 * vy / w
        tau[i, 2] = 2.0 * vz / w
        Ti = hat(tau[i])
        for k in range(3):
            for m in range(3):
                G[i, k, m] = -0.5 * Ti[k, m] + 0.25 * tau[i, k] * tau[i, m]
            G[i, k, k] += 1.0


@njit(cache=True, nogil=True)
def em_internal(x0, x1, conn, Qg0, Kg0, Qg1, Kg1, tau, G, K0, Gamma0, N, dNds, wJ, C, dof0, fixed,
                r, K, bw, want_K, Kbi, Kib):
    """Midpoint internal forces of one element group (see the module docstring) and their exact
    tangent with respect to ``(dx, dtheta)`` at ``t_n+1``; writes the Gauss-point rotations and
    curvatures of ``t_n+1`` into ``Qg1``, ``Kg1``; ``Kbi``, ``Kib`` as in
    :func:`gebeam.kernels.beam_internal`.  Returns (strain energy at ``t_n+1``, sum of squares of
    element forces, same for moments)."""
    ne, nen = conn.shape
    cond = Kbi.shape[0] == ne
    nq = N.shape[0]
    energy = 0.0
    ref_u = 0.0
    ref_r = 0.0
    fe = np.zeros((nen, 6))
    Ke = np.zeros((nen * 6, nen * 6))
    eye = np.eye(3)
    for e in range(ne):
        fe[:] = 0.0
        if want_K:
            Ke[:] = 0.0
        for g in range(nq):
            dphi0 = np.zeros(3)
            dphi1 = np.zeros(3)
            tg = np.zeros(3)
            tgp = np.zeros(3)
            for a in range(nen):
                node = conn[e, a]
                dphi0 += dNds[e, g, a] * x0[node]
                dphi1 += dNds[e, g, a] * x1[node]
                tg += N[g, a] * tau[node]
                tgp += dNds[e, g, a] * tau[node]
            s = _cay_factor(tg)
            Th = hat(tg)
            Cg = eye + s * (Th + 0.5 * _mm(Th, Th))
            DR = s * (eye - 0.5 * Th)
            DL = s * (eye + 0.5 * Th)
            Lam0 = qmat(Qg0[e, g])
            Lam1 = _mm(Cg, Lam0)
            qc = np.empty(4)
            qc[0] = 1.0
            qc[1:] = 0.5 * tg
            Qg1[e, g] = qnormalize(qmul(qnormalize(qc), Qg0[e, g]))
            Kg1[e, g] = Kg0[e, g] + _mtv(Lam0, _mv(DR, tgp))
            eps0 = np.empty(6)
            eps1 = np.empty(6)
            eps0[:3] = _mtv(Lam0, dphi0) - Gamma0[e, g]
            eps1[:3] = _mtv(Lam1, dphi1) - Gamma0[e, g]
            eps0[2] -= 1.0
            eps1[2] -= 1.0
            eps0[3:] = Kg0[e, g] - K0[e, g]
            eps1[3:] = Kg1[e, g] - K0[e, g]
            S1 = _mv(C[e], eps1)
            Sb = 0.5 * (_mv(C[e], eps0) + S1)
            Nb = Sb[:3].copy()
            Mb = Sb[3:].copy()
            w = wJ[e, g]
            energy += 0.5 * w * _dot(eps1, S1)
            Lbar = 0.5 * (Lam0 + Lam1)
            alpha = _mv(Lbar, Nb)
            c = 0.5 * (dphi0 + dphi1)
            beta = np.cross(alpha, c)
            u = _mv(Lam0, Mb)
            mt = _mtv(DR, u)
            for a in range(nen):
                Na = N[g, a]
                dNa = dNds[e, g, a]
                fe[a, :3] += w * dNa * alpha
                fe[a, 3:] += w * (dNa * mt + Na * beta)
            if not want_K:
                continue
            # derivatives with respect to dp = d phi'_n+1, dt = d tau_g, dtp = d tau_g'
            Gp = Lam1.T
            Gt = _mtm(Lam1, _mm(hat(dphi1), DL))
            Dv = _mv(DR, tgp)
            Ht = -0.5 * s * np.outer(Dv, tg) + 0.5 * s * hat(tgp)  # d(D_R tau')/d tau
            Kt = _mtm(Lam0, Ht)
            Ktp = _mtm(Lam0, DR)
            Cnn = C[e, :3, :3].copy()
            Cnk = C[e, :3, 3:].copy()
            Ckn = C[e, 3:, :3].copy()
            Ckk = C[e, 3:, 3:].copy()
            Np = 0.5 * _mm(Cnn, Gp)
            Nt = 0.5 * (_mm(Cnn, Gt) + _mm(Cnk, Kt))
            Ntp = 0.5 * _mm(Cnk, Ktp)
            Mp = 0.5 * _mm(Ckn, Gp)
            Mt = 0.5 * (_mm(Ckn, Gt) + _mm(Ckk, Kt))
            Mtp = 0.5 * _mm(Ckk, Ktp)
            ap = _mm(Lbar, Np)
            at = _mm(Lbar, Nt) - 0.5 * _mm(hat(_mv(Lam1, Nb)), DL)
            atp = _mm(Lbar, Ntp)
            hc = hat(c)
            bp = 0.5 * hat(alpha) - _mm(hc, ap)
            bt = -_mm(hc, at)
            btp = -_mm(hc, atp)
            Du = u + 0.5 * np.cross(tg, u)
            Qm = -0.5 * s * s * np.outer(Du, tg) - 0.5 * s * hat(u)
            DRtL0 = _mtm(DR, Lam0)
            mp = _mm(DRtL0, Mp)
            mtt = Qm + _mm(DRtL0, Mt)
            mtp = _mm(DRtL0, Mtp)
            for a in range(nen):
                Na = N[g, a]
                dNa = dNds[e, g, a]
                ia = 6 * a
                for b in range(nen):
                    Nb_ = N[g, b]
                    dNb = dNds[e, g, b]
                    ib = 6 * b
                    for i in range(3):
                        for j in range(3):
                            Ke[ia + i, ib + j] += w * dNa * dNb * ap[i, j]
                            Ke[ia + i, ib + 3 + j] += w * dNa * (Nb_ * at[i, j] + dNb * atp[i, j])
                            Ke[ia + 3 + i, ib + j] += w * (dNa * mp[i, j] + Na * bp[i, j]) * dNb
                            Ke[ia + 3 + i, ib + 3 + j] += w * (dNa * (Nb_ * mtt[i, j] + dNb * mtp[i, j])
                                                               + Na * (Nb_ * bt[i, j] + dNb * btp[i, j]))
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
                Gb = G[conn[e, b]]
                for i in range(6 * nen):  # columns of the rotation of node b: d tau_b = G_b d theta_b
                    v0 = Ke[i, 6 * b + 3]
                    v1 = Ke[i, 6 * b + 4]
                    v2 = Ke[i, 6 * b + 5]
                    for j in range(3):
                        Ke[i, 6 * b + 3 + j] = v0 * Gb[0, j] + v1 * Gb[1, j] + v2 * Gb[2, j]
            scatter_tangent(Ke, e, conn, dof0, fixed, K, bw, cond, Kbi, Kib)
    return energy, ref_u, ref_r


@njit(cache=True, nogil=True)
def em_rot_inertia(q0, q1, W0, J, tau, G, h, mu0, mu1, dof0, fixed, r, K, bw, want_K, W1):
    """Nodal rotational inertia of the conserving rigid-body update (Cayley form of Simo & Wong
    1991) plus angular damping ``(mu0 pi_n + mu1 pi_n+1)/2``: moment ``(pi_n+1 - pi_n)/h`` with
    ``pi = R J W`` and ``W_n+1 = 2 R_n^T tau / h - W_n`` (written into ``W1``).  Returns the sum of
    squares of the inertia moments (residual scale)."""
    ref = 0.0
    for i in range(q0.shape[0]):
        R0 = qmat(q0[i])
        R1 = qmat(q1[i])
        T = _mtv(R0, tau[i])
        W1[i] = 2.0 * T / h - W0[i]
        pi0 = _mv(R0, _mv(J[i], W0[i]))
        pi1 = _mv(R1, _mv(J[i], W1[i]))
        m = (pi1 - pi0) / h + 0.5 * (mu0 * pi0 + mu1 * pi1)
        d = dof0[i] + 3
        for k in range(3):
            ref += m[k] * m[k]
            if not fixed[d + k]:
                r[d + k] += m[k]
        if want_K:
            Kt = (1.0 / h + 0.5 * mu1) * (-hat(pi1) + (2.0 / h) * _mm(_mm(R1, J[i]), _mtm(R0, G[i])))
            for k in range(3):
                for l in range(3):
                    _add(K, bw, fixed, d + k, d + l, Kt[k, l])
    return ref
