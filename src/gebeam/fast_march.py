"""The compiled path of a dynamic run: many Newmark or generalised-alpha steps per call of
:func:`gebeam.kernels_step.newmark_march`, for the models it covers.

``solver._march`` asks :func:`compiled_march` for a :class:`CompiledNewmark` before it steps; where
there is one, every user step that starts at full size (no cut pending) goes through it, and the
Python path (``Newmark.step``, ``newton``, the step check, the recorder) takes over for a step the
loop hands back (a failure from both of Newton's starts, a rejected or non-finite step, a band
solve that needs LAPACK's pivoted fallback): it redoes that step, with its cuts, exactly as it
would have anyway, and the compiled path resumes at the next full-size step.  Both paths make the
same decisions from the same numbers (the convergence test, the residual and increment measures
and the predictor are shared kernels), so they take the same steps with the same Newton
iterations; what the compiled loop sums in another order (the kinetic energy, the work of the
loads) differs by round-off.

What it covers (docs/integrators.md, "Which path runs"): :class:`~gebeam.integrators.Newmark` and
:class:`~gebeam.integrators.GeneralizedAlpha` without error control (``tolerance``), one element
group (the beams of one element order), no prescribed motions, ties, point masses or nodes outside
elements, at most :data:`MAX_ELEMENTS` elements (beyond that a step's arithmetic dwarfs its Python
overhead and the Python path reports where the time goes, ``info["timings"]``).
"""

from __future__ import annotations

from time import perf_counter

import numpy as np

from .compiled import kernels_step
from .integrators import GeneralizedAlpha, Newmark

__all__ = ["MAX_ELEMENTS", "CompiledNewmark", "compiled_march", "why_not_compiled"]

MAX_ELEMENTS = 500
CHUNK = 256  # steps per call at most when a progress callback waits for them


def why_not_compiled(system, integrator, tolerance) -> str | None:
    """Why the compiled loop does not run this model (None: it does)."""
    if type(integrator) not in (Newmark, GeneralizedAlpha):
        return (f"integrator {getattr(integrator, 'name', type(integrator).__name__)} (the compiled loop is "
                "Newmark's and generalised-alpha's)")
    if tolerance:
        return "error control (tolerance)"
    if len(system.disc.groups) != 1:
        return "elements of several orders (several element groups)"
    if system.prescribed:
        return "prescribed motions"
    if system.ties[0].size:
        return "ties"
    if system._point_conn.size or system._loose.size:
        return "point masses or nodes outside elements"
    kinds = {getattr(d, "kind", None) for d in system.damping} - {"linear", "angular"}
    if kinds:  # a damping the loop does not assemble (strain-rate damping, kind "stiffness")
        return f"damping of kind {', '.join(sorted(map(str, kinds)))}"
    if getattr(system, "frame", None) is not None:
        return "a rotating frame (gebeam.rotating)"
    if system.disc.groups[0].n_elements > MAX_ELEMENTS:
        return f"more than {MAX_ELEMENTS} elements"
    if not system.compiled_steps:
        return "switched off (System.compiled_steps = False)"
    return None


def compiled_march(system, integrator, settings, tolerance, recorder, sections):
    """A :class:`CompiledNewmark` for this run, or None where the Python path runs."""
    if why_not_compiled(system, integrator, tolerance) is not None:
        return None
    return CompiledNewmark(system, integrator, settings, recorder, sections)


def _f8(a):
    return np.ascontiguousarray(a, dtype=np.float64)


