"""The P4 step's parts, each timed alone (issue 19 part 5; docs/performance.md section 14.3).

    python -m benchmarks.loop_kernels [--json PATH]

Runs the P4 flying beam (the built-in example, 150 steps of h = 0.1, no section outputs, as a sweep
runs it) to t = 5, then times, at the state reached, each kernel that a step of the compiled loop
(gebeam.kernels_step.newmark_march) calls, in a numba loop (best of 40 runs of 300 calls; the
evaluation and the element sweep with borrowed arrays, as the loop passes them:
``kernels._borrowed``): one
evaluation with the tangent and one without (``kernels_step._evaluate``), the element sweep
``kernels.beam_internal`` in it, the Newmark kinematics, the nodal rotational inertia, the band
solve over the free DOFs (``blockband.solve_compact``) and the 6x6 one (``blockband.solve``) on
the same tangent, and a multiplicative update.  The evaluation, the kinematics and the update are
also timed where a step's first iterations run them (at the predictor's iterate, at its increment:
the rotations' atan2, tan, sin and cos run there, not at a zero step rotation).  Then the loop's
bookkeeping part by part (an attempt's start, an iteration's glue, an accepted step's end, a stored
step's recording) and a step's Newton in place, with its solves and updates switched off in turn
(docs/performance.md section 20).  Prints microseconds per call and writes them to
``benchmarks/results-loop-kernels.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import replace

import numpy as np
from numba import njit

import gebeam as gb
import gebeam.fast_march as fm
from gebeam import blockband, kernels, kernels_step
from gebeam.examples import EXAMPLES, load_case
from gebeam.kernels import _borrowed as _b

REPS, CALLS = 40, 300


def _p4_state():
    """The P4 run to t = 5 through the compiled loop; its CompiledNewmark and final state."""
    model, analysis = load_case(EXAMPLES["p4_flying_beam"].cases[0])
    analysis = replace(analysis, t_end=5.0, sections=False)
    loops = []
    run = fm.CompiledNewmark.run

    def counted(self, *args, **kw):
        loops.append(self)
        return run(self, *args, **kw)

    fm.CompiledNewmark.run = counted
    try:
        res = gb.run(model, analysis)
    finally:
        fm.CompiledNewmark.run = run
    return loops[0], res.final_state


@njit(cache=True)
def _time_evaluate(calls, want_K, a):
    (h, beta, gamma, ca, cv, x, q, x0, q0, v0, a0, W0, A0, v, acc, W, A, th, D, vec, a0_alg, A0_alg, a1, A1, Qg, Kg,
     conn, K0, Gamma0, N, dNds, wJ, C, Me, J, own, first, Kbi, Kib, dof0, fixed, fixed_diagonal, r, K, bw, Kn, amp,
     load_kind, load_ptr, load_nodes, load_F, load_idx, load_Ffree, load_F2, fp) = a
    # borrowed, as the loop passes them (kernels._borrowed: no reference counts)
    x, q, x0, q0, v0, a0, W0, A0, v, acc, W, A = (_b(x), _b(q), _b(x0), _b(q0), _b(v0), _b(a0), _b(W0), _b(A0), _b(v),
                                                  _b(acc), _b(W), _b(A))
    th, D, vec, a0_alg, A0_alg, a1, A1 = _b(th), _b(D), _b(vec), _b(a0_alg), _b(A0_alg), _b(a1), _b(A1)
    Qg, Kg, conn, K0, Gamma0, N, dNds = _b(Qg), _b(Kg), _b(conn), _b(K0), _b(Gamma0), _b(N), _b(dNds)
    wJ, C, Me, J = _b(wJ), _b(C), _b(Me), _b(J)
    own, first, Kbi, Kib, dof0, fixed = _b(own), _b(first), _b(Kbi), _b(Kib), _b(dof0), _b(fixed)
    fixed_diagonal, r, K, Kn, amp = _b(fixed_diagonal), _b(r), _b(K), _b(Kn), _b(amp)
    load_kind, load_ptr, load_nodes, load_F = _b(load_kind), _b(load_ptr), _b(load_nodes), _b(load_F)
    load_idx, load_Ffree, load_F2, fp = _b(load_idx), _b(load_Ffree), _b(load_F2), _b(fp)
    s = 0.0
    for _ in range(calls):
        rel, _, _ = kernels_step._evaluate(want_K, 0, h, beta, gamma, ca, cv, 0.0, 0.0, x, q, x0, q0, v0, a0, W0, A0,
                                           v, acc, W, A, th, D, vec, False, a0_alg, A0_alg, a1, A1, Qg, Kg, conn, K0,
                                           Gamma0, N, dNds, wJ, C, Me, J, own, first, Kbi, Kib, dof0, fixed,
                                           fixed_diagonal, r, K, bw, Kn, amp, load_kind, load_ptr, load_nodes,
                                           load_F, load_idx, load_Ffree, load_F2, fp)
        s += rel
    return s


def _best(f, *args):
    f(1, *args)
    best = np.inf
    for _ in range(REPS):
        t0 = time.perf_counter()
        f(CALLS, *args)
        best = min(best, (time.perf_counter() - t0) / CALLS)
    return best * 1e6


@njit(cache=True)
def _time_sweep(calls, want_K, x, conn, Qg, Kg, K0, Gamma0, N, dNds, wJ, C, dof0, fixed, r, K, bw, Me, vec, cm, Kn,
                own, first, Kbi, Kib):
    sect = np.zeros((0, 0, 18))
    x, conn, Qg, Kg, K0, Gamma0, N, dNds = _b(x), _b(conn), _b(Qg), _b(Kg), _b(K0), _b(Gamma0), _b(N), _b(dNds)
    wJ, C, dof0, fixed, r, K, Me, vec = _b(wJ), _b(C), _b(dof0), _b(fixed), _b(r), _b(K), _b(Me), _b(vec)
    Kn, own, first = _b(Kn), _b(own), _b(first)
    Kbi, Kib, sect = _b(Kbi), _b(Kib), _b(sect)
    s = 0.0
    for _ in range(calls):
        s += kernels.beam_internal(x, conn, Qg, Kg, K0, Gamma0, N, dNds, wJ, C, dof0, fixed, r, K, bw, want_K, sect,
                                   Me, vec, cm, Kn, own, first, Kbi, Kib)[0]
    return s


@njit(cache=True)
def _time_kinematics(calls, x, q, x0, q0, v0, a0, W0, A0, h, beta, gamma, v, a, W, A, th, D):
    for _ in range(calls):
        kernels.newmark_kinematics(x, q, x0, q0, v0, a0, W0, A0, h, beta, gamma, v, a, W, A, th, D)


@njit(cache=True)
def _time_rot_inertia(calls, q, W, A, J, D, ca, cv, dof0, fixed, r, K, bw, Kn):
    s = 0.0
    for _ in range(calls):
        s += kernels.rot_inertia(q, W, A, J, D, ca, cv, 0.0, dof0, fixed, r, K, bw, True, Kn, False)
    return s


@njit(cache=True)
def _time_solve(calls, K, bw, b, W, piv, x):
    s = 0.0
    for _ in range(calls):
        s += blockband.solve(K, bw, b, W, piv, x)
    return s


@njit(cache=True)
def _time_solve_compact(calls, K, bw, b, free, A, W, piv, y, x):
    s = 0.0
    for _ in range(calls):
        s += blockband.solve_compact(K, bw, b, free, A, W, piv, y, x)
    return s


@njit(cache=True)
def _time_update(calls, x, q, conn, N, dNds, Qg, Kg, dx):
    for _ in range(calls):
        kernels.update_nodes(x, q, dx)
        kernels.update_gauss(conn, N, dNds, Qg, Kg, dx)


# ---------------------------------------------------------------- the loop's bookkeeping, part by part
# (what kernels_step._march does between the kernels above, as it does it, for one step of three Newton
# iterations: the measurement of issue 19's "bookkeeping")


@njit(cache=True)
def _time_attempt_start(calls, x, q, v, a, W, A, Qg, Kg, x0, q0, v0, a0, W0, A0, Qg0, Kg0, h, fixed_by_node, dx):
    """A Newton attempt's start: the state copied to the iterate, the predictor."""
    x, q, v, a, W, A, Qg, Kg = _b(x), _b(q), _b(v), _b(a), _b(W), _b(A), _b(Qg), _b(Kg)
    x0, q0, v0, a0, W0, A0, Qg0, Kg0 = _b(x0), _b(q0), _b(v0), _b(a0), _b(W0), _b(A0), _b(Qg0), _b(Kg0)
    fixed_by_node, dx = _b(fixed_by_node), _b(dx)
    for _ in range(calls):
        x[:] = x0
        q[:] = q0
        v[:] = v0
        a[:] = a0
        W[:] = W0
        A[:] = A0
        Qg[:] = Qg0
        Kg[:] = Kg0
        kernels_step.predict_into(q0, v0, a0, W0, A0, h, 0.5 * h * h, fixed_by_node, dx)


