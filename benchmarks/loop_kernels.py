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
the same tangent, and a multiplicative update.  Prints microseconds per call and writes them to
``benchmarks/results-loop-kernels.json``.
"""

from __future__ import annotations

import argparse
import json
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
    sweep = (x, s["conn"], Qg, Kg, s["K0"], s["Gamma0"], s["N"], s["dNds"], s["wJ"], s["C"], s["dof0"], s["fixed"],
             s["r"], s["K"], system.block_bandwidth, s["Me"], vec, ca, s["Kn"], s["own"], s["first"], s["Kbi"],
             s["Kib"])
    out["element sweep with the tangent (kernels.beam_internal)"] = _best(_time_sweep, True, *sweep)
    out["element sweep, residual only"] = _best(_time_sweep, False, *sweep)
    out["Newmark kinematics"] = _best(_time_kinematics, x, q, st.x, st.q, st.v, st.a, st.W, st.A, h, beta, gamma,
                                      v, acc, W, A, th, D)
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
    out["multiplicative update, nodes and Gauss points"] = _best(_time_update, x.copy(), q.copy(), s["conn"],
                                                                 s["N"], s["dNds"], Qg.copy(), Kg.copy(), dx)
    out["load average"] = os.getloadavg()[0]
    for k, v in out.items():
        print(f"| {k} | {v:.3g} |")
    with open(args.json, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
