"""The compiled time-stepping loop: many Newmark (or generalised-alpha) steps in one call, for
small models.

A step of a small model costs little arithmetic and many Python-level calls (integrator, Newton,
the system's assembly calls, the step check, the work accounting, the recorder): about 450 per
step, most of a 10-element step's time.  :func:`newmark_march` does what
:meth:`gebeam.integrators.Newmark.step`, :func:`gebeam.newton.newton`, ``solver._march``'s step
check and work accounting and :meth:`gebeam.solver.Recorder.store` do, step after step, in
compiled code, calling the SAME kernels as :class:`~gebeam.system.System` (the element sweep
:func:`gebeam.kernels.beam_internal`, :func:`~gebeam.kernels.rot_inertia`,
:func:`~gebeam.kernels.follower_loads`, :func:`~gebeam.kernels.condense`, the block band LU
:func:`gebeam.blockband.solve`, ...) and the same decision functions as the Python path
(:func:`newton_converged`, :func:`newton_converges_next`, :func:`relative_residual`,
:func:`increment_norm`, :func:`predict_into`, which :mod:`gebeam.newton` and
:mod:`gebeam.integrators` call too).  It returns to Python at the end, at a stored step the Python
side must see (an observer), or at a step it does not take as the Python path would at full size:
Newton failing from both starts, a step the step check rejects, a non-finite state, or a band
solve that needs LAPACK's pivoted fallback.  The Python path then redoes that step with its cuts.
:mod:`gebeam.fast_march` prepares the arguments and says which models it covers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit

from .blockband import BACKWARD_ERROR
from .blockband import solve as band_solve
from .blockband import solve_compact as band_solve_compact
from .kernels import (
    _borrowed,
    _qmat,
    _stack_f8,
    beam_internal,
    condense,
    expand,
    follower_loads,
    newmark_kinematics,
    nodal_outputs,
    rot_inertia,
    rotation_step,
    update_gauss,
    update_nodes,
)

# ---------------------------------------------------------------- shared with the Python path


@njit(cache=True, nogil=True)
def newton_converged(rel, rel_noise, n_inc, last_inc, rtol, xtol):
    """Newton's convergence test (:class:`gebeam.newton.NewtonSettings`): the relative residual
    ``rel <= rtol``, or the last increment (``n_inc`` taken so far) below ``xtol`` while the
    residual is below ``sqrt(rtol)`` or its round-off floor (``rel_noise <= 1``)."""
    if rel <= rtol:
        return True
    return n_inc > 0 and last_inc <= xtol and (rel <= math.sqrt(rtol) or rel_noise <= 1.0)


@njit(cache=True, nogil=True)
def newton_converges_next(r1, r0, n_res, rel_noise, increment, rtol, xtol):
    """Whether the next evaluation will pass the convergence test (see
    :func:`gebeam.newton._converges_next`): ``r1``, ``r0`` the last two relative residuals
    (``n_res`` of them so far), ``increment`` the correction just applied."""
    if increment <= xtol and (r1 <= math.sqrt(rtol) or rel_noise <= 1.0):
        return True
    if n_res < 2:
        return False
    return 0.0 < r1 < 0.1 * r0 and r1 * (r1 / r0) <= 1e-2 * rtol


@njit(cache=True, nogil=True)
def relative_residual(r, ru2, rr2, L, noise_u, noise_r):
    """(rel, rel_noise): the residual ``r`` (6 per node position) relative to the force and moment
    scales ``sqrt(ru2)``, ``sqrt(rr2)`` of the balance (each at least the other's times or over
    the model size L), and relative to its round-off floor (``noise_u``, ``noise_r``)."""
    su = math.sqrt(ru2)
    sr = math.sqrt(rr2)
    su, sr = max(su, sr / L, 1e-150), max(sr, su * L, 1e-150)
    c0 = c1 = c2 = c3 = c4 = c5 = 0.0
    for i in range(r.size // 6):
        c0 += r[6 * i] * r[6 * i]
        c1 += r[6 * i + 1] * r[6 * i + 1]
        c2 += r[6 * i + 2] * r[6 * i + 2]
        c3 += r[6 * i + 3] * r[6 * i + 3]
        c4 += r[6 * i + 4] * r[6 * i + 4]
        c5 += r[6 * i + 5] * r[6 * i + 5]
    nu = c0 + c1 + c2
    nr = c3 + c4 + c5
    return math.sqrt(nu / su**2 + nr / sr**2), math.sqrt(nu / noise_u**2 + nr / noise_r**2)


@njit(cache=True, nogil=True)
def increment_norm(dx, L):
    """The size of Newton's correction dx (n, 6): the largest nodal displacement over L, or
    rotation in rad; NaN if any entry is NaN."""
    m = 0.0
    for i in range(dx.shape[0]):
        for k in range(6):
            v = abs(dx[i, k])
            if v != v:
                return np.nan
            if k < 3:
                v = v * (1.0 / L)
            if v > m:
                m = v
    return m


@njit(cache=True, nogil=True)
def predict_into(q0, v0, a0, W0, A0, h, c, fixed_by_node, dx):
    """Newton's start: ``dx = [h v0 + c a0, R0 (h W0 + c A0)]`` per node (``c = h^2 / 2`` for
    constant accelerations over the step, 0 for constant velocities), zero on fixed DOFs."""
    R = carray(_stack_f8(9), (3, 3))
    w = carray(_stack_f8(3), 3)
    for i in range(q0.shape[0]):
        for k in range(3):
            dx[i, k] = h * v0[i, k] + c * a0[i, k]
            w[k] = h * W0[i, k] + c * A0[i, k]
        _qmat(q0[i, 0], q0[i, 1], q0[i, 2], q0[i, 3], R)
        for k in range(3):
            dx[i, 3 + k] = R[k, 0] * w[0] + R[k, 1] * w[1] + R[k, 2] * w[2]
        for k in range(6):
            if fixed_by_node[i, k]:
                dx[i, k] = 0.0


@njit(cache=True, nogil=True)
def alpha_kinematics(x, q, x0, q0, v0, a0, W0, A0, a0_alg, A0_alg, h, am, af, g, b, v, a, W, A, a1, A1, th, D):
    """Lie-group generalised-alpha (:class:`gebeam.integrators.GeneralizedAlpha`) for the iterate
    (x, q): the algorithmic accelerations ``a1``, ``A1`` from the step's translation and material
    rotation, the velocities, and the true accelerations ``(1 - alpha_m) a1 + alpha_m a0 =
    (1 - alpha_f) vdot1 + alpha_f vdot0``; ``th``, ``D`` as :func:`gebeam.kernels.rotation_step`."""
    Th = np.empty_like(th)
    rotation_step(q, q0, th, Th, D)
    for i in range(x.shape[0]):
        for k in range(3):
            ak = (x[i, k] - x0[i, k] - h * v0[i, k] - h * h * (0.5 - b) * a0_alg[i, k]) / (b * h * h)
            a1[i, k] = ak
            v[i, k] = v0[i, k] + h * ((1.0 - g) * a0_alg[i, k] + g * ak)
            a[i, k] = ((1.0 - am) * ak + am * a0_alg[i, k] - af * a0[i, k]) / (1.0 - af)
            Ak = (Th[i, k] - h * W0[i, k] - h * h * (0.5 - b) * A0_alg[i, k]) / (b * h * h)
            A1[i, k] = Ak
            W[i, k] = W0[i, k] + h * ((1.0 - g) * A0_alg[i, k] + g * Ak)
            A[i, k] = ((1.0 - am) * Ak + am * A0_alg[i, k] - af * A0[i, k]) / (1.0 - af)


# ---------------------------------------------------------------- the loop's own helpers


@njit(cache=True, nogil=True)
def _csr_times(indptr, indices, data, v, out):
    """out = M v for the nodal mass M in CSR form (v (n, 3)), summed as scipy's csr product does."""
    for i in range(out.shape[0]):
        o0 = o1 = o2 = 0.0
        for jj in range(indptr[i], indptr[i + 1]):
            j = indices[jj]
            m = data[jj]
            o0 += m * v[j, 0]
            o1 += m * v[j, 1]
            o2 += m * v[j, 2]
        out[i, 0] = o0
        out[i, 1] = o1
        out[i, 2] = o2