@njit(cache=True)
def _time_copies(calls, x, q, v, a, W, A, Qg, Kg, x0, q0, v0, a0, W0, A0, Qg0, Kg0):
    """The eight slice copies of the state alone."""
    x, q, v, a, W, A, Qg, Kg = _b(x), _b(q), _b(v), _b(a), _b(W), _b(A), _b(Qg), _b(Kg)
    x0, q0, v0, a0, W0, A0, Qg0, Kg0 = _b(x0), _b(q0), _b(v0), _b(a0), _b(W0), _b(A0), _b(Qg0), _b(Kg0)
    for _ in range(calls):
        x[:] = x0
        q[:] = q0
        v[:] = v0
        a[:] = a0
        W[:] = W0
        A[:] = A0
        Qg[:] = Qg0
        Kg[:] = Kg0


@njit(cache=True)
def _time_evaluation_rest(calls, r, vec, a, K, fixed_diagonal, fp):
    """What an evaluation does besides its kernels (no loads): the residual zeroed, the inertia's
    vector, ones on the fixed DOFs' diagonal, the relative residual."""
    r, vec, a, K, fixed_diagonal, fp = _b(r), _b(vec), _b(a), _b(K), _b(fixed_diagonal), _b(fp)
    s = 0.0
    for _ in range(calls):
        r[:] = 0.0
        vec[:] = a
        Kf = K.reshape(-1)
        for kk in range(fixed_diagonal.size):
            Kf[fixed_diagonal[kk]] = 1.0
        rel, rel_noise = kernels_step.relative_residual(r, 1.0, 1.0, fp[4], fp[5], fp[6])
        s += rel + rel_noise
    return s


