"""Compiled element and nodal kernels: internal forces, consistent tangents, inertia, updates.

Each kernel loops over all elements (or nodes) in compiled code and scatters straight into the
global residual ``r`` and the tangent ``K`` in block band storage (:mod:`gebeam.blockband`:
``K[I, bw + J - I]`` is the 6x6 block of the node positions I, J, bw the node bandwidth).  Rows and
columns of fixed DOFs are skipped; the caller puts ones on their diagonal.  ``dof0[node] = 6 I`` is
the first global DOF of a node at position I (DOFs ux uy uz rx ry rz).  The interior nodes of 3-
and 4-node elements are condensed (:func:`condense`, :func:`expand`): they are numbered after all
end nodes, element by element, so that an element's ``Kii`` lies in ``K``; its couplings with the
end nodes are kept per element (``Kbi``, ``Kib``).  :func:`beam_internal` *sets* every block it is
the first to write (the couplings and the interior nodes' blocks ``Kii``, which belong to one
element each, and the first element's share of every other block), which spares zeroing the
tangent before an assembly; the kernels that run after it (:func:`mass_apply`,
:func:`rot_inertia`, the loads) add.  ``kernels_em.em_internal`` sets the couplings and ``Kii``
and adds the rest, on a zeroed tangent.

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
from numba import carray, njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic

from .blockband import _dot12  # sum_j Xi[j] v_j over 12 values, in order


def _stack_pointer(dtype):
    """An intrinsic ``f(n)``: a pointer to ``n`` (a constant) items of ``dtype`` in the stack frame
    of the compiled function that calls it (an LLVM ``alloca`` in its entry block).  A kernel's
    small scratch arrays are made with it, ``carray(_stack_f8(9), (3, 3))``: no heap allocation
    (``np.zeros`` costs about 30 ns a call, several per kernel call, on a 5-element model a tenth of
    a residual evaluation), no reference counting, and arrays LLVM knows alias nothing else.  Their
    entries are not initialised; they must not outlive the call (never returned or stored)."""

    @intrinsic(prefer_literal=True)
    def stack(typingctx, n):
        if not isinstance(n, types.IntegerLiteral):
            raise TypingError("the size of a stack array must be a constant")
        size = n.literal_value

        def codegen(context, builder, sig, args):
            ty = context.get_value_type(dtype)
            return cgutils.alloca_once(builder, ty, size=context.get_constant(types.intp, size))

        return types.CPointer(dtype)(n), codegen

    return stack


_stack_f8 = _stack_pointer(types.float64)
_stack_i8 = _stack_pointer(types.int64)


@intrinsic
def _borrowed(typingctx, arr):
    """The array ``arr`` without its reference count (its meminfo pointer null), for a compiled
    function that holds ``arr`` for the whole time it uses the result: each numba function an
    array is passed to increments and decrements its count, an atomic operation (about 7 ns) --
    with the dozens of arrays a Newton iteration passes to its kernels, a fifth of a P4
    evaluation.  The result must not outlive ``arr`` (never returned or stored)."""
    if not isinstance(arr, types.Array):
        raise TypingError("_borrowed takes an array")

    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, value=args[0])
        out = context.make_array(sig.return_type)(context, builder)
        for field in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(out, field, getattr(src, field))
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        return out._getvalue()

    return arr(arr), codegen


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _add(K, bw, fixed, i, j, v):
    """K[i, j] += v for the global DOFs i, j (unless one is fixed)."""
    if fixed[i] or fixed[j]:
        return
    I = i // 6
    K[I, bw + j // 6 - I, i % 6, j % 6] += v


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _coupling(a, b, nen):
    """Whether local nodes a, b of an element with condensed interior nodes couple an end node
    (local 0 or nen - 1) with an interior one: those blocks are kept per element, not in the band."""
    return (0 < a < nen - 1) != (0 < b < nen - 1)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _coupling_place(a, b, nen):
    """Where the 6x6 block of local nodes a, b of a condensed element goes when one of them is an end
    node (local 0 or nen - 1) and the other an interior one: (in Kbi, not Kib; first row; first
    column) of the element's coupling matrix."""
    if 0 < b < nen - 1:  # row of an end node, column of an interior one
        return True, 0 if a == 0 else 6, 6 * (b - 1)
    return False, 6 * (a - 1), 0 if b == 0 else 6


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _add_coupling(Kbi, Kib, e, nen, a, b, i, j, v):
    """Add v at DOF i of local node a, DOF j of local node b (one end node, one interior node)."""
    in_bi, ra, cb = _coupling_place(a, b, nen)
    if in_bi:
        Kbi[e, ra + i, cb + j] += v
    else:
        Kib[e, ra + i, cb + j] += v


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def scatter_tangent(Ke, e, conn, dof0, fixed, K, bw, cond, Kbi, Kib):
    """Add the tangent ``Ke`` (6 nen x 6 nen) of element e to the block band ``K``; if ``cond``, set
    its end-interior couplings in ``Kbi`` (end rows) and ``Kib`` (interior rows) instead, and its
    interior nodes' blocks ``Kii`` in ``K``.  Rows and
    columns of fixed DOFs stay out of the matrix: they are zeroed in ``Ke`` first (elements at
    supports only), so that the scatter needs no test per entry."""
    nen = conn.shape[1]
    for a in range(nen):
        da = dof0[conn[e, a]]
        for i in range(6):
            if fixed[da + i]:
                for k in range(6 * nen):
                    Ke[6 * a + i, k] = 0.0
                    Ke[k, 6 * a + i] = 0.0
    for a in range(nen):
        Ia = dof0[conn[e, a]] // 6
        a_in = cond and 0 < a < nen - 1
        for b in range(nen):
            b_in = cond and 0 < b < nen - 1
            if a_in != b_in:  # end-interior couplings of a condensed element
                in_bi, ra, cb = _coupling_place(a, b, nen)
                dst = Kbi[e] if in_bi else Kib[e]
                for i in range(6):
                    for j in range(6):
                        dst[ra + i, cb + j] = Ke[6 * a + i, 6 * b + j]
                continue
            blk = K[Ia, bw + dof0[conn[e, b]] // 6 - Ia]
            if a_in:  # interior nodes' block (Kii): this element's alone, set
                for i in range(6):
                    for j in range(6):
                        blk[i, j] = Ke[6 * a + i, 6 * b + j]
            else:
                for i in range(6):
                    for j in range(6):
                        blk[i, j] += Ke[6 * a + i, 6 * b + j]


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _qmat_into(q, R):
    """R = the rotation matrix of the unit quaternion q (w, x, y, z), in place."""
    _qmat(q[0], q[1], q[2], q[3], R)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _qmat(w, x, y, z, R):
    """:func:`_qmat_into` of the quaternion (w, x, y, z) given by its entries: hot loops pass
    ``q[i, 0], ..., q[i, 3]`` rather than the row ``q[i]``, whose view costs two atomic reference
    count updates (about as much as the matrix itself)."""
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _skew(a0, a1, a2, S):
    """S = skew(a) for the vector (a0, a1, a2), in place."""
    S[0, 0] = 0.0
    S[0, 1] = -a2
    S[0, 2] = a1
    S[1, 0] = a2
    S[1, 1] = 0.0
    S[1, 2] = -a0
    S[2, 0] = -a1
    S[2, 1] = a0
    S[2, 2] = 0.0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _skew_into(a, S):
    _skew(a[0], a[1], a[2], S)


MAX_NODES = 4  # nodes of the largest elements (order 3); they have 3 stiffness points


@njit(cache=True, inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _gauss_tangent(e, g, Lam, dphi, nsp, msp, C, PC, c, P, cP, Pc, PcP, G, Sn, Sm, Mg):
    """Gauss point g's four 6x6 matrices of :func:`beam_internal`'s tangent, rows 4 g + (uu, ut, tu,
    tt) of ``Mg`` (their zero quadrants left as they are)."""
    # c = Pi C Pi^T with Pi = diag(Lambda, Lambda)
    for I in range(6):
        bi = 3 * (I // 3)
        i = I % 3
        for J in range(6):
            PC[I, J] = (Lam[i, 0] * C[e, bi, J] + Lam[i, 1] * C[e, bi + 1, J]
                        + Lam[i, 2] * C[e, bi + 2, J])
    for I in range(6):
        for J in range(6):
            bj = 3 * (J // 3)
            j = J % 3
            c[I, J] = PC[I, bj] * Lam[j, 0] + PC[I, bj + 1] * Lam[j, 1] + PC[I, bj + 2] * Lam[j, 2]
    P[0, 1] = -dphi[2]
    P[0, 2] = dphi[1]
    P[1, 0] = dphi[2]
    P[1, 2] = -dphi[0]
    P[2, 0] = -dphi[1]
    P[2, 1] = dphi[0]
    for I in range(6):
        for j in range(3):
            cP[I, j] = c[I, 0] * P[0, j] + c[I, 1] * P[1, j] + c[I, 2] * P[2, j]
    for i in range(3):
        for J in range(6):
            Pc[i, J] = P[i, 0] * c[0, J] + P[i, 1] * c[1, J] + P[i, 2] * c[2, J]
    for i in range(3):
        for j in range(3):
            PcP[i, j] = Pc[i, 0] * P[0, j] + Pc[i, 1] * P[1, j] + Pc[i, 2] * P[2, j]
    nd = nsp[0] * dphi[0] + nsp[1] * dphi[1] + nsp[2] * dphi[2]
    for i in range(3):
        for j in range(3):
            G[i, j] = nsp[i] * dphi[j]
        G[i, i] -= nd
    _skew_into(nsp, Sn)
    _skew_into(msp, Sm)
    # material part B_a^T c B_b with B_a = [[N_a' 1, N_a P], [0, N_a' 1]] and the geometric
    # part (eq. 23), gathered by the shape-function products they multiply:
    # K_ab = w (N_a' N_b Kuu + N_a' N_b Kut + N_a N_b' Ktu + N_a N_b Ktt) with
    # Kuu = c, Kut = [[0, cP_1 - skew(n)], [0, cP_2 - skew(m)]],
    # Ktu = [[0, 0], [skew(n) - Pc_1, -Pc_2]], Ktt = [[0, 0], [0, G - P c11 P]]
    g4 = 4 * g
    for I in range(6):
        for J in range(6):
            Mg[g4, 6 * I + J] = c[I, J]
    for i in range(3):
        for j in range(3):
            Mg[g4 + 1, 6 * i + 3 + j] = cP[i, j] - Sn[i, j]
            Mg[g4 + 1, 6 * (3 + i) + 3 + j] = cP[3 + i, j] - Sm[i, j]
            Mg[g4 + 2, 6 * (3 + i) + j] = Sn[i, j] - Pc[i, j]
            Mg[g4 + 2, 6 * (3 + i) + 3 + j] = -Pc[i, 3 + j]
            Mg[g4 + 3, 6 * (3 + i) + 3 + j] = G[i, j] - PcP[i, j]


@njit(cache=True, inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _gauss_tangent_live(e, g, k, live, need, Lam, dphi, nsp, msp, C, PC, c, P, Sn, Sm, Mc):
    """:func:`_gauss_tangent`'s entries of the live components ``live[:k]`` alone, entry ``k i + j``
    of each row of ``Mc`` for the components live[i], live[j]; each computed as there (the same
    products summed in the same order), from the entries of c = Pi C Pi^T with ``need``."""
    for I in range(6):
        if need[I]:
            bi = 3 * (I // 3)
            i = I % 3
            for J in range(6):
                PC[I, J] = (Lam[i, 0] * C[e, bi, J] + Lam[i, 1] * C[e, bi + 1, J]
                            + Lam[i, 2] * C[e, bi + 2, J])
    for I in range(6):
        if need[I]:
            for J in range(6):
                if need[J]:
                    bj = 3 * (J // 3)
                    j = J % 3
                    c[I, J] = PC[I, bj] * Lam[j, 0] + PC[I, bj + 1] * Lam[j, 1] + PC[I, bj + 2] * Lam[j, 2]
    P[0, 1] = -dphi[2]
    P[0, 2] = dphi[1]
    P[1, 0] = dphi[2]
    P[1, 2] = -dphi[0]
    P[2, 0] = -dphi[1]
    P[2, 1] = dphi[0]
    nd = nsp[0] * dphi[0] + nsp[1] * dphi[1] + nsp[2] * dphi[2]
    _skew_into(nsp, Sn)
    _skew_into(msp, Sm)
    g4 = 4 * g
    for i in range(k):
        I = live[i]
        for j in range(k):
            J = live[j]
            t = k * i + j
            Mc[g4, t] = c[I, J]
            if J >= 3:  # cP_1 - skew(n), cP_2 - skew(m)
                jj = J - 3
                cPv = c[I, 0] * P[0, jj] + c[I, 1] * P[1, jj] + c[I, 2] * P[2, jj]
                Mc[g4 + 1, t] = cPv - Sn[I, jj] if I < 3 else cPv - Sm[I - 3, jj]
            else:
                Mc[g4 + 1, t] = 0.0
            if I >= 3:  # skew(n) - Pc_1, -Pc_2
                ii = I - 3
                Pcv = P[ii, 0] * c[0, J] + P[ii, 1] * c[1, J] + P[ii, 2] * c[2, J]
                Mc[g4 + 2, t] = Sn[ii, J] - Pcv if J < 3 else -Pcv
            else:
                Mc[g4 + 2, t] = 0.0
            if I >= 3 and J >= 3:  # G - P c11 P
                ii = I - 3
                jj = J - 3
                Pc0 = P[ii, 0] * c[0, 0] + P[ii, 1] * c[1, 0] + P[ii, 2] * c[2, 0]
                Pc1 = P[ii, 0] * c[0, 1] + P[ii, 1] * c[1, 1] + P[ii, 2] * c[2, 1]
                Pc2 = P[ii, 0] * c[0, 2] + P[ii, 1] * c[1, 2] + P[ii, 2] * c[2, 2]
                PcPv = Pc0 * P[0, jj] + Pc1 * P[1, jj] + Pc2 * P[2, jj]
                Gv = nsp[ii] * dphi[jj]
                if ii == jj:
                    Gv -= nd
                Mc[g4 + 3, t] = Gv - PcPv
            else:
                Mc[g4 + 3, t] = 0.0


@njit(cache=True, nogil=True)
def beam_internal(x, conn, Qg, Kg, K0, Gamma0, N, dNds, wJ, C, dof0, fixed, r, K, bw,
                  want_K, sect, Me, vec, cm, Kn, own, first, Kbi, Kib):
    """Internal forces (+ tangent) of one element group.  Returns (strain energy, sum of squares of
    element translational forces, same for moments, same for inertial forces) -- they give the
    residual's scale.  If ``sect`` has shape (ne, nq, 18) it receives [Gamma, K-K0, N, M, n, m]
    per Gauss point.  If ``Me`` has shape (ne, nen, nen) the translational inertia is added in the
    same pass (one sweep over the tangent): ``r += M vec`` and ``K += cm M`` (M = Me (x) 1_3),
    as :func:`mass_apply` does.  If ``own`` has shape (ne, nen), the nodal rotational-inertia
    blocks ``Kn`` (n, 3, 3) of :func:`rot_inertia` are added to the diagonal blocks of the local
    nodes a with ``own[e, a]`` (each node by one of its elements).  If ``Kbi`` has shape (ne, 12,
    6 m) the element's m interior nodes are condensed (:func:`condense`): their couplings with the
    two end nodes are set in ``Kbi`` (end rows) and ``Kib`` (interior rows), their own blocks
    ``Kii`` set in ``K`` (these blocks have one writer each), the rest added to ``K``, except that
    if ``first`` has shape (ne, nen, nen) the blocks with ``first[e, a, b]`` are set: they are the
    tangent's first writers there, so it needs no zeroing before the sweep (see ``System.begin``)."""
    ne, nen = conn.shape
    nq = N.shape[0]
    if nen > MAX_NODES or nq > MAX_NODES - 1:
        raise ValueError("beam_internal: elements of at most 4 nodes and 3 stiffness points")
    cond = Kbi.shape[0] == ne
    energy = 0.0
    ref_u = 0.0
    ref_r = 0.0
    ref_i = 0.0
    want_sect = sect.shape[0] == ne
    want_mass = Me.shape[0] == ne
    want_rot = own.shape[0] == ne
    set_first = first.shape[0] == ne
    # scratch arrays on the stack (see _stack_pointer), sized for the largest elements
    fi = carray(_stack_f8(12), (nen, 3))  # 3 MAX_NODES
    fe = carray(_stack_f8(24), (nen, 6))  # 6 MAX_NODES
    dphi = carray(_stack_f8(3), 3)
    Lam = carray(_stack_f8(9), (3, 3))
    eps = carray(_stack_f8(6), 6)
    S = carray(_stack_f8(6), 6)
    nsp = carray(_stack_f8(3), 3)
    msp = carray(_stack_f8(3), 3)
    PC = carray(_stack_f8(36), (6, 6))  # Pi C
    c = carray(_stack_f8(36), (6, 6))  # Pi C Pi^T, spatial stiffness (blocks c11 c12 / c21 c22)
    P = carray(_stack_f8(9), (3, 3))  # skew(phi')
    P[0, 0] = P[1, 1] = P[2, 2] = 0.0
    cP = carray(_stack_f8(18), (6, 3))  # [c11; c21] P
    Pc = carray(_stack_f8(18), (3, 6))  # P [c11 c12]
    PcP = carray(_stack_f8(9), (3, 3))  # P c11 P
    G = carray(_stack_f8(9), (3, 3))  # n (x) phi' - (n . phi') 1
    Sn = carray(_stack_f8(9), (3, 3))  # skew(n)
    Sm = carray(_stack_f8(9), (3, 3))  # skew(m)
    # per Gauss point g the four 6x6 matrices the node-pair blocks are combined from (see
    # _gauss_tangent), rows 4 g + (uu, ut, tu, tt), each row a 6x6 block by rows; the zero
    # quadrants of ut, tu and tt are never written.  Mc: their entries of an element's k live
    # components alone (k x k blocks by rows), where k < 6
    Mg = carray(_stack_f8(432), (4 * nq, 36))  # 4 (MAX_NODES - 1) 36
    Mc = carray(_stack_f8(432), (4 * nq, 36))
    if want_K:
        for g4 in range(4 * nq):
            for t in range(36):
                Mg[g4, t] = 0.0
    Bab = carray(_stack_f8(36), 36)  # one node-pair block of the element tangent
    live = carray(_stack_i8(6), 6)
    need = carray(_stack_i8(6), 6)
    k = 6
    for e in range(ne):
        for a in range(nen):
            for i in range(6):
                fe[a, i] = 0.0
        if want_K:
            # the element's live components: those free at one of its nodes at least (a plane
            # model's ux, uy, rz).  The other components' rows and columns are zero in all the
            # element's blocks (they are fixed at both nodes of each): its Gauss points' matrices
            # and node-pair blocks are formed for the live ones alone, from the entries of
            # c = Pi C Pi^T they need (``need``: theirs and the translational ones, of which the
            # rotational parts are made)
            k = 0
            for i in range(6):
                free = False
                for a in range(nen):
                    free |= not fixed[dof0[conn[e, a]] + i]
                need[i] = free or i < 3
                if free:
                    live[k] = i
                    k += 1
        for g in range(nq):
            dphi[0] = dphi[1] = dphi[2] = 0.0
            for a in range(nen):
                na = conn[e, a]
                d = dNds[e, g, a]
                dphi[0] += d * x[na, 0]
                dphi[1] += d * x[na, 1]
                dphi[2] += d * x[na, 2]
            _qmat(Qg[e, g, 0], Qg[e, g, 1], Qg[e, g, 2], Qg[e, g, 3], Lam)
            for i in range(3):  # Gamma = Lambda^T phi' - Lambda0^T X', K - K0
                eps[i] = Lam[0, i] * dphi[0] + Lam[1, i] * dphi[1] + Lam[2, i] * dphi[2] - Gamma0[e, g, i]
                eps[3 + i] = Kg[e, g, i] - K0[e, g, i]
            eps[2] -= 1.0
            w = wJ[e, g]
            for i in range(6):  # material N, M (eq. 12)
                acc = 0.0
                for j in range(6):
                    acc += C[e, i, j] * eps[j]
                S[i] = acc
                energy += 0.5 * w * eps[i] * acc
            for i in range(3):  # spatial n = Lambda N, m = Lambda M
                nsp[i] = Lam[i, 0] * S[0] + Lam[i, 1] * S[1] + Lam[i, 2] * S[2]
                msp[i] = Lam[i, 0] * S[3] + Lam[i, 1] * S[4] + Lam[i, 2] * S[5]
            if want_sect:
                for i in range(6):
                    sect[e, g, i] = eps[i]
                    sect[e, g, 6 + i] = S[i]
                for i in range(3):
                    sect[e, g, 12 + i] = nsp[i]
                    sect[e, g, 15 + i] = msp[i]
            nx0 = nsp[1] * dphi[2] - nsp[2] * dphi[1]  # n x phi'
            nx1 = nsp[2] * dphi[0] - nsp[0] * dphi[2]
            nx2 = nsp[0] * dphi[1] - nsp[1] * dphi[0]
            for a in range(nen):
                Na = N[g, a] * w
                dNa = dNds[e, g, a] * w
                fe[a, 0] += dNa * nsp[0]
                fe[a, 1] += dNa * nsp[1]
                fe[a, 2] += dNa * nsp[2]
                fe[a, 3] += dNa * msp[0] + Na * nx0
                fe[a, 4] += dNa * msp[1] + Na * nx1
                fe[a, 5] += dNa * msp[2] + Na * nx2
            if not want_K:
                continue
            if k == 6:
                _gauss_tangent(e, g, Lam, dphi, nsp, msp, C, PC, c, P, cP, Pc, PcP, G, Sn, Sm, Mg)
            else:
                _gauss_tangent_live(e, g, k, live, need, Lam, dphi, nsp, msp, C, PC, c, P, Sn, Sm, Mc)
        if want_mass:
            for a in range(nen):
                fi[a, 0] = fi[a, 1] = fi[a, 2] = 0.0
            for a in range(nen):
                for b in range(nen):
                    m = Me[e, a, b]
                    nb = conn[e, b]
                    fi[a, 0] += m * vec[nb, 0]
                    fi[a, 1] += m * vec[nb, 1]
                    fi[a, 2] += m * vec[nb, 2]
        for a in range(nen):
            da = dof0[conn[e, a]]
            for i in range(6):
                if i < 3:
                    ref_u += fe[a, i] * fe[a, i]
                else:
                    ref_r += fe[a, i] * fe[a, i]
                if not fixed[da + i]:
                    r[da + i] += fe[a, i]
            if want_mass:
                for i in range(3):
                    ref_i += fi[a, i] * fi[a, i]
                    if not fixed[da + i]:
                        r[da + i] += fi[a, i]
        if not want_K:
            continue
        # the node-pair blocks over the live components (9 entries of each block's 36 in a plane
        # model); the others' entries stay zero: the blocks the sweep sets are set whole, and the
        # blocks it adds to were set by their first writer in this sweep (or zeroed before it)
        any_fixed = False  # a live component fixed at one of the nodes (a support)
        for a in range(nen):
            da = dof0[conn[e, a]]
            for i in range(k):
                any_fixed |= fixed[da + live[i]]
        if k == 6:  # all six: the loops' bounds constants (unrolled)
            _pair_blocks(e, 6, True, live, Mg, Bab, any_fixed, cond, want_mass, want_rot, set_first, conn, dof0,
                         fixed, N, dNds, wJ, Me, cm, own, Kn, first, K, bw, Kbi, Kib)
        else:
            if k == 3:  # a plane model's (the loops unrolled)
                _pair_blocks(e, 3, False, live, Mc, Bab, any_fixed, cond, want_mass, want_rot, set_first, conn,
                             dof0, fixed, N, dNds, wJ, Me, cm, own, Kn, first, K, bw, Kbi, Kib)
            else:
                _pair_blocks(e, k, False, live, Mc, Bab, any_fixed, cond, want_mass, want_rot, set_first, conn,
                             dof0, fixed, N, dNds, wJ, Me, cm, own, Kn, first, K, bw, Kbi, Kib)
    return energy, ref_u, ref_r, ref_i


@njit(cache=True, inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _pair_blocks(e, k, full, live, Mg, Bab, any_fixed, cond, want_mass, want_rot, set_first, conn, dof0, fixed, N,
                 dNds, wJ, Me, cm, own, Kn, first, K, bw, Kbi, Kib):
    """The node-pair blocks of element e's tangent (:func:`beam_internal`), over its ``k`` live
    components ``live[:k]`` (``full``: all six, in order), each entry where it belongs: the band's
    block of the two nodes, or the couplings ``Kbi`` / ``Kib`` of a condensed element; set there by
    its first writer (then whole, the other components' entries zero), added by the others; rows
    and columns of fixed DOFs stay out of the matrix.  ``Mg``: the Gauss points' four matrices,
    entries ``k i + j`` of the live components i, j."""
    nen = conn.shape[1]
    nq = N.shape[0]
    kk = k * k
    for a in range(nen):
        da = dof0[conn[e, a]]
        Ia = da // 6
        a_in = cond and 0 < a < nen - 1
        for b in range(nen):
            db = dof0[conn[e, b]]
            b_in = cond and 0 < b < nen - 1
            for t in range(kk):
                Bab[t] = 0.0
            for g in range(nq):
                w = wJ[e, g]
                wNa = w * N[g, a]
                wdNa = w * dNds[e, g, a]
                Nb = N[g, b]
                dNb = dNds[e, g, b]
                f_uu = wdNa * dNb
                f_ut = wdNa * Nb
                f_tu = wNa * dNb
                f_tt = wNa * Nb
                g4 = 4 * g
                for t in range(kk):
                    Bab[t] += (f_uu * Mg[g4, t] + f_ut * Mg[g4 + 1, t] + f_tu * Mg[g4 + 2, t]
                               + f_tt * Mg[g4 + 3, t])
            if want_mass:
                m = cm * Me[e, a, b]
                for i in range(k):
                    if (i if full else live[i]) < 3:
                        Bab[(k + 1) * i] += m
            if want_rot and a == b and own[e, a]:
                na = conn[e, a]
                for i in range(k):
                    li = i if full else live[i]
                    if li >= 3:
                        for j in range(k):
                            lj = j if full else live[j]
                            if lj >= 3:
                                Bab[k * i + j] += Kn[na, li - 3, lj - 3]
            if any_fixed:
                for i in range(k):
                    li = i if full else live[i]
                    if fixed[da + li]:
                        for j in range(k):
                            Bab[k * i + j] = 0.0
                    if fixed[db + li]:
                        for j in range(k):
                            Bab[k * j + i] = 0.0
            if a_in != b_in:  # end-interior couplings (:func:`_coupling_place`, written out here)
                if b_in:
                    cb = 6 * (b - 1)
                    ra = 0 if a == 0 else 6
                    dst = Kbi[e]
                else:
                    ra = 6 * (a - 1)
                    cb = 0 if b == 0 else 6
                    dst = Kib[e]
                if not full:
                    for i in range(6):
                        for j in range(6):
                            dst[ra + i, cb + j] = 0.0
                for i in range(k):
                    li = i if full else live[i]
                    for j in range(k):
                        dst[ra + li, cb + (j if full else live[j])] = Bab[k * i + j]
                continue
            # the band's block K[Ia, cI], indexed whole (a view of it costs more than its 9 entries)
            cI = bw + db // 6 - Ia
            if a_in or (set_first and first[e, a, b]):  # Kii (one writer), or a first writer
                if not full:
                    for i in range(6):
                        for j in range(6):
                            K[Ia, cI, i, j] = 0.0
                for i in range(k):
                    li = i if full else live[i]
                    for j in range(k):
                        K[Ia, cI, li, j if full else live[j]] = Bab[k * i + j]
            else:
                for i in range(k):
                    li = i if full else live[i]
                    for j in range(k):
                        K[Ia, cI, li, j if full else live[j]] += Bab[k * i + j]


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _qexp_ws(a2):
    """(w, s, a, sin(a / 2)) for a rotation vector t of squared length a2 = a^2: its quaternion is
    (w, s t) = (cos(a / 2), sin(a / 2) / a t); below a2 = 1e-8 the series (a and sin(a / 2) then 0)."""
    if a2 < 1e-8:  # series to O(a^4), below 1e-16 relative here
        return 1.0 - a2 / 8.0 + a2 * a2 / 384.0, 0.5 - a2 / 48.0, 0.0, 0.0
    a = np.sqrt(a2)
    sh = np.sin(0.5 * a)
    return np.cos(0.5 * a), sh / a, a, sh


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _qexp_t(t0, t1, t2):
    """Quaternion (w, x, y, z) of the rotation vector (t0, t1, t2), as a tuple (no allocation)."""
    w, s, _, _ = _qexp_ws(t0 * t0 + t1 * t1 + t2 * t2)
    return w, s * t0, s * t1, s * t2


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _qmul_into(aw, ax, ay, az, q):
    """q <- normalise((aw, ax, ay, az) * q)."""
    q[0], q[1], q[2], q[3] = _qmul(aw, ax, ay, az, q[0], q[1], q[2], q[3])


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    """normalise((aw, ax, ay, az) * (bw, bx, by, bz)) as a tuple (see :func:`_qmat`)."""
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    n = 1.0 / np.sqrt(w * w + x * x + y * y + z * z)
    return w * n, x * n, y * n, z * n


@njit(cache=True, nogil=True)
def update_gauss(conn, N, dNds, Qg, Kg, dx):
    """Seed eq. (21) in incremental form: interpolate the nodal spatial rotation increments
    ``dx[:, 3:6]`` (dx the nodal increments, n x 6) to the Gauss points and update their rotation
    and curvature."""
    ne, nen = conn.shape
    nq = N.shape[0]
    th = carray(_stack_f8(3), 3)
    ths = carray(_stack_f8(3), 3)
    v = carray(_stack_f8(3), 3)
    R = carray(_stack_f8(9), (3, 3))
    for e in range(ne):
        for g in range(nq):
            th[0] = th[1] = th[2] = 0.0
            ths[0] = ths[1] = ths[2] = 0.0
            for a in range(nen):
                na = conn[e, a]
                for k in range(3):
                    th[k] += N[g, a] * dx[na, 3 + k]
                    ths[k] += dNds[e, g, a] * dx[na, 3 + k]
            # the rotation's quaternion and dexp's coefficients share its angle and sin(angle / 2)
            a2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
            w, s, an, sh = _qexp_ws(a2)
            Qg[e, g, 0], Qg[e, g, 1], Qg[e, g, 2], Qg[e, g, 3] = _qmul(w, s * th[0], s * th[1], s * th[2],
                                                                     Qg[e, g, 0], Qg[e, g, 1], Qg[e, g, 2],
                                                                     Qg[e, g, 3])
            # K += Lambda^T dexp(th) th',  dexp = 1 + b skew(th) + c skew(th)^2
            if a2 < 1e-8:
                b = 0.5 - a2 / 24.0
                cc = 1.0 / 6.0 - a2 / 120.0
            else:
                b = 2.0 * sh * sh / a2
                cc = (an - np.sin(an)) / (a2 * an)
            c0 = th[1] * ths[2] - th[2] * ths[1]  # th x th'
            c1 = th[2] * ths[0] - th[0] * ths[2]
            c2 = th[0] * ths[1] - th[1] * ths[0]
            d0 = th[1] * c2 - th[2] * c1  # th x (th x th')
            d1 = th[2] * c0 - th[0] * c2
            d2 = th[0] * c1 - th[1] * c0
            v[0] = ths[0] + b * c0 + cc * d0
            v[1] = ths[1] + b * c1 + cc * d1
            v[2] = ths[2] + b * c2 + cc * d2
            _qmat(Qg[e, g, 0], Qg[e, g, 1], Qg[e, g, 2], Qg[e, g, 3], R)
            for k in range(3):
                Kg[e, g, k] += R[0, k] * v[0] + R[1, k] * v[1] + R[2, k] * v[2]


@njit(cache=True, nogil=True)
def update_nodes(x, q, dx):
    """Nodal update: ``x += du``, ``q <- exp(dtheta) q`` (multiplicative, seed 'configuración
    ajustada')."""
    for i in range(x.shape[0]):
        for k in range(3):
            x[i, k] += dx[i, k]
        w, a, b, c = _qexp_t(dx[i, 3], dx[i, 4], dx[i, 5])
        q[i, 0], q[i, 1], q[i, 2], q[i, 3] = _qmul(w, a, b, c, q[i, 0], q[i, 1], q[i, 2], q[i, 3])


@njit(cache=True, nogil=True)
def newmark_kinematics(x, q, x0, q0, v0, a0, W0, A0, h, beta, gamma, v, a, W, A, th, D):
    """Newmark on SO(3) (Simo & Vu-Quoc 1988) for the current iterate (x, q): accelerations and
    velocities from the translation and the material step rotation, per node; ``th`` receives the
    spatial step rotation and ``D = R0^T T(th)`` (see :func:`rotation_step`)."""
    Th = np.empty_like(th)
    rotation_step(q, q0, th, Th, D)
    cb = 1.0 / (beta * h * h)
    c2 = 0.5 - beta
    for i in range(x.shape[0]):
        for k in range(3):
            ak = (x[i, k] - x0[i, k] - h * v0[i, k] - h * h * c2 * a0[i, k]) * cb
            a[i, k] = ak
            v[i, k] = v0[i, k] + h * ((1.0 - gamma) * a0[i, k] + gamma * ak)
            Ak = (Th[i, k] - h * W0[i, k] - h * h * c2 * A0[i, k]) * cb
            A[i, k] = Ak
            W[i, k] = W0[i, k] + h * ((1.0 - gamma) * A0[i, k] + gamma * Ak)


@njit(cache=True, nogil=True)
def rotation_step(q1, q0, th, Th, D):
    """Per node: spatial step rotation ``th = log(q1 q0^-1)``, its material form ``Th = R0^T th`` and
    ``D = R0^T T(th)`` (seed eq. 19), the derivative of Th with respect to a spatial iterative
    rotation of q1."""
    R0 = carray(_stack_f8(9), (3, 3))
    for i in range(q0.shape[0]):
        w = q1[i, 0] * q0[i, 0] + q1[i, 1] * q0[i, 1] + q1[i, 2] * q0[i, 2] + q1[i, 3] * q0[i, 3]
        vx = -q1[i, 0] * q0[i, 1] + q1[i, 1] * q0[i, 0] - q1[i, 2] * q0[i, 3] + q1[i, 3] * q0[i, 2]
        vy = -q1[i, 0] * q0[i, 2] + q1[i, 1] * q0[i, 3] + q1[i, 2] * q0[i, 0] - q1[i, 3] * q0[i, 1]
        vz = -q1[i, 0] * q0[i, 3] - q1[i, 1] * q0[i, 2] + q1[i, 2] * q0[i, 1] + q1[i, 3] * q0[i, 0]
        if w < 0.0:
            w, vx, vy, vz = -w, -vx, -vy, -vz
        sn = np.sqrt(vx * vx + vy * vy + vz * vz)
        if sn < 1e-8:
            f = 2.0 / w * (1.0 - sn * sn / (3.0 * w * w))
        else:
            f = 2.0 * np.arctan2(sn, w) / sn
        t0, t1, t2 = f * vx, f * vy, f * vz
        th[i, 0], th[i, 1], th[i, 2] = t0, t1, t2
        a2 = t0 * t0 + t1 * t1 + t2 * t2
        if a2 < 1e-8:
            cdiag = 1.0 - a2 / 12.0
            dd = 1.0 / 12.0 + a2 / 720.0
        else:
            an = np.sqrt(a2)
            cdiag = 0.5 * an / np.tan(0.5 * an)
            dd = (1.0 - cdiag) / a2
        # T = c 1 + d th th^T - skew(th)/2
        T00 = cdiag + dd * t0 * t0
        T11 = cdiag + dd * t1 * t1
        T22 = cdiag + dd * t2 * t2
        T01 = dd * t0 * t1 + 0.5 * t2
        T10 = dd * t0 * t1 - 0.5 * t2
        T02 = dd * t0 * t2 - 0.5 * t1
        T20 = dd * t0 * t2 + 0.5 * t1
        T12 = dd * t1 * t2 + 0.5 * t0
        T21 = dd * t1 * t2 - 0.5 * t0
        _qmat(q0[i, 0], q0[i, 1], q0[i, 2], q0[i, 3], R0)
        for k in range(3):
            r0, r1, r2 = R0[0, k], R0[1, k], R0[2, k]  # row k of R0^T
            Th[i, k] = r0 * t0 + r1 * t1 + r2 * t2
            D[i, k, 0] = r0 * T00 + r1 * T10 + r2 * T20
            D[i, k, 1] = r0 * T01 + r1 * T11 + r2 * T21
            D[i, k, 2] = r0 * T02 + r1 * T12 + r2 * T22


@njit(cache=True, nogil=True)
def mass_apply(conn, Me, vec, coef, dof0, fixed, r, K, bw, want_K, Kbi, Kib):
    """Translational consistent mass: ``r += M vec`` and ``K += coef M`` (M = Me (x) 1_3); ``Kbi``,
    ``Kib`` as in :func:`beam_internal`.  Returns the sum of squares of the element inertial forces
    (their scale)."""
    ne, nen = conn.shape
    cond = Kbi.shape[0] == ne
    ref = 0.0
    for e in range(ne):
        for a in range(nen):
            da = dof0[conn[e, a]]
            f0 = 0.0
            f1 = 0.0
            f2 = 0.0
            for b in range(nen):
                mab = Me[e, a, b]
                db = dof0[conn[e, b]]
                nb = conn[e, b]
                f0 += mab * vec[nb, 0]
                f1 += mab * vec[nb, 1]
                f2 += mab * vec[nb, 2]
                if want_K:
                    for i in range(3):
                        if cond and _coupling(a, b, nen):
                            if not (fixed[da + i] or fixed[db + i]):
                                _add_coupling(Kbi, Kib, e, nen, a, b, i, i, coef * mab)
                        else:
                            _add(K, bw, fixed, da + i, db + i, coef * mab)
            ref += f0 * f0 + f1 * f1 + f2 * f2
            if not fixed[da]:
                r[da] += f0
            if not fixed[da + 1]:
                r[da + 1] += f1
            if not fixed[da + 2]:
                r[da + 2] += f2
    return ref


@njit(cache=True, nogil=True)
def rot_inertia(q, W, A, J, D, ca, cv, mu, dof0, fixed, r, K, bw, want_K, Kn, add_blocks):
    """Nodal rotational inertia (seed eqs. 10, 14, 18) plus angular damping ``mu``.

    Moment ``m = R (J A + W x J W) + mu R J W`` with R the node's rotation from the reference, W, A
    its material angular velocity and acceleration and J its inertia in reference axes.  The
    integrator gives ``dA = ca D dtheta`` and ``dW = cv D dtheta`` for a spatial iterative rotation
    ``dtheta`` (Newmark: D = R_n^T T(theta), ca = 1/(beta h^2), cv = gamma/(beta h)); the tangent is
    ``-skew(m) + R [ca J + cv (skew(W) J - skew(J W)) + mu cv J] D``.  Returns the sum of squares of
    the inertial moments (their scale for the convergence test).

    ``Kn`` (n, 3, 3) receives the nodes' tangent blocks; if ``add_blocks``, a second, short loop
    adds them to ``K``.  Else the element sweep that runs next adds them (:func:`beam_internal`
    with ``Kn`` and ``own``), as it writes the node's diagonal block anyway: this loop's scattered
    read-modify-writes of ``K``, one block row (864 bytes) apart, cost more than the rest of the
    kernel on large meshes (docs/performance.md).
    """
    n = q.shape[0]
    R = carray(_stack_f8(9), (3, 3))
    JW = carray(_stack_f8(3), 3)
    mm = carray(_stack_f8(3), 3)
    msp = carray(_stack_f8(3), 3)
    Mt = carray(_stack_f8(9), (3, 3))
    RM = carray(_stack_f8(9), (3, 3))
    ref = 0.0
    for i in range(n):
        _qmat(q[i, 0], q[i, 1], q[i, 2], q[i, 3], R)
        w0, w1, w2 = W[i, 0], W[i, 1], W[i, 2]
        for k in range(3):
            JW[k] = J[i, k, 0] * w0 + J[i, k, 1] * w1 + J[i, k, 2] * w2
        for k in range(3):  # J A + mu J W
            mm[k] = J[i, k, 0] * A[i, 0] + J[i, k, 1] * A[i, 1] + J[i, k, 2] * A[i, 2] + mu * JW[k]
        mm[0] += w1 * JW[2] - w2 * JW[1]  # + W x J W
        mm[1] += w2 * JW[0] - w0 * JW[2]
        mm[2] += w0 * JW[1] - w1 * JW[0]
        for k in range(3):
            msp[k] = R[k, 0] * mm[0] + R[k, 1] * mm[1] + R[k, 2] * mm[2]
            ref += msp[k] * msp[k]
        d = dof0[i] + 3
        for k in range(3):
            if not fixed[d + k]:
                r[d + k] += msp[k]
        if want_K:
            # Mt = ca J + cv (skew(W) J - skew(J W)) + mu cv J
            for k in range(3):
                for l in range(3):
                    Mt[k, l] = (ca + mu * cv) * J[i, k, l]
            for l in range(3):
                Mt[0, l] += cv * (-w2 * J[i, 1, l] + w1 * J[i, 2, l])
                Mt[1, l] += cv * (w2 * J[i, 0, l] - w0 * J[i, 2, l])
                Mt[2, l] += cv * (-w1 * J[i, 0, l] + w0 * J[i, 1, l])
            Mt[0, 1] -= cv * -JW[2]
            Mt[0, 2] -= cv * JW[1]
            Mt[1, 0] -= cv * JW[2]
            Mt[1, 2] -= cv * -JW[0]
            Mt[2, 0] -= cv * -JW[1]
            Mt[2, 1] -= cv * JW[0]
            for k in range(3):
                for l in range(3):
                    RM[k, l] = R[k, 0] * Mt[0, l] + R[k, 1] * Mt[1, l] + R[k, 2] * Mt[2, l]
            for k in range(3):
                for l in range(3):
                    v = RM[k, 0] * D[i, 0, l] + RM[k, 1] * D[i, 1, l] + RM[k, 2] * D[i, 2, l]
                    Mt[k, l] = v
            Mt[0, 1] -= -msp[2]
            Mt[0, 2] -= msp[1]
            Mt[1, 0] -= msp[2]
            Mt[1, 2] -= -msp[0]
            Mt[2, 0] -= -msp[1]
            Mt[2, 1] -= msp[0]
            for k in range(3):
                for l in range(3):
                    Kn[i, k, l] = Mt[k, l]
    if want_K and add_blocks:
        for i in range(n):
            d = dof0[i] + 3
            blk = K[dof0[i] // 6, bw]
            for k in range(3):
                if not fixed[d + k]:
                    for l in range(3):
                        if not fixed[d + l]:
                            blk[3 + k, 3 + l] += Kn[i, k, l]
    return ref


@njit(cache=True, nogil=True)
def nodal_outputs(q, Q0, W, A, J, x, p, q_abs, omega, alpha):
    """The stored nodal rotation fields and the rotational parts of the energy and momentum, in
    one sweep over the nodes: ``q_abs = q * Q0`` (the section frames, normalised), spatial angular velocity
    ``omega = R W`` and acceleration ``alpha = R A`` (R the rotation from the reference, W, A
    material), and returns ``sum W . J W`` (twice the rotational kinetic energy) and the angular
    momentum about the origin ``sum R J W + x x p`` (``p`` the nodal linear momenta, J the nodal
    rotational inertia in reference axes) as (e, hx, hy, hz)."""
    R = carray(_stack_f8(9), (3, 3))
    e = 0.0
    hx = 0.0
    hy = 0.0
    hz = 0.0
    for i in range(q.shape[0]):
        for k in range(4):
            q_abs[i, k] = Q0[i, k]
        q_abs[i, 0], q_abs[i, 1], q_abs[i, 2], q_abs[i, 3] = _qmul(q[i, 0], q[i, 1], q[i, 2], q[i, 3], q_abs[i, 0],
                                                               q_abs[i, 1], q_abs[i, 2], q_abs[i, 3])  # q * Q0
        _qmat(q[i, 0], q[i, 1], q[i, 2], q[i, 3], R)
        w0, w1, w2 = W[i, 0], W[i, 1], W[i, 2]
        a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
        j0 = J[i, 0, 0] * w0 + J[i, 0, 1] * w1 + J[i, 0, 2] * w2
        j1 = J[i, 1, 0] * w0 + J[i, 1, 1] * w1 + J[i, 1, 2] * w2
        j2 = J[i, 2, 0] * w0 + J[i, 2, 1] * w1 + J[i, 2, 2] * w2
        e += w0 * j0 + w1 * j1 + w2 * j2
        for k in range(3):
            omega[i, k] = R[k, 0] * w0 + R[k, 1] * w1 + R[k, 2] * w2
            alpha[i, k] = R[k, 0] * a0 + R[k, 1] * a1 + R[k, 2] * a2
        hx += R[0, 0] * j0 + R[0, 1] * j1 + R[0, 2] * j2 + x[i, 1] * p[i, 2] - x[i, 2] * p[i, 1]
        hy += R[1, 0] * j0 + R[1, 1] * j1 + R[1, 2] * j2 + x[i, 2] * p[i, 0] - x[i, 0] * p[i, 2]
        hz += R[2, 0] * j0 + R[2, 1] * j1 + R[2, 2] * j2 + x[i, 0] * p[i, 1] - x[i, 1] * p[i, 0]
    return e, hx, hy, hz


@njit(cache=True, nogil=True)
def follower_loads(nodes, F, s, q, dof0, fixed, r, K, bw, want_K):
    """Follower point loads ``s R F0`` at the nodes (``F`` (k, 6): force and moment in the section
    frame, turning with it; R the node's rotation): subtracted from the residual ``r``, and, if
    ``want_K``, their load stiffness ``d(-R F0)/dtheta = +skew(R F0)`` (eq. 24: rows of the forces
    and of the moments, columns rx..rz) added to ``K``.  Returns the sums of squares of the forces
    and of the moments (their scale for the convergence test)."""
    R = carray(_stack_f8(9), (3, 3))
    f = carray(_stack_f8(3), 3)
    su = 0.0
    sr = 0.0
    for k in range(nodes.shape[0]):
        nd = nodes[k]
        _qmat(q[nd, 0], q[nd, 1], q[nd, 2], q[nd, 3], R)
        d = dof0[nodes[k]]
        for h in range(2):  # the force, then the moment
            for i in range(3):
                f[i] = s * (R[i, 0] * F[k, 3 * h] + R[i, 1] * F[k, 3 * h + 1] + R[i, 2] * F[k, 3 * h + 2])
            sq = f[0] * f[0] + f[1] * f[1] + f[2] * f[2]
            if h == 0:
                su += sq
            else:
                sr += sq
            row = d + 3 * h
            for i in range(3):
                if not fixed[row + i]:
                    r[row + i] -= f[i]
            if want_K:
                _add(K, bw, fixed, row, d + 4, -f[2])
                _add(K, bw, fixed, row, d + 5, f[1])
                _add(K, bw, fixed, row + 1, d + 3, f[2])
                _add(K, bw, fixed, row + 1, d + 5, -f[0])
                _add(K, bw, fixed, row + 2, d + 3, -f[1])
                _add(K, bw, fixed, row + 2, d + 4, f[0])
    return su, sr


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _times_b6(A, B, S):
    """S <- A B for A (12, 6), B (6, 16): the condensation's product for one interior node, each
    entry a sum of 6 kept in a register, the loop bounds constants.  With it the condensation
    takes 0.47 us per quadratic element, with BLAS's dgemm 0.52 (0.58 and 0.63 at 100,000
    elements); summing into ``S`` instead took 0.65 (its stores may alias ``B``'s loads)."""
    for i in range(12):
        for c in range(16):
            acc = 0.0
            for k in range(6):
                acc += A[i, k] * B[k, c]
            S[i, c] = acc


@njit(cache=True, nogil=True)
def condense(conn, dof0, K, bw, Kbi, Kib, r, X, z, rhs):
    """Static condensation of the interior nodes of one element group, before the band solve of the
    end nodes' DOFs.  Per element, with b its two end nodes and i its m interior nodes (which belong
    to no other element, and which are numbered consecutively after all end nodes, so that ``Kii``
    lies in ``K``): ``Kii [X | z] = [Kib | -r_i]`` is solved by LU with partial pivoting, then
    ``Kbb -= Kbi X`` in ``K`` and ``rhs_b -= Kbi z`` (``rhs`` is -r of the end nodes' DOFs).
    :func:`expand` recovers the interior increments ``z - X dx_b``.  ``X`` may be ``Kib`` itself
    (an element's ``Kib`` is read before its ``X`` is written).
    Returns 0, or e + 1 if ``Kii`` of element e is singular."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    A = np.zeros((m6, m6))
    # [Kib | -r_i] and three zero columns: rows of 16, so that the row operations below run on whole
    # SIMD vectors (the zeros stay zero)
    B = np.zeros((m6, 16))
    S = np.zeros((12, 16))
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        I0 = d0 // 6
        for ia in range(nen - 2):  # the interior nodes' blocks
            for ja in range(nen - 2):
                blk = K[I0 + ia, bw + ja - ia]
                for i in range(6):
                    for j in range(6):
                        A[6 * ia + i, 6 * ja + j] = blk[i, j]
        for ii in range(m6):
            for c in range(12):
                B[ii, c] = Kib[e, ii, c]
            B[ii, 12] = -r[d0 + ii]
        for k in range(m6):  # LU with partial pivoting, applied to B as it goes
            p = k
            big = abs(A[k, k])
            for ii in range(k + 1, m6):
                if abs(A[ii, k]) > big:
                    big = abs(A[ii, k])
                    p = ii
            if big == 0.0:
                return e + 1
            if p != k:
                for jj in range(m6):
                    t = A[k, jj]
                    A[k, jj] = A[p, jj]
                    A[p, jj] = t
                for c in range(16):
                    t = B[k, c]
                    B[k, c] = B[p, c]
                    B[p, c] = t
            inv = 1.0 / A[k, k]
            for ii in range(k + 1, m6):
                f = A[ii, k] * inv
                for jj in range(k + 1, m6):
                    A[ii, jj] -= f * A[k, jj]
                for c in range(16):
                    B[ii, c] -= f * B[k, c]
        for k in range(m6 - 1, -1, -1):  # back substitution, by rows of B
            for jj in range(k + 1, m6):
                f = A[k, jj]
                for c in range(16):
                    B[k, c] -= f * B[jj, c]
            inv = 1.0 / A[k, k]
            for c in range(16):
                B[k, c] *= inv
        for ii in range(m6):
            for c in range(12):
                X[e, ii, c] = B[ii, c]
            z[e, ii] = B[ii, 12]
        if m6 == 6:  # [Kbi X | Kbi z | 0]
            _times_b6(Kbi[e], B, S)
        else:
            np.dot(Kbi[e], B, S)  # (BLAS dgemm)
        for aa in range(2):  # Kbb -= Kbi X (rows of fixed DOFs: Kbi is zero there), rhs_b -= Kbi z
            da = dof0[conn[e, aa * (nen - 1)]]
            Ia = da // 6
            for bb in range(2):
                blk = K[Ia, bw + dof0[conn[e, bb * (nen - 1)]] // 6 - Ia]
                for i in range(6):
                    for j in range(6):
                        blk[i, j] -= S[6 * aa + i, 6 * bb + j]
            for i in range(6):
                rhs[da + i] -= S[6 * aa + i, 12]
    return 0


@njit(cache=True, nogil=True)
def expand(conn, dof0, X, z, dx):
    """Increments of the condensed interior DOFs from the end nodes': ``dx_i = z - X dx_b``."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        for k in range(m6):
            acc = z[e, k]
            for bb in range(2):
                db = dof0[conn[e, bb * (nen - 1)]]
                for j in range(6):
                    acc -= X[e, k, 6 * bb + j] * dx[db + j]
            dx[d0 + k] = acc


@njit(cache=True, inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _dot6(row, o, x0, x1, x2, x3, x4, x5):
    """``sum_s row[o + s] x_s`` from 0, in order (the plain loop's sum)."""
    acc = 0.0
    acc += row[o] * x0
    acc += row[o + 1] * x1
    acc += row[o + 2] * x2
    acc += row[o + 3] * x3
    acc += row[o + 4] * x4
    acc += row[o + 5] * x5
    return acc


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _condense_columns_6(conn, dof0, Kbi, Kii_inv, B):
    """:func:`condense_columns` for one column and one interior node: the plain loops' operations
    in their order (so the same result bit for bit), the element's values in registers."""
    ne, nen = conn.shape
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        Ke = Kii_inv[e]
        w0, w1, w2, w3, w4, w5 = B[d0, 0], B[d0 + 1, 0], B[d0 + 2, 0], B[d0 + 3, 0], B[d0 + 4, 0], B[d0 + 5, 0]
        z0 = _dot6(Ke[0], 0, w0, w1, w2, w3, w4, w5)
        z1 = _dot6(Ke[1], 0, w0, w1, w2, w3, w4, w5)
        z2 = _dot6(Ke[2], 0, w0, w1, w2, w3, w4, w5)
        z3 = _dot6(Ke[3], 0, w0, w1, w2, w3, w4, w5)
        z4 = _dot6(Ke[4], 0, w0, w1, w2, w3, w4, w5)
        z5 = _dot6(Ke[5], 0, w0, w1, w2, w3, w4, w5)
        B[d0, 0], B[d0 + 1, 0], B[d0 + 2, 0], B[d0 + 3, 0], B[d0 + 4, 0], B[d0 + 5, 0] = z0, z1, z2, z3, z4, z5
        Kb = Kbi[e]
        for aa in range(2):
            da = dof0[conn[e, aa * (nen - 1)]]
            for i in range(6):
                B[da + i, 0] -= _dot6(Kb[6 * aa + i], 0, z0, z1, z2, z3, z4, z5)


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _expand_columns_6(conn, dof0, X, B):
    """:func:`expand_columns` for one column and one interior node, bit for bit its plain loops
    (the two end nodes' terms subtracted in turn), the end nodes' values in registers."""
    ne, nen = conn.shape
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        da = dof0[conn[e, 0]]
        db = dof0[conn[e, nen - 1]]
        Xe = X[e]
        a0, a1, a2, a3, a4, a5 = B[da, 0], B[da + 1, 0], B[da + 2, 0], B[da + 3, 0], B[da + 4, 0], B[da + 5, 0]
        b0, b1, b2, b3, b4, b5 = B[db, 0], B[db + 1, 0], B[db + 2, 0], B[db + 3, 0], B[db + 4, 0], B[db + 5, 0]
        for i in range(6):
            Xi = Xe[i]
            B[d0 + i, 0] = (B[d0 + i, 0] - _dot6(Xi, 0, a0, a1, a2, a3, a4, a5)) - _dot6(Xi, 6, b0, b1, b2, b3, b4, b5)


@njit(cache=True, nogil=True)
def condense_columns(conn, dof0, Kbi, Kii_inv, B):
    """The condensation of right-hand sides ``B`` (ndof, k) in the system's ordering for a kept
    factorisation (:class:`gebeam.linalg.Factorization`): per element, ``B_i <- Kii^-1 B_i`` and
    ``B_b -= Kbi B_i`` (``Kii_inv`` the interior blocks' inverses); :func:`expand_columns`
    finishes the interior solution after the band solve."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    nc = B.shape[1]
    z = np.empty((m6, nc))
    if nc == 1 and m6 == 6:  # one column, one interior node (quadratic elements): all in registers
        _condense_columns_6(conn, dof0, Kbi, Kii_inv, B)
        return
    if nc == 1:  # one column: the sums in registers
        for e in range(ne):
            d0 = dof0[conn[e, 1]]
            Ke = Kii_inv[e]
            for i in range(m6):
                acc = 0.0
                for j in range(m6):
                    acc += Ke[i, j] * B[d0 + j, 0]
                z[i, 0] = acc
            for i in range(m6):
                B[d0 + i, 0] = z[i, 0]
            Kb = Kbi[e]
            for aa in range(2):
                da = dof0[conn[e, aa * (nen - 1)]]
                for i in range(6):
                    acc = 0.0
                    for j in range(m6):
                        acc += Kb[6 * aa + i, j] * z[j, 0]
                    B[da + i, 0] -= acc
        return
    for e in range(ne):  # the columns innermost: contiguous rows of B, one read of the element's blocks
        d0 = dof0[conn[e, 1]]
        Ke = Kii_inv[e]
        for i in range(m6):
            for c in range(nc):
                z[i, c] = 0.0
            for j in range(m6):
                f = Ke[i, j]
                for c in range(nc):
                    z[i, c] += f * B[d0 + j, c]
        for i in range(m6):
            for c in range(nc):
                B[d0 + i, c] = z[i, c]
        Kb = Kbi[e]
        for aa in range(2):
            da = dof0[conn[e, aa * (nen - 1)]]
            for i in range(6):
                for j in range(m6):
                    f = Kb[6 * aa + i, j]
                    for c in range(nc):
                        B[da + i, c] -= f * z[j, c]


@njit(cache=True, nogil=True)
def expand_columns(conn, dof0, X, B):
    """After the band solve of :func:`condense_columns`' right-hand sides: the interior solution
    ``x_i = Kii^-1 b_i - X x_b`` (``X = Kii^-1 Kib``), in place in ``B``."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    nc = B.shape[1]
    if nc == 1 and m6 == 6:
        _expand_columns_6(conn, dof0, X, B)
        return
    if nc == 1:
        for e in range(ne):
            d0 = dof0[conn[e, 1]]
            Xe = X[e]
            for bb in range(2):
                db = dof0[conn[e, bb * (nen - 1)]]
                for i in range(m6):
                    acc = 0.0
                    for j in range(6):
                        acc += Xe[i, 6 * bb + j] * B[db + j, 0]
                    B[d0 + i, 0] -= acc
        return
    for e in range(ne):  # the columns innermost, as in condense_columns
        d0 = dof0[conn[e, 1]]
        Xe = X[e]
        for bb in range(2):
            db = dof0[conn[e, bb * (nen - 1)]]
            for i in range(m6):
                for j in range(6):
                    f = Xe[i, 6 * bb + j]
                    for c in range(nc):
                        B[d0 + i, c] -= f * B[db + j, c]


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _condense_cholesky_6(conn, dof0, X, L, B):
    """:func:`condense_cholesky` for one interior node (quadratic elements) and one column, the
    element's 12 sums and its 6 unknowns in registers (the same operations in the same order)."""
    ne, nen = conn.shape
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        da = dof0[conn[e, 0]]
        db = dof0[conn[e, nen - 1]]
        Xe = X[e]
        Le = L[e]
        w0, w1, w2, w3, w4, w5 = B[d0, 0], B[d0 + 1, 0], B[d0 + 2, 0], B[d0 + 3, 0], B[d0 + 4, 0], B[d0 + 5, 0]
        for i in range(12):  # (X^T w)_i = sum_j X[j, i] w_j, j in order
            acc = Xe[0, i] * w0
            acc += Xe[1, i] * w1
            acc += Xe[2, i] * w2
            acc += Xe[3, i] * w3
            acc += Xe[4, i] * w4
            acc += Xe[5, i] * w5
            if i < 6:
                B[da + i, 0] -= acc
            else:
                B[db + i - 6, 0] -= acc
        z0 = w0 * Le[0, 0]
        z1 = (w1 - Le[1, 0] * z0) * Le[1, 1]
        z2 = ((w2 - Le[2, 0] * z0) - Le[2, 1] * z1) * Le[2, 2]
        z3 = (((w3 - Le[3, 0] * z0) - Le[3, 1] * z1) - Le[3, 2] * z2) * Le[3, 3]
        z4 = ((((w4 - Le[4, 0] * z0) - Le[4, 1] * z1) - Le[4, 2] * z2) - Le[4, 3] * z3) * Le[4, 4]
        z5 = (((((w5 - Le[5, 0] * z0) - Le[5, 1] * z1) - Le[5, 2] * z2) - Le[5, 3] * z3) - Le[5, 4] * z4) * Le[5, 5]
        B[d0, 0], B[d0 + 1, 0], B[d0 + 2, 0], B[d0 + 3, 0], B[d0 + 4, 0], B[d0 + 5, 0] = z0, z1, z2, z3, z4, z5


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _expand_cholesky_6(conn, dof0, X, L, B):
    """:func:`expand_cholesky` for one interior node and one column, in registers."""
    ne, nen = conn.shape
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        da = dof0[conn[e, 0]]
        db = dof0[conn[e, nen - 1]]
        Xe = X[e]
        Le = L[e]
        y0, y1, y2, y3, y4, y5 = B[d0, 0], B[d0 + 1, 0], B[d0 + 2, 0], B[d0 + 3, 0], B[d0 + 4, 0], B[d0 + 5, 0]
        z5 = y5 * Le[5, 5]
        z4 = (y4 - Le[5, 4] * z5) * Le[4, 4]
        z3 = ((y3 - Le[4, 3] * z4) - Le[5, 3] * z5) * Le[3, 3]
        z2 = (((y2 - Le[3, 2] * z3) - Le[4, 2] * z4) - Le[5, 2] * z5) * Le[2, 2]
        z1 = ((((y1 - Le[2, 1] * z2) - Le[3, 1] * z3) - Le[4, 1] * z4) - Le[5, 1] * z5) * Le[1, 1]
        z0 = (((((y0 - Le[1, 0] * z1) - Le[2, 0] * z2) - Le[3, 0] * z3) - Le[4, 0] * z4) - Le[5, 0] * z5) * Le[0, 0]
        a0, a1, a2, a3, a4, a5 = B[da, 0], B[da + 1, 0], B[da + 2, 0], B[da + 3, 0], B[da + 4, 0], B[da + 5, 0]
        b0, b1, b2, b3, b4, b5 = B[db, 0], B[db + 1, 0], B[db + 2, 0], B[db + 3, 0], B[db + 4, 0], B[db + 5, 0]
        B[d0, 0] = z0 - _dot12(Xe[0], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        B[d0 + 1, 0] = z1 - _dot12(Xe[1], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        B[d0 + 2, 0] = z2 - _dot12(Xe[2], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        B[d0 + 3, 0] = z3 - _dot12(Xe[3], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        B[d0 + 4, 0] = z4 - _dot12(Xe[4], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        B[d0 + 5, 0] = z5 - _dot12(Xe[5], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)


@njit(cache=True, nogil=True)
def condense_cholesky(conn, dof0, X, L, B):
    """The condensed part of ``F^-1`` for a symmetric positive definite matrix ``A = F F^T``
    (:class:`gebeam.linalg.CholeskyFactor`): with ``X = Kii^-1 Kib`` and ``Kii = L L^T``, ``F =
    [[F_s, X^T L], [0, L]]`` (F_s the band's factor), so ``F^-1 b`` is ``b_b -= X^T b_i`` (which is
    ``Kbi Kii^-1 b_i``) and ``b_i <- L^-1 b_i`` per element, before the band's forward pass.  ``L``
    holds the reciprocals of its diagonal (blockband.cholesky_blocks); B (ndof, nc)."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    nc = B.shape[1]
    if nc == 1 and m6 == 6:
        _condense_cholesky_6(conn, dof0, X, L, B)
        return
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        Xe = X[e]
        Le = L[e]
        for c in range(nc):
            for aa in range(2):
                da = dof0[conn[e, aa * (nen - 1)]]
                for i in range(6):
                    acc = 0.0
                    for j in range(m6):
                        acc += Xe[j, 6 * aa + i] * B[d0 + j, c]
                    B[da + i, c] -= acc
            for r in range(m6):
                acc = B[d0 + r, c]
                for s in range(r):
                    acc -= Le[r, s] * B[d0 + s, c]
                B[d0 + r, c] = acc * Le[r, r]


@njit(cache=True, nogil=True)
def expand_cholesky(conn, dof0, X, L, B):
    """The condensed part of ``F^-T`` (see :func:`condense_cholesky`), after the band's back pass:
    ``x_i = L^-T y_i - X x_b`` per element, in place in B (ndof, nc): the transpose of
    :func:`condense_cholesky`'s operations."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    nc = B.shape[1]
    if nc == 1 and m6 == 6:
        _expand_cholesky_6(conn, dof0, X, L, B)
        return
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        Xe = X[e]
        Le = L[e]
        for c in range(nc):
            for r in range(m6 - 1, -1, -1):
                acc = B[d0 + r, c]
                for s in range(r + 1, m6):
                    acc -= Le[s, r] * B[d0 + s, c]
                B[d0 + r, c] = acc * Le[r, r]
            for i in range(m6):
                acc = 0.0
                for bb in range(2):
                    db = dof0[conn[e, bb * (nen - 1)]]
                    for j in range(6):
                        acc += Xe[i, 6 * bb + j] * B[db + j, c]
                B[d0 + i, c] -= acc