@njit(cache=True, nogil=True)
def _external_forces(load_kind, load_ptr, load_nodes, load_F, amp, j, q, f):
    """Nodal external forces (n, 6) of the loads at step column j of ``amp`` (as
    ``System.external_forces``: dead ``s F``, follower ``s R F0``)."""
    f[:] = 0.0
    R = carray(_stack_f8(9), (3, 3))
    for ld in range(load_kind.size):
        s = amp[ld, j]
        if s == 0.0:
            continue
        for kk in range(load_ptr[ld], load_ptr[ld + 1]):
            nd = load_nodes[kk]
            if load_kind[ld] == 1:
                _qmat(q[nd, 0], q[nd, 1], q[nd, 2], q[nd, 3], R)
                for h in range(2):
                    for i in range(3):
                        f[nd, 3 * h + i] += s * (R[i, 0] * load_F[kk, 3 * h] + R[i, 1] * load_F[kk, 3 * h + 1]
                                                 + R[i, 2] * load_F[kk, 3 * h + 2])
            else:
                for i in range(6):
                    f[nd, i] += s * load_F[kk, i]


@njit(cache=True, nogil=True)
def _damping_forces(mu_v, mu_w, p, q, J, W, fd):
    """Damping forces ``mu_v M v`` and moments ``mu_w R J W`` (n, 6) (``p = M v``)."""
    R = carray(_stack_f8(9), (3, 3))
    for i in range(fd.shape[0]):
        for k in range(3):
            fd[i, k] = mu_v * p[i, k] if mu_v != 0.0 else 0.0
        if mu_w != 0.0:
            _qmat(q[i, 0], q[i, 1], q[i, 2], q[i, 3], R)
            j0 = J[i, 0, 0] * W[i, 0] + J[i, 0, 1] * W[i, 1] + J[i, 0, 2] * W[i, 2]
            j1 = J[i, 1, 0] * W[i, 0] + J[i, 1, 1] * W[i, 1] + J[i, 1, 2] * W[i, 2]
            j2 = J[i, 2, 0] * W[i, 0] + J[i, 2, 1] * W[i, 1] + J[i, 2, 2] * W[i, 2]
            for k in range(3):
                fd[i, 3 + k] = mu_w * (R[k, 0] * j0 + R[k, 1] * j1 + R[k, 2] * j2)
        else:
            for k in range(3):
                fd[i, 3 + k] = 0.0