@njit(cache=True)
def _time_iteration_glue(calls, r, dxs, band_x, perm, dx, nb, L):
    """A Newton iteration's glue: the right-hand side, the solution back, the node-order permutation,
    the increment's size."""
    r, dxs, band_x, perm, dx = _b(r), _b(dxs), _b(band_x), _b(perm), _b(dx)
    s = 0.0
    for _ in range(calls):
        for i in range(nb):
            dxs[i] = -r[i]
        dxs[:nb] = band_x
        for i in range(dx.shape[0]):
            for c6 in range(6):
                dx[i, c6] = dxs[6 * perm[i] + c6]
        s += kernels_step.increment_norm(dx, L)
    return s


@njit(cache=True)
def _time_step_end(calls, x, q, v, a, W, A, Qg, Kg, x0, q0, v0, a0, W0, A0, Qg0, Kg0, th, J, f0, f1, fd0, p,
                   m_indptr, m_indices, m_data, load_kind, load_ptr, load_nodes, load_F, amp):
    """An accepted step's end: the finiteness check, the loads' forces, the momenta, the work, the
    step check, the state copied back."""
    x, q, v, a, W, A, Qg, Kg = _b(x), _b(q), _b(v), _b(a), _b(W), _b(A), _b(Qg), _b(Kg)
    x0, q0, v0, a0, W0, A0, Qg0, Kg0 = _b(x0), _b(q0), _b(v0), _b(a0), _b(W0), _b(A0), _b(Qg0), _b(Kg0)
    th, J, f0, f1, fd0, p = _b(th), _b(J), _b(f0), _b(f1), _b(fd0), _b(p)
    m_indptr, m_indices, m_data, amp = _b(m_indptr), _b(m_indices), _b(m_data), _b(amp)
    load_kind, load_ptr, load_nodes, load_F = _b(load_kind), _b(load_ptr), _b(load_nodes), _b(load_F)
    n = x.shape[0]
    out = 0.0
    for _ in range(calls):
        tot = 0.0
        for i in range(n):
            for c3 in range(3):
                tot += x[i, c3] + v[i, c3] + a[i, c3] + W[i, c3] + A[i, c3]
            tot += q[i, 0] + q[i, 1] + q[i, 2] + q[i, 3]
        tot += Qg.sum() + Kg.sum()
        kernels_step._external_forces(load_kind, load_ptr, load_nodes, load_F, amp, 0, q, f1)
        kernels_step._csr_times(m_indptr, m_indices, m_data, v, p)
        dw_ext = 0.0
        dw_damp = 0.0
        for i in range(n):
            for c6 in range(6):
                d = x[i, c6] - x0[i, c6] if c6 < 3 else th[i, c6 - 3]
                dw_ext += (f0[i, c6] + f1[i, c6]) * d
                dw_damp += fd0[i, c6] * d
        dmin = 2.0
        for i in range(n):
            dq = abs(q[i, 0] * q0[i, 0] + q[i, 1] * q0[i, 1] + q[i, 2] * q0[i, 2] + q[i, 3] * q0[i, 3])
            if dq < dmin:
                dmin = dq
        rot = 2.0 * math.acos(min(dmin, 1.0))
        pv = 0.0
        for i in range(n):
            pv += p[i, 0] * v[i, 0] + p[i, 1] * v[i, 1] + p[i, 2] * v[i, 2]
        e_rot = 0.0
        for i in range(n):
            for c3 in range(3):
                e_rot += W[i, c3] * (J[i, c3, 0] * W[i, 0] + J[i, c3, 1] * W[i, 1] + J[i, c3, 2] * W[i, 2])
        out += tot + dw_ext + dw_damp + rot + pv + e_rot
        x0[:] = x
        q0[:] = q
        v0[:] = v
        a0[:] = a
        W0[:] = W
        A0[:] = A
        Qg0[:] = Qg
        Kg0[:] = Kg
        f0[:] = f1
    return out