class CompiledNewmark:
    """The arguments of :func:`~gebeam.kernels_step.newmark_march` that do not change over a run."""

    def __init__(self, system, integrator, settings, recorder, sections):
        from .solver import ENERGY_JUMP, MAX_STEP_ROTATION

        self.system, self.rec = system, recorder
        g = system.disc.groups[0]
        self.group = g
        cond = bool(system.condensed[0])
        Kbi, Kib = system.couplings[0]
        z = system._condensing[0][3] if cond else np.zeros((0, 0))
        self.alpha = isinstance(integrator, GeneralizedAlpha)
        self.ip = np.array([settings.max_iter, Newmark.SLOW, system.block_bandwidth, system.n_band, int(cond),
                            int(bool(sections)), 0, 0, 0, int(self.alpha), 0, -1], dtype=np.int64)
        self.integrator = integrator  # its Newton hint (gebeam.newton's converges_at) goes in and out
        self.fp = np.zeros(22)
        beta, gamma = (0.0, 0.0) if self.alpha else (integrator.beta, integrator.gamma)
        self.fp[:7] = (beta, gamma, settings.rtol, settings.xtol, system.disc.length, system.noise_u, system.noise_r)
        self.fp[14:16] = (MAX_STEP_ROTATION, ENERGY_JUMP)
        if self.alpha:
            self.fp[18:22] = integrator.parameters()
        M = system.mass_matrix  # the CSR product of System._nodal_momenta
        self.loads = system.loads
        kinds, ptr, nodes, F, idx, Ffree, F2 = [], [0], [], [], [], [], []
        for (_, follower, nd, Fl), (ix, Ff, F2u, F2r) in zip(system.loads, system._load_dofs):
            kinds.append(int(bool(follower)))
            ptr.append(ptr[-1] + nd.size)
            nodes.append(nd)
            F.append(Fl)
            idx.append(ix)
            Ffree.append(Ff)
            F2.append((F2u, F2r))
        cat = np.concatenate
        self.static = dict(
            conn=g.conn, K0=g.K0, Gamma0=g.Gamma0, N=g.N, dNds=g.dNds, wJ=g.wJ, C=g.C, Me=g.Me,
            J=system.disc.J_node, Q0=system.disc.Q0, own=system._rot_own[0], first=system._first_writers[0],
            Kbi=Kbi, Kib=Kib, z=z, elements=np.ascontiguousarray(g.elements, dtype=np.int64),
            dof0=system.dof0, perm=system.perm, fixed=system.fixed, fixed_by_node=system.fixed_by_node,
            fixed_diagonal=np.ascontiguousarray(system._fixed_diagonal, dtype=np.int64), r=system.r, K=system.K,
            Wband=system._W if not system.compact_solve[0].size else np.zeros((0, 0, 6, 6)),  # 6x6 LU unused
            piv=system._piv, band_x=system._band_x, Kn=system._Kn, compact=system.compact_solve,
            m_indptr=M.indptr.astype(np.int64), m_indices=M.indices.astype(np.int64), m_data=_f8(M.data),
            load_kind=np.array(kinds, dtype=np.int64), load_ptr=np.array(ptr, dtype=np.int64),
            load_nodes=cat(nodes).astype(np.int64) if nodes else np.zeros(0, dtype=np.int64),
            load_F=_f8(cat(F)) if F else np.zeros((0, 6)),
            load_idx=np.ascontiguousarray(cat(idx), dtype=np.int64) if idx else np.zeros((0, 6), dtype=np.int64),
            load_Ffree=_f8(cat(Ffree)) if Ffree else np.zeros((0, 6)),
            load_F2=_f8(np.array(F2).reshape(-1, 2)))
        D = recorder.data
        nq = g.N.shape[0]
        self.sect = np.zeros((g.n_elements, nq, 18))
        none4 = np.zeros((0, 0, 0, 0))
        self.outputs = [D[k] for k in ("t", "x", "q", "v", "a", "omega", "alpha", "kinetic_energy", "strain_energy",
                                       "external_work", "damping_work", "linear_momentum", "angular_momentum")]
        self.outputs += [D[k] if sections else none4 for k in ("strain", "stress", "stress_spatial")]
        self.steps = 0  # user steps the compiled loop took
        self.seconds = 0.0  # and the time it took

    def run(self, state, times, stored, f0, fd0, check, w_ext, w_damp, stop_at_store):
        """Steps from ``state`` to ``times[0], times[1], ...`` (``stored[j]``: whether step j is
        stored), the work totals, the forces at the start (``fd0`` None: no damping acts) and the
        step check's record carried in and out.  Returns (steps taken, state, f0, fd0, w_ext,
        w_damp, stopped for the Python path)."""
        system, rec = self.system, self.rec
        st = state.copy()
        ip, fp = self.ip, self.fp
        ip[6] = int(st.aux["newmark_start"][0]) if "newmark_start" in st.aux else 0
        ip[7] = int(stop_at_store)
        ip[8] = int(fd0 is not None)
        ip[10] = getattr(self.integrator, "_converges_at", 0)
        ip[11] = getattr(self.integrator, "_last_iterations", -1)
        fp[7] = st.t
        fp[8:14] = (check.E0, check.scale, check.largest["rotation"], check.largest["energy_jump"], w_ext, w_damp)
        amp = np.array([[float(a(float(t))) for t in times] for a, _, _, _ in self.loads]).reshape(-1, times.size)
        mu = np.array([system.damping_coefficients(float(t)) for t in times], dtype=float).reshape(-1, 2)
        if rec.keep_history:
            slots = np.where(stored, rec.k + np.cumsum(stored) - 1, -1)
        else:
            slots = np.where(stored, 0, -1)
        f0 = _f8(f0).copy()
        fd = np.zeros_like(f0) if fd0 is None else _f8(fd0).copy()
        i0 = rec.n_step
        D = rec.data
        s = self.static
        Qg, Kg = st.gauss[0]
        if self.alpha:  # the algorithmic accelerations (GeneralizedAlpha._kinematics' defaults)
            a_alg, A_alg = _f8(st.aux.get("a_alg", st.a)).copy(), _f8(st.aux.get("A_alg", st.A)).copy()
        else:
            a_alg = A_alg = np.zeros((0, 3))
        t0 = perf_counter()
        done, why = kernels_step.newmark_march(
            ip, fp, _f8(times), np.ascontiguousarray(amp), _f8(mu[:, 0]), _f8(mu[:, 1]), slots.astype(np.int64),
            st.x, st.q, st.v, st.a, st.W, st.A, Qg, Kg, a_alg, A_alg,
            s["conn"], s["K0"], s["Gamma0"], s["N"], s["dNds"], s["wJ"], s["C"], s["Me"], s["J"], s["Q0"],
            s["own"], s["first"], s["Kbi"], s["Kib"], s["z"], s["elements"], s["dof0"], s["perm"], s["fixed"],
            s["fixed_by_node"], s["fixed_diagonal"], s["r"], s["K"], s["Wband"], s["piv"], s["band_x"], s["Kn"],
            *s["compact"],
            s["m_indptr"], s["m_indices"], s["m_data"], s["load_kind"], s["load_ptr"], s["load_nodes"],
            s["load_F"], s["load_idx"], s["load_Ffree"], s["load_F2"], f0, fd,
            *self.outputs, self.sect, D["newton_iterations"][i0:], D["newton_residual"][i0:])
        self.seconds += perf_counter() - t0
        self.integrator._converges_at, self.integrator._last_iterations = int(ip[10]), int(ip[11])
        system._stale = True  # the tangent holds the loop's last assembly
        system._updates += 1  # and the last sweep is not of a state Python has (System.strain_energy)
        done = int(done)
        self.steps += done
        if done:
            h = np.diff(np.r_[state.t, times[:done]])
            D["step_time"][i0:i0 + done] = times[:done]
            D["step_cuts"][i0:i0 + done] = 0
            D["substeps"][i0:i0 + done] = 1
            D["min_step"][i0:i0 + done] = h
            rec.n_step += done
            rec.k += int(np.count_nonzero(stored[:done]))
            st.t = float(fp[7])
            if self.alpha:
                st.aux["a_alg"], st.aux["A_alg"] = a_alg, A_alg
            else:
                st.aux["newmark_start"] = np.array([float(ip[6])])
            check.E0, check.E1, check.scale = float(fp[8]), float(fp[8]), float(fp[9])
            check.largest["rotation"], check.largest["energy_jump"] = float(fp[10]), float(fp[11])
            check.rot, check.jump = float(fp[16]), float(fp[17])
            return done, st, f0, (fd if ip[8] else None), float(fp[12]), float(fp[13]), why == 1
        return 0, state, f0, fd0, w_ext, w_damp, why == 1