@njit(cache=True, nogil=True)
def _evaluate(want_K, j, h, beta, gamma, ca, cv, muv, muw, x, q, x0, q0, v0, a0, W0, A0, v, a, W, A, th, D, vec,
              alpha, a0_alg, A0_alg, a1, A1, Qg, Kg, conn, K0, Gamma0, N, dNds, wJ, C, Me, J, own, first, Kbi, Kib,
              dof0, fixed, fixed_diagonal,
              r, K, bw, Kn, amp, load_kind, load_ptr, load_nodes, load_F, load_idx, load_Ffree, load_F2, fp):
    """One evaluation of Newmark.step's ``evaluate`` (GeneralizedAlpha.step's with ``alpha``): the
    kinematics of the iterate, the fused
    element sweep with inertia and damping, the loads with their stiffness, ones on the fixed
    DOFs' diagonal; returns (rel, rel_noise, strain energy)."""
    n = x.shape[0]
    if alpha:
        alpha_kinematics(x, q, x0, q0, v0, a0, W0, A0, a0_alg, A0_alg, h, fp[18], fp[19], fp[20], fp[21], v, a, W,
                         A, a1, A1, th, D)
    else:
        newmark_kinematics(x, q, x0, q0, v0, a0, W0, A0, h, beta, gamma, v, a, W, A, th, D)
    r[:] = 0.0
    if muv != 0.0:
        for i in range(n):
            for c3 in range(3):
                vec[i, c3] = a[i, c3] + muv * v[i, c3]
    else:
        vec[:] = a
    ir = rot_inertia(q, W, A, J, D, ca, cv, muw, dof0, fixed, r, K, bw, want_K, Kn, False)
    de, du, dr, di = beam_internal(x, conn, Qg, Kg, K0, Gamma0, N, dNds, wJ, C, dof0, fixed, r, K, bw, want_K,
                                   carray(_stack_f8(1), (0, 0, 18)), Me, vec, ca + muv * cv, Kn, own, first, Kbi, Kib)
    ru = (0.0 + du) + (0.0 + di)
    rr = (0.0 + dr) + ir
    su = sr = 0.0
    for ld in range(load_kind.size):
        s = amp[ld, j]
        if s == 0.0:
            continue
        b0, b1 = load_ptr[ld], load_ptr[ld + 1]
        if load_kind[ld] == 0:
            for kk in range(b0, b1):
                for c6 in range(6):
                    r[load_idx[kk, c6]] -= s * load_Ffree[kk, c6]
            su += s * s * load_F2[ld, 0]
            sr += s * s * load_F2[ld, 1]
        else:
            fu, fr = follower_loads(load_nodes[b0:b1], load_F[b0:b1], s, q, dof0, fixed, r, K, bw, want_K)
            su += fu
            sr += fr
    Kf = K.reshape(-1)
    for kk in range(fixed_diagonal.size):
        Kf[fixed_diagonal[kk]] = 1.0
    rel, rel_noise = relative_residual(r, ru + su, rr + sr, fp[4], fp[5], fp[6])
    return rel, rel_noise, 0.0 + de