@njit(cache=True)
def _time_record(calls, slot, x, q, v, a, W, A, J, Q0, p, out_t, out_x, out_q, out_v, out_a, out_omega, out_alpha,
                 out_lm, out_am):
    """A stored step's recording (no section outputs)."""
    x, q, v, a, W, A, J, Q0, p = _b(x), _b(q), _b(v), _b(a), _b(W), _b(A), _b(J), _b(Q0), _b(p)
    out_t, out_x, out_q, out_v, out_a = _b(out_t), _b(out_x), _b(out_q), _b(out_v), _b(out_a)
    out_omega, out_alpha, out_lm, out_am = _b(out_omega), _b(out_alpha), _b(out_lm), _b(out_am)
    s = 0.0
    for _ in range(calls):
        out_t[slot] = 1.0
        out_x[slot] = x
        out_v[slot] = v
        out_a[slot] = a
        e_r, hx, hy, hz = kernels.nodal_outputs(q, Q0, W, A, J, x, p, out_q[slot], out_omega[slot], out_alpha[slot])
        l0 = p[0, 0]
        for i in range(1, x.shape[0]):
            l0 += p[i, 0]
        out_lm[slot, 0] = l0
        out_am[slot, 0] = hx
        s += e_r + hy + hz
    return s


@njit(cache=True)
def _time_newton_step(calls, mode, a, x0, q0, v0, a0, W0, A0, Qg0, Kg0, fixed_by_node, dx, dxs, perm, free, Ac,
                      Wc, pivc, yc, band_x, nb):
    """A step's Newton alone, in the loop's order (the state copied to the iterate, the predictor and its update,
    three iterations of evaluation with the tangent, solve over the free DOFs and update, the last residual),
    none of the loop's other bookkeeping: the kernels' cost in place, against the sum of their costs alone.
    ``mode``: 1 the solves, 2 the updates, 3 both (0: the four evaluations at the state alone)."""
    (h, beta, gamma, ca, cv, x, q, _x0, _q0, _v0, _a0, _W0, _A0, v, acc, W, A, th, D, vec, a0_alg, A0_alg, a1, A1, Qg,
     Kg, conn, K0, Gamma0, N, dNds, wJ, C, Me, J, own, first, Kbi, Kib, dof0, fixed, fixed_diagonal, r, K, bw, Kn,
     amp, load_kind, load_ptr, load_nodes, load_F, load_idx, load_Ffree, load_F2, fp) = a
    x, q, x0, q0, v0, a0, W0, A0 = _b(x), _b(q), _b(x0), _b(q0), _b(v0), _b(a0), _b(W0), _b(A0)
    v, acc, W, A, th, D, vec, a0_alg, A0_alg, a1, A1 = (_b(v), _b(acc), _b(W), _b(A), _b(th), _b(D), _b(vec),
                                                        _b(a0_alg), _b(A0_alg), _b(a1), _b(A1))
    Qg, Kg, Qg0, Kg0, conn, K0 = _b(Qg), _b(Kg), _b(Qg0), _b(Kg0), _b(conn), _b(K0)
    Gamma0, N, dNds = _b(Gamma0), _b(N), _b(dNds)
    wJ, C, Me, J = _b(wJ), _b(C), _b(Me), _b(J)
    own, first, Kbi, Kib, dof0, fixed = _b(own), _b(first), _b(Kbi), _b(Kib), _b(dof0), _b(fixed)
    fixed_diagonal, r, K, Kn, amp = _b(fixed_diagonal), _b(r), _b(K), _b(Kn), _b(amp)
    load_kind, load_ptr, load_nodes, load_F = _b(load_kind), _b(load_ptr), _b(load_nodes), _b(load_F)
    load_idx, load_Ffree, load_F2, fp = _b(load_idx), _b(load_Ffree), _b(load_F2), _b(fp)
    fixed_by_node, dx, dxs, perm, free, Ac, Wc = _b(fixed_by_node), _b(dx), _b(dxs), _b(perm), _b(free), _b(Ac), _b(Wc)
    pivc, yc, band_x = _b(pivc), _b(yc), _b(band_x)
    s = 0.0
    for _ in range(calls):
        x[:] = x0
        q[:] = q0
        Qg[:] = Qg0
        Kg[:] = Kg0
        kernels_step.predict_into(q0, v0, a0, W0, A0, h, 0.5 * h * h, fixed_by_node, dx)
        if mode & 2:
            kernels.update_nodes(x, q, dx)
            kernels.update_gauss(conn, N, dNds, Qg, Kg, dx)
        for it in range(4):
            rel, _, _ = kernels_step._evaluate(it < 3, 0, h, beta, gamma, ca, cv, 0.0, 0.0, x, q, x0, q0, v0, a0, W0,
                                               A0, v, acc, W, A, th, D, vec, False, a0_alg, A0_alg, a1, A1, Qg, Kg,
                                               conn, K0, Gamma0, N, dNds, wJ, C, Me, J, own, first, Kbi, Kib, dof0,
                                               fixed, fixed_diagonal, r, K, bw, Kn, amp, load_kind, load_ptr,
                                               load_nodes, load_F, load_idx, load_Ffree, load_F2, fp)
            s += rel
            if it == 3:
                break
            if mode & 1:
                for i in range(nb):
                    dxs[i] = -r[i]
                blockband.solve_compact(K, bw, dxs[:nb], free, Ac, Wc, pivc, yc, band_x)
                dxs[:nb] = band_x
                for i in range(dx.shape[0]):
                    for c6 in range(6):
                        dx[i, c6] = dxs[6 * perm[i] + c6]
            if mode & 2:
                kernels.update_nodes(x, q, dx)
                kernels.update_gauss(conn, N, dNds, Qg, Kg, dx)
    return s


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=os.path.join(os.path.dirname(__file__), "results-loop-kernels.json"))
    args = p.parse_args(argv)
    cn, st = _p4_state()
    s = cn.static
    system = cn.system
    h = 0.1
    beta, gamma = cn.fp[0], cn.fp[1]
    ca, cv = 1.0 / (beta * h * h), gamma / (beta * h)
    n = st.x.shape[0]
    x, q = st.x.copy(), st.q.copy()
    x[:, :2] += 1e-3 * st.v[:, :2]  # an iterate a little off the state: a step under way
    Qg, Kg = (a.copy() for a in st.gauss[0])
    v, acc, W, A, vec, th = (np.zeros((n, 3)) for _ in range(6))
    D = np.zeros((n, 3, 3))
    amp = np.zeros((len(cn.loads), 1))
    e3 = np.zeros((0, 3))
    ev = (h, beta, gamma, ca, cv, x, q, st.x, st.q, st.v, st.a, st.W, st.A, v, acc, W, A, th, D, vec, e3, e3,
          e3, e3, Qg, Kg, s["conn"], s["K0"], s["Gamma0"], s["N"], s["dNds"], s["wJ"], s["C"], s["Me"], s["J"],
          s["own"], s["first"], s["Kbi"], s["Kib"], s["dof0"], s["fixed"], s["fixed_diagonal"], s["r"], s["K"],
          system.block_bandwidth, s["Kn"], amp, s["load_kind"], s["load_ptr"], s["load_nodes"], s["load_F"],
          s["load_idx"], s["load_Ffree"], s["load_F2"], cn.fp)
    out = {"evaluation with the tangent": _best(_time_evaluate, True, ev),
           "evaluation, residual only": _best(_time_evaluate, False, ev)}
    # the same at the predictor's iterate: a step rotation at every node, as a step's first evaluations
    # see it (the iterate above has none, and the kinematics' atan2 and tan are skipped there)
    dxp = np.zeros((n, 6))
    kernels_step.predict_into(st.q, st.v, st.a, st.W, st.A, h, 0.5 * h * h, s["fixed_by_node"], dxp)
    xp, qp, Qgp, Kgp = st.x.copy(), st.q.copy(), Qg.copy(), Kg.copy()
    kernels.update_nodes(xp, qp, dxp)
    kernels.update_gauss(s["conn"], s["N"], s["dNds"], Qgp, Kgp, dxp)
    evp = ev[:5] + (xp, qp) + ev[7:24] + (Qgp, Kgp) + ev[26:]
    out["evaluation with the tangent, at the predictor's iterate"] = _best(_time_evaluate, True, evp)
    out["evaluation, residual only, at the predictor's iterate"] = _best(_time_evaluate, False, evp)
    sweep = (x, s["conn"], Qg, Kg, s["K0"], s["Gamma0"], s["N"], s["dNds"], s["wJ"], s["C"], s["dof0"], s["fixed"],
             s["r"], s["K"], system.block_bandwidth, s["Me"], vec, ca, s["Kn"], s["own"], s["first"], s["Kbi"],
             s["Kib"])
    out["element sweep with the tangent (kernels.beam_internal)"] = _best(_time_sweep, True, *sweep)
    out["element sweep, residual only"] = _best(_time_sweep, False, *sweep)
    out["Newmark kinematics"] = _best(_time_kinematics, x, q, st.x, st.q, st.v, st.a, st.W, st.A, h, beta, gamma,
                                      v, acc, W, A, th, D)
    out["Newmark kinematics, at the predictor's iterate"] = _best(_time_kinematics, xp, qp, st.x, st.q, st.v, st.a,
                                                                  st.W, st.A, h, beta, gamma, v, acc, W, A, th, D)
    out["an evaluation's own work besides its kernels"] = _best(_time_evaluation_rest, s["r"], vec, acc, s["K"],
                                                                s["fixed_diagonal"], cn.fp)
    out["rotational inertia (kernels.rot_inertia)"] = _best(_time_rot_inertia, q, W, A, s["J"], D, ca, cv,
                                                           s["dof0"], s["fixed"], s["r"], s["K"],
                                                           system.block_bandwidth, s["Kn"])
    kernels_step._evaluate(True, 0, h, beta, gamma, ca, cv, 0.0, 0.0, *ev[5:20], False, *ev[20:])  # a tangent
    b = -s["r"][:system.n_band].copy()
    xs = np.zeros(system.n_band)
    # the 6x6 block LU's own work arrays (the loop's are empty where it solves over the free DOFs)
    out["band solve, 6x6 blocks (blockband.solve)"] = _best(_time_solve, s["K"], system.block_bandwidth, b,
                                                           system._W, system._piv.copy(), xs)
    x6 = xs.copy()
    free, Ac, Wc, pivc, yc = system.compact_solve
    out[f"band solve over the free DOFs, {free.size}x{free.size} blocks (blockband.solve_compact)"] = _best(
        _time_solve_compact, s["K"], system.block_bandwidth, b, free, Ac, Wc, pivc, yc, xs)
    out["largest difference of the two solutions, relative"] = float(np.max(np.abs(xs - x6)) / np.max(np.abs(x6)))
    dx = np.zeros((n, 6))
    out["multiplicative update, nodes and Gauss points, zero increment"] = _best(
        _time_update, x.copy(), q.copy(), s["conn"], s["N"], s["dNds"], Qg.copy(), Kg.copy(), dx)
    # the increments a step's updates apply: the predictor's, then Newton's corrections (smaller each time;
    # below 1e-4 rad the rotation's series branch runs, without sin and cos)
    for scale in (1.0, 1e-2, 1e-5):
        out[f"multiplicative update, nodes and Gauss points, {scale:g} x the predictor's increment"] = _best(
            _time_update, x.copy(), q.copy(), s["conn"], s["N"], s["dNds"], Qg.copy(), Kg.copy(), scale * dxp)
    # the loop's bookkeeping (one step: an attempt's start, three iterations' glue, the step's end)
    z3 = np.zeros((n, 3))
    it = (x.copy(), q.copy(), v.copy(), acc.copy(), W.copy(), A.copy(), Qg.copy(), Kg.copy())
    st0 = (st.x.copy(), st.q.copy(), st.v.copy(), st.a.copy(), st.W.copy(), st.A.copy(), Qg.copy(), Kg.copy())
    out["attempt start: state copies and predictor"] = _best(_time_attempt_start, *it, *st0, h, s["fixed_by_node"],
                                                             dx)
    out["the eight state copies alone"] = _best(_time_copies, *it, *st0)
    out["iteration glue: rhs, permutation, increment size"] = _best(
        _time_iteration_glue, s["r"], np.zeros(s["r"].size), xs.copy(), s["perm"], dx, system.n_band, cn.fp[4])
    out["step end: finite, forces, momenta, work, step check, copies back"] = _best(
        _time_step_end, *it, *st0, th, s["J"], np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), z3,
        s["m_indptr"], s["m_indices"], s["m_data"], s["load_kind"], s["load_ptr"], s["load_nodes"], s["load_F"],
        amp)
    o = cn.outputs
    out["recording a stored step (nodal outputs)"] = _best(_time_record, 0, x, q, v, acc, W, A, s["J"], s["Q0"], z3,
                                                          o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[11], o[12])
    nargs = (ev, st.x, st.q, st.v, st.a, st.W, st.A, st.gauss[0][0], st.gauss[0][1],
        s["fixed_by_node"], np.zeros((n, 6)), np.zeros(s["r"].size), s["perm"], free, Ac, Wc, pivc, yc,
        np.zeros(system.n_band), system.n_band)
    out["a step's Newton in place (3 iterations, kernels and glue only)"] = _best(_time_newton_step, 3, *nargs)
    out["the same, the four evaluations alone (no solves, no updates)"] = _best(_time_newton_step, 0, *nargs)
    out["the same with the solves, no updates"] = _best(_time_newton_step, 1, *nargs)
    out["the same with the updates, no solves"] = _best(_time_newton_step, 2, *nargs)
    out["load average"] = os.getloadavg()[0]
    for k, v in out.items():
        print(f"| {k} | {v:.3g} |")
    with open(args.json, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