@njit(cache=True, nogil=True)
def newmark_march(ip, fp, times, amp, mu_v, mu_w, store_slot,
                  x0, q0, v0, a0, W0, A0, Qg0, Kg0, a0_alg, A0_alg,
                  conn, K0, Gamma0, N, dNds, wJ, C, Me, J, Q0, own, first, Kbi, Kib, z, elements,
                  dof0, perm, fixed, fixed_by_node, fixed_diagonal, r, K, Wband, piv, band_x, Kn,
                  free, Ac, Wc, pivc, yc,
                  m_indptr, m_indices, m_data,
                  load_kind, load_ptr, load_nodes, load_F, load_idx, load_Ffree, load_F2,
                  f0, fd0,
                  out_t, out_x, out_q, out_v, out_a, out_omega, out_alpha, out_ke, out_se, out_we, out_wd,
                  out_lm, out_am, out_strain, out_stress, out_stress_spatial, sect, out_iterations, out_residual):
    """Newmark steps to ``times[0], times[1], ...`` from the state (x0, q0, v0, a0, W0, A0, Qg0,
    Kg0), which is advanced in place (with ``f0``, ``fd0``: the external and damping forces at it)
    over the steps taken (in the loop the state's and the iterate's arrays swap roles at each accepted
    step; after an odd number of steps the state is copied back here).  Returns (number of steps
    taken, why it stopped: 0 all taken, 1 a step the Python path must redo, 2 after a stored step,
    as asked).

    ``ip``: [max_iter, SLOW, bw, n_band, condensed, sections, first start (in/out), stop after a
    stored step, damping force at the start (in/out), generalised-alpha (else Newmark), the
    evaluation at which the next step's Newton is predicted to converge and the last step's
    iterations (in/out: gebeam.integrators._remember_iterations)]; ``fp``:
    [beta, gamma, rtol, xtol, L, noise_u, noise_r, t (in/out), E0, scale, largest rotation, largest
    energy jump, w_ext, w_damp (in/out), MAX_STEP_ROTATION, ENERGY_JUMP, the last step's rotation
    and energy jump (out), alpha_m, alpha_f, gamma, beta of generalised-alpha].  ``a0_alg``,
    ``A0_alg``: generalised-alpha's algorithmic accelerations of the state (in/out; unused by
    Newmark).
    ``amp`` (loads, steps): the load amplitudes at the step times; ``mu_v``, ``mu_w``: the damping
    coefficients there; ``store_slot[j]``: the recorder row of step j (-1: not stored); the
    ``out_*`` arrays are the recorder's, ``out_iterations``/``out_residual`` its per-step Newton
    record (rows from 0 for this call's steps).  ``free``, ``Ac``, ``Wc``, ``pivc``, ``yc``: the
    band solve over the free DOFs alone (``System.compact_solve``; ``free`` empty: the 6x6 block
    LU with ``Wband``, ``piv``)."""
    n = x0.shape[0]
    ndof = r.size
    a1 = np.empty_like(a0)
    A1 = np.empty_like(A0)
    x = np.empty_like(x0)
    q = np.empty_like(q0)
    v = np.empty_like(v0)
    a = np.empty_like(a0)
    W = np.empty_like(W0)
    A = np.empty_like(A0)
    Qg = np.empty_like(Qg0)
    Kg = np.empty_like(Kg0)
    th = np.empty((n, 3))
    D = np.empty((n, 3, 3))
    vec = np.empty((n, 3))
    dx = np.empty((n, 6))
    dxs = np.empty(ndof)
    f1 = np.empty((n, 6))
    fd1 = np.empty((n, 6))
    p = np.empty((n, 3))
    empty_me = np.zeros((0, 0, 0))
    zero3 = np.zeros((1, 3))
    no_own = np.zeros((0, 0), dtype=np.bool_)
    steps, why = _march(ip, fp, times, amp, mu_v, mu_w, store_slot, x0, q0, v0, a0, W0, A0, Qg0, Kg0, a0_alg, A0_alg,
                        conn, K0, Gamma0, N, dNds, wJ, C, Me, J, Q0, own, first, Kbi, Kib, z, elements, dof0, perm,
                        fixed, fixed_by_node, fixed_diagonal, r, K, Wband, piv, band_x, Kn, free, Ac, Wc, pivc, yc,
                        m_indptr, m_indices, m_data, load_kind, load_ptr, load_nodes, load_F, load_idx, load_Ffree,
                        load_F2, f0, fd0, out_t, out_x, out_q, out_v, out_a, out_omega, out_alpha, out_ke, out_se,
                        out_we, out_wd, out_lm, out_am, out_strain, out_stress, out_stress_spatial, sect,
                        out_iterations, out_residual, a1, A1, x, q, v, a, W, A, Qg, Kg, th, D, vec, dx, dxs, f1, fd1, p,
                        empty_me, zero3, no_own)
    if steps % 2:  # each accepted step swapped the state's arrays with the iterate's: the state is in these
        x0[:] = x
        q0[:] = q
        v0[:] = v
        a0[:] = a
        W0[:] = W
        A0[:] = A
        Qg0[:] = Qg
        Kg0[:] = Kg
        f0[:] = f1
        if ip[9] != 0:
            a0_alg[:] = a1
            A0_alg[:] = A1
    return steps, why


@njit(cache=True, nogil=True)
def _march(ip, fp, times, amp, mu_v, mu_w, store_slot, x0, q0, v0, a0, W0, A0, Qg0, Kg0, a0_alg, A0_alg, conn, K0,
           Gamma0, N, dNds, wJ, C, Me, J, Q0, own, first, Kbi, Kib, z, elements, dof0, perm, fixed, fixed_by_node,
           fixed_diagonal, r, K, Wband, piv, band_x, Kn, free, Ac, Wc, pivc, yc, m_indptr, m_indices, m_data,
           load_kind, load_ptr, load_nodes, load_F, load_idx, load_Ffree, load_F2, f0, fd0, out_t, out_x, out_q,
           out_v, out_a, out_omega, out_alpha, out_ke, out_se, out_we, out_wd, out_lm, out_am, out_strain, out_stress,
           out_stress_spatial, sect, out_iterations, out_residual, a1, A1, x, q, v, a, W, A, Qg, Kg, th, D, vec, dx,
           dxs, f1, fd1, p, empty_me, zero3, no_own):
    """:func:`newmark_march`'s loop, with its work arrays given.  It runs on borrowed arrays
    (:func:`gebeam.kernels._borrowed`): every array it passes to a kernel, dozens per Newton
    iteration, would otherwise cost two atomic reference count updates per call; they are
    newmark_march's and its caller's, alive until it returns."""
    ip, fp, times, amp, mu_v = _borrowed(ip), _borrowed(fp), _borrowed(times), _borrowed(amp), _borrowed(mu_v)
    mu_w, store_slot, x0, q0, v0 = _borrowed(mu_w), _borrowed(store_slot), _borrowed(x0), _borrowed(q0), _borrowed(v0)
    a0, W0, A0, Qg0, Kg0 = _borrowed(a0), _borrowed(W0), _borrowed(A0), _borrowed(Qg0), _borrowed(Kg0)
    a0_alg, A0_alg, conn, K0 = _borrowed(a0_alg), _borrowed(A0_alg), _borrowed(conn), _borrowed(K0)
    Gamma0, N, dNds, wJ, C = _borrowed(Gamma0), _borrowed(N), _borrowed(dNds), _borrowed(wJ), _borrowed(C)
    Me, J, Q0, own, first = _borrowed(Me), _borrowed(J), _borrowed(Q0), _borrowed(own), _borrowed(first)
    Kbi, Kib, z, elements, dof0 = _borrowed(Kbi), _borrowed(Kib), _borrowed(z), _borrowed(elements), _borrowed(dof0)
    perm, fixed, fixed_by_node = _borrowed(perm), _borrowed(fixed), _borrowed(fixed_by_node)
    fixed_diagonal, r, K, Wband = _borrowed(fixed_diagonal), _borrowed(r), _borrowed(K), _borrowed(Wband)
    piv, band_x, Kn, free, Ac = _borrowed(piv), _borrowed(band_x), _borrowed(Kn), _borrowed(free), _borrowed(Ac)
    Wc, pivc, yc, m_indptr = _borrowed(Wc), _borrowed(pivc), _borrowed(yc), _borrowed(m_indptr)
    m_indices, m_data, load_kind = _borrowed(m_indices), _borrowed(m_data), _borrowed(load_kind)
    load_ptr, load_nodes, load_F = _borrowed(load_ptr), _borrowed(load_nodes), _borrowed(load_F)
    load_idx, load_Ffree, load_F2, f0 = _borrowed(load_idx), _borrowed(load_Ffree), _borrowed(load_F2), _borrowed(f0)
    fd0, out_t, out_x, out_q = _borrowed(fd0), _borrowed(out_t), _borrowed(out_x), _borrowed(out_q)
    out_v, out_a, out_omega = _borrowed(out_v), _borrowed(out_a), _borrowed(out_omega)
    out_alpha, out_ke, out_se, out_we = _borrowed(out_alpha), _borrowed(out_ke), _borrowed(out_se), _borrowed(out_we)
    out_wd, out_lm, out_am = _borrowed(out_wd), _borrowed(out_lm), _borrowed(out_am)
    out_strain, out_stress = _borrowed(out_strain), _borrowed(out_stress)
    out_stress_spatial, sect = _borrowed(out_stress_spatial), _borrowed(sect)
    out_iterations, out_residual, a1 = _borrowed(out_iterations), _borrowed(out_residual), _borrowed(a1)
    A1, x, q, v, a, W = _borrowed(A1), _borrowed(x), _borrowed(q), _borrowed(v), _borrowed(a), _borrowed(W)
    A, Qg, Kg, th, D, vec = _borrowed(A), _borrowed(Qg), _borrowed(Kg), _borrowed(th), _borrowed(D), _borrowed(vec)
    dx, dxs, f1, fd1, p = _borrowed(dx), _borrowed(dxs), _borrowed(f1), _borrowed(fd1), _borrowed(p)
    empty_me, zero3, no_own = _borrowed(empty_me), _borrowed(zero3), _borrowed(no_own)
    n = x0.shape[0]
    max_iter, slow, bw, nb = ip[0], ip[1], ip[2], ip[3]
    cond = ip[4] != 0
    want_sections = ip[5] != 0
    beta, gamma, rtol, xtol, L = fp[0], fp[1], fp[2], fp[3], fp[4]
    max_rot, energy_jump = fp[14], fp[15]
    alpha = ip[9] != 0  # generalised-alpha (fp[18:22]: alpha_m, alpha_f, gamma, beta), else Newmark
    for j in range(times.size):
        t1 = times[j]
        h = t1 - fp[7]
        if alpha:
            ca = (1.0 - fp[18]) / ((1.0 - fp[19]) * fp[21] * h * h)  # d vdot1 / d x1
            cv = fp[20] / (fp[21] * h)  # d v1 / d x1
        else:
            ca = 1.0 / (beta * h * h)
            cv = gamma / (beta * h)
        muv = mu_v[j]
        muw = mu_w[j]
        start = ip[6]
        total_it = 0
        converged = False
        r_last = 0.0
        energy = 0.0
        for attempt in range(1 if alpha else 2):  # Newmark.predictors: the start that converged last first
            k = 0 if alpha else (start if attempt == 0 else 1 - start)
            x[:] = x0
            q[:] = q0
            v[:] = v0
            a[:] = a0
            W[:] = W0
            A[:] = A0
            Qg[:] = Qg0
            Kg[:] = Kg0
            predict_into(q0, v0, a0, W0, A0, h, 0.5 * h * h if k == 0 else 0.0, fixed_by_node, dx)
            update_nodes(x, q, dx)
            update_gauss(conn, N, dNds, Qg, Kg, dx)
            # gebeam.newton.newton, with the same decisions
            its = 0
            n_res = 0
            r_prev = r_last = 0.0
            n_inc = 0
            last_inc = 0.0
            want_K = True
            ok = False
            for it in range(max_iter + 1):
                rel, rel_noise, energy = _evaluate(
                    want_K, j, h, beta, gamma, ca, cv, muv, muw, x, q, x0, q0, v0, a0, W0, A0, v, a, W, A, th, D,
                    vec, alpha, a0_alg, A0_alg, a1, A1, Qg, Kg, conn, K0, Gamma0, N, dNds, wJ, C, Me, J, own, first,
                    Kbi, Kib, dof0, fixed,
                    fixed_diagonal, r, K, bw, Kn, amp, load_kind, load_ptr, load_nodes, load_F, load_idx,
                    load_Ffree, load_F2, fp)
                if not math.isfinite(rel):
                    its = 0  # as newton(): the try ends with no iterations counted
                    break
                n_res += 1
                r_prev, r_last = r_last, rel
                if newton_converged(rel, rel_noise, n_inc, last_inc, rtol, xtol):
                    its = it
                    ok = True
                    break
                if it == max_iter:
                    its = max_iter
                    break
                if not want_K:  # convergence was predicted and missed: the same state, with its tangent
                    _evaluate(True, j, h, beta, gamma, ca, cv, muv, muw, x, q, x0, q0, v0, a0, W0, A0, v, a, W, A,
                              th, D, vec, alpha, a0_alg, A0_alg, a1, A1, Qg, Kg, conn, K0, Gamma0, N, dNds, wJ, C,
                              Me, J, own, first, Kbi, Kib,
                              dof0, fixed, fixed_diagonal, r, K, bw, Kn, amp, load_kind, load_ptr, load_nodes,
                              load_F, load_idx, load_Ffree, load_F2, fp)
                # System.solve: condensation, block band LU, expansion, node order
                for i in range(nb):
                    dxs[i] = -r[i]
                rhs = dxs[:nb]
                if cond:
                    if condense(conn, dof0, K, bw, Kbi, Kib, r, Kib, z, rhs):
                        its = it  # a singular tangent ends the try
                        break
                if free.size:  # the free DOFs alone (System.compact_solve)
                    eta = band_solve_compact(K, bw, rhs, free, Ac, Wc, pivc, yc, band_x)
                else:
                    eta = band_solve(K, bw, rhs, Wband, piv, band_x)
                if not eta <= BACKWARD_ERROR:  # LAPACK's pivoted solve: the Python path's
                    return j, 1
                dxs[:nb] = band_x
                if cond:
                    expand(conn, dof0, Kib, z, dxs)
                for i in range(n):
                    for c6 in range(6):
                        dx[i, c6] = dxs[6 * perm[i] + c6]
                inc = increment_norm(dx, L)
                if not math.isfinite(inc):
                    its = it
                    break
                n_inc += 1
                last_inc = inc
                update_nodes(x, q, dx)
                update_gauss(conn, N, dNds, Qg, Kg, dx)
                # ip[10]: where the steps before converged (gebeam.newton's converges_at)
                want_K = not (it + 1 == ip[10] or newton_converges_next(r_last, r_prev, n_res, rel_noise, inc, rtol,
                                                                        xtol))
            total_it += its
            if ok:
                converged = True
                ip[10] = its if its == ip[11] else 0  # integrators._remember_iterations
                ip[11] = its
                if not alpha:
                    ip[6] = k if its <= slow else 1 - k
                break
        if not converged:
            return j, 1
        # a finite state (solver._finite)
        tot = 0.0
        for i in range(n):
            for c3 in range(3):
                tot += x[i, c3] + v[i, c3] + a[i, c3] + W[i, c3] + A[i, c3]
            tot += q[i, 0] + q[i, 1] + q[i, 2] + q[i, 3]
        tot += Qg.sum() + Kg.sum()
        if not math.isfinite(tot):
            ip[6] = start
            return j, 1
        # the work of the loads and of damping over the step (trapezoidal, as solver._march)
        _external_forces(load_kind, load_ptr, load_nodes, load_F, amp, j, q, f1)
        _csr_times(m_indptr, m_indices, m_data, v, p)
        has_fd1 = muv != 0.0 or muw != 0.0
        if has_fd1:
            _damping_forces(muv, muw, p, q, J, W, fd1)
        dw_ext = 0.0
        dw_damp = 0.0
        for i in range(n):
            for c6 in range(6):
                d = x[i, c6] - x0[i, c6] if c6 < 3 else th[i, c6 - 3]
                dw_ext += (f0[i, c6] + f1[i, c6]) * d
                fsum = 0.0
                if ip[8] != 0:
                    fsum += fd0[i, c6]
                if has_fd1:
                    fsum += fd1[i, c6]
                dw_damp += fsum * d
        dw_ext *= 0.5
        dw_damp *= 0.5
        # the step check (solver.StepCheck): the largest nodal rotation, then the energy balance
        dmin = 2.0
        for i in range(n):
            dq = abs(q[i, 0] * q0[i, 0] + q[i, 1] * q0[i, 1] + q[i, 2] * q0[i, 2] + q[i, 3] * q0[i, 3])
            if dq < dmin:
                dmin = dq
        rot = 2.0 * math.acos(min(dmin, 1.0))
        if not rot <= max_rot:
            ip[6] = start
            return j, 1
        pv = 0.0
        for i in range(n):
            pv += p[i, 0] * v[i, 0] + p[i, 1] * v[i, 1] + p[i, 2] * v[i, 2]
        e_rot = 0.0
        for i in range(n):
            for c3 in range(3):
                e_rot += W[i, c3] * (J[i, c3, 0] * W[i, 0] + J[i, c3, 1] * W[i, 1] + J[i, c3, 2] * W[i, 2])
        E1 = energy + 0.5 * (pv + e_rot)
        jump = abs(E1 - fp[8] - dw_ext + dw_damp)
        scale = max(fp[9], abs(dw_ext) + abs(dw_damp))
        if scale > 0:
            jrel = jump / scale
        else:
            jrel = 0.0 if jump == 0 else np.inf
        if not jump <= energy_jump * scale:
            ip[6] = start
            return j, 1
        # accepted (StepCheck.accept)
        fp[12] += dw_ext
        fp[13] += dw_damp
        fp[8] = E1
        fp[9] = max(fp[9], abs(E1), abs(fp[12]), abs(fp[13]))
        fp[10] = max(fp[10], rot)
        fp[11] = max(fp[11], jrel)
        fp[16] = rot
        fp[17] = jrel
        fp[7] = t1
        if has_fd1:
            fd0[:] = fd1
        ip[8] = 1 if has_fd1 else 0
        out_iterations[j] = total_it
        out_residual[j] = r_last
        slot = store_slot[j]
        if slot >= 0:  # Recorder.store
            out_t[slot] = t1
            out_x[slot] = x
            out_v[slot] = v
            out_a[slot] = a
            if want_sections:  # a residual sweep for the section outputs (and the strain energy again)
                r[:] = 0.0
                de, du, dr, di = beam_internal(x, conn, Qg, Kg, K0, Gamma0, N, dNds, wJ, C, dof0, fixed, r, K, bw,
                                               False, sect, empty_me, zero3, 0.0, Kn, no_own, first, Kbi, Kib)
                out_se[slot] = 0.0 + de
            else:  # the strain energy of the converged state: its last evaluation's (the same sum)
                out_se[slot] = energy
            e_r, hx, hy, hz = nodal_outputs(q, Q0, W, A, J, x, p, out_q[slot], out_omega[slot], out_alpha[slot])
            out_ke[slot] = 0.5 * (pv + e_r)
            out_we[slot] = fp[12]
            out_wd[slot] = fp[13]
            l0 = p[0, 0]
            l1 = p[0, 1]
            l2 = p[0, 2]
            for i in range(1, n):
                l0 += p[i, 0]
                l1 += p[i, 1]
                l2 += p[i, 2]
            out_lm[slot, 0] = l0
            out_lm[slot, 1] = l1
            out_lm[slot, 2] = l2
            out_am[slot, 0] = hx
            out_am[slot, 1] = hy
            out_am[slot, 2] = hz
            if want_sections:
                ne, nq = sect.shape[0], sect.shape[1]
                for e in range(ne):
                    ge = elements[e]
                    for g in range(nq):
                        for c6 in range(6):
                            out_strain[slot, ge, g, c6] = sect[e, g, c6]
                            out_stress[slot, ge, g, c6] = sect[e, g, 6 + c6]
                            out_stress_spatial[slot, ge, g, c6] = sect[e, g, 12 + c6]
        # the iterate becomes the state: the arrays swap roles instead of being copied (newmark_march
        # copies the state back into its caller's arrays after an odd number of steps)
        x0, x, q0, q, v0, v, a0, a = x, x0, q, q0, v, v0, a, a0
        W0, W, A0, A, Qg0, Qg, Kg0, Kg = W, W0, A, A0, Qg, Qg0, Kg, Kg0
        f0, f1 = f1, f0
        if alpha:
            a0_alg, a1, A0_alg, A1 = a1, a0_alg, A1, A0_alg
        if slot >= 0 and ip[7] != 0:
            return j + 1, 2
    return times.size, 0
