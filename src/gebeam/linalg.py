"""Matrices of a :class:`~gebeam.system.System` kept apart, and factorisations kept for many solves.

The system's tangent lives in block band storage (``System.K``: 6x6 node blocks, the end nodes'
rows first, then the condensed interior nodes' rows, which hold their element's ``Kii`` only) with
the condensed elements' end-interior couplings ``Kbi``, ``Kib`` per group.  A
:class:`SystemMatrix` is a copy of such an assembly -- the stiffness K, the mass M, the damping
and gyroscopic operator C (:meth:`System.stiffness`, :meth:`System.mass`,
:meth:`System.damping_gyroscopic`), or any linear combination of them -- that can be turned into a
sparse matrix, multiplied with vectors and factorised.  A :class:`Factorization` is factorised
once and solves any number of right-hand sides (columns) with it, leaving the matrix intact:

1. the condensed interior nodes are eliminated element by element (the Schur complement
   ``Kbb - Kbi Kii^-1 Kib`` is added to the band; Wilson 1974);
2. the band of the end nodes is factorised by block LU (:func:`gebeam.blockband.factor`: 6x6
   pivot blocks, pivoting inside them only), checked a posteriori by the normwise backward error
   of every solve (Oettli & Prager); where that check fails, by LAPACK's pivoted band LU
   (``gbtrf``/``gbtrs``) behind the same interface;
3. it reports what stability analysis needs: the sign and logarithm of the determinant, and, for
   a symmetric matrix factorised by block LU, the number of negative eigenvalues (the negative
   pivots: Sylvester's law of inertia for ``A = L D L^T`` with the block pivots ``D_k``, and
   Haynsworth's inertia additivity for the condensed ``Kii``).

Vectors are in node order: entry ``6 node + k`` is DOF k (ux uy uz rx ry rz) of the node.

>>> import numpy as np, gebeam as gb
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=4, section=sec)],
...                  supports=[gb.Clamped("b.start")])
>>> system = gb.System(model.discretize())
>>> K = system.stiffness(system.initial_state())
>>> lu = K.factor()
>>> B = np.random.default_rng(0).normal(size=(system.ndof, 3))
>>> bool(np.allclose(K @ lu.solve(B), B)), lu.n_negative, lu.det_sign
(True, 0, 1)
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack
from scipy.sparse import csr_matrix

from .compiled import blockband, kernels

__all__ = ["SystemMatrix", "Factorization"]


class SystemMatrix:
    """A matrix assembled by a :class:`~gebeam.system.System`, in its storage: ``blocks`` (the
    block band with the condensed nodes' rows, a copy of ``System.K``) and ``couplings`` (per
    element group, ``(Kbi, Kib)``; empty arrays for groups not condensed).  Fixed DOFs have zero
    rows and columns, with ones on the diagonal where the system's :meth:`~System.finish` put them
    (the stiffness) and zeros elsewhere (the mass, the damping operator)."""

    def __init__(self, system, blocks, couplings):
        self.system = system
        self.blocks = blocks
        self.couplings = couplings
        self._csr = None
        self._ordered = None

    @classmethod
    def of(cls, system) -> SystemMatrix:
        """A copy of the system's current assembly."""
        return cls(system, system.K.copy(), [(Kbi.copy(), Kib.copy()) for Kbi, Kib in system.couplings])

    @property
    def shape(self):
        return (self.system.ndof, self.system.ndof)

    # -------------------------------------------------------------------- linear combinations
    def _combine(self, other, a: float, b: float) -> SystemMatrix:
        if not isinstance(other, SystemMatrix) or other.system is not self.system:
            raise TypeError("only matrices of the same System combine")
        def ax_by(x, y):  # one new array, no temporaries (the blocks of a large model are 30 MB)
            out = np.multiply(y, b)
            if a == 1.0:
                out += x
            else:
                out += a * x
            return out

        return SystemMatrix(self.system, ax_by(self.blocks, other.blocks),
                            [(ax_by(p, r), ax_by(q, s)) for (p, q), (r, s) in zip(self.couplings, other.couplings)])

    def combined(self, other, a: float, b: float) -> SystemMatrix:
        """``a A + b B`` in one pass (``a * A + b * B`` makes three copies of the blocks)."""
        return self._combine(other, float(a), float(b))

    def __add__(self, other):
        return self._combine(other, 1.0, 1.0)

    def __sub__(self, other):
        return self._combine(other, 1.0, -1.0)

    def __mul__(self, c):
        c = float(c)
        return SystemMatrix(self.system, c * self.blocks, [(c * p, c * q) for p, q in self.couplings])

    __rmul__ = __mul__

    def __imul__(self, c):
        c = float(c)
        self.blocks *= c
        for p, q in self.couplings:
            p *= c
            q *= c
        self._csr = self._ordered = None
        return self

    def __isub__(self, other):
        """``A -= B`` in place (no new 30 MB array; bit for bit ``A - B``)."""
        if not isinstance(other, SystemMatrix) or other.system is not self.system:
            raise TypeError("only matrices of the same System combine")
        self.blocks -= other.blocks
        for (p, q), (r, s) in zip(self.couplings, other.couplings):
            p -= r
            q -= s
        self._csr = self._ordered = None
        return self

    def __neg__(self):
        return self * -1.0

    # -------------------------------------------------------------------- as a sparse matrix
    def tocsr(self) -> csr_matrix:
        """The matrix in node order (rows and columns ``6 node + k``), couplings included."""
        if self._csr is None:
            p = self.system.node_order  # node-order dof -> position
            C = self.ordered_csr()[p]  # rows to node order
            relabel = np.empty_like(p)
            relabel[p] = np.arange(p.size)  # position -> node-order dof
            self._csr = csr_matrix((C.data, relabel[C.indices], C.indptr), shape=self.shape)
        return self._csr

    def ordered_csr(self) -> csr_matrix:
        """The matrix in the system's ordering (rows and columns as in ``System.K``, not node
        order) as compressed sparse rows, its nonzero entries only, built by a compiled pass over
        the blocks and couplings (:func:`blockband.csr_arrays`; no permutation, no sort): what
        the products of an eigensolver's iterations use (:meth:`product`)."""
        if self._ordered is None:
            s = self.system
            bw, n = s.block_bandwidth, s.ndof
            none = np.zeros((0, 2), dtype=np.int64)
            parts = [(g.conn, np.ascontiguousarray(Kbi), np.ascontiguousarray(Kib))  # a transposed view: a copy
                     for g, (Kbi, Kib), c in zip(s.disc.groups, self.couplings, s.condensed) if c]
            empty, noi, nod = np.zeros((0, 0, 0)), np.zeros(0, dtype=np.int64), np.zeros(0)
            blocks = np.ascontiguousarray(self.blocks)
            indptr = np.zeros(n + 1, dtype=np.int64)
            blockband.csr_arrays(blocks, bw, none, s.dof0, empty, empty, indptr, noi, nod)
            for conn, Kbi, Kib in parts:
                blockband.csr_arrays(blocks, -1, conn, s.dof0, Kbi, Kib, indptr, noi, nod)
            np.cumsum(indptr, out=indptr)
            indices, data = np.empty(indptr[-1], dtype=np.int64), np.empty(indptr[-1])
            fill = indptr.copy()
            blockband.csr_arrays(blocks, bw, none, s.dof0, empty, empty, fill, indices, data)
            for conn, Kbi, Kib in parts:
                blockband.csr_arrays(blocks, -1, conn, s.dof0, Kbi, Kib, fill, indices, data)
            if indptr[-1] < 2**31:  # 32-bit indices where they fit: a product reads a quarter less
                indices, indptr = indices.astype(np.int32), indptr.astype(np.int32)
            self._ordered = csr_matrix((data, indices, indptr), shape=(n, n))
        return self._ordered

    def symmetric_difference_csr(self, other: SystemMatrix, c: float):
        """``(S, asymmetry)`` of ``B = c (self - other)``: S its symmetric part as
        :meth:`ordered_csr` makes it, and ``max |B - B^T| / max |B|`` (:meth:`asymmetry`'s
        measure), straight from the two matrices (:func:`blockband.symmetric_difference_entries`,
        one pass over them, then :func:`blockband.csr_fill`):
        ``B = self.combined(other, c, -c)``'s ``B.symmetrize().ordered_csr()`` bit for bit (where
        ``c (a - b)`` rounds as ``(a - b) c``), with no copy of the band and no pass of its own for
        the difference, the symmetry test and the symmetrising."""
        if not isinstance(other, SystemMatrix) or other.system is not self.system:
            raise TypeError("only matrices of the same System combine")
        s = self.system
        bw, n = s.block_bandwidth, s.ndof
        none, empty = np.zeros((0, 2), dtype=np.int64), np.zeros((0, 0, 0))
        A, P = np.ascontiguousarray(self.blocks), np.ascontiguousarray(other.blocks)
        parts = [(g.conn,) + tuple(np.ascontiguousarray(x) for x in (a, b, p, q))
                 for g, (a, b), (p, q), cnd in zip(s.disc.groups, self.couplings, other.couplings, s.condensed) if cnd]
        c = float(c)

        # room for every entry the band's blocks and the couplings can hold (allocated, touched
        # only as far as the nonzero entries go)
        nn, m6s = A.shape[0], [6 * (conn.shape[1] - 2) * conn.shape[0] for conn, *_ in parts]
        room = 2 * nn * (21 + 36 * bw) + 2 * 12 * sum(m6s)
        rows, cols, vals = np.empty(room, dtype=np.int64), np.empty(room, dtype=np.int64), np.empty(room)
        indptr = np.zeros(n + 1, dtype=np.int64)
        diff, big, t = blockband.symmetric_difference_entries(A, P, bw, none, s.dof0, empty, empty, empty, empty, c,
                                                              indptr, rows, cols, vals, 0)
        for conn, a, b, p, q in parts:
            d, g, t = blockband.symmetric_difference_entries(A, P, -1, conn, s.dof0, a, b, p, q, c, indptr, rows, cols,
                                                             vals, t)
            diff, big = max(diff, d), max(big, g)
        np.cumsum(indptr, out=indptr)
        indices, data = np.empty(indptr[-1], dtype=np.int64), np.empty(indptr[-1])
        blockband.csr_fill(rows, cols, vals, t, indptr.copy(), indices, data)
        if indptr[-1] < 2**31:  # 32-bit indices where they fit, as ordered_csr
            indices, indptr = indices.astype(np.int32), indptr.astype(np.int32)
        return csr_matrix((data, indices, indptr), shape=(n, n)), (diff / big if big > 0 else 0.0)

    def product(self, X):
        """``A X`` for ``X`` (ndof,) or (ndof, k) in the system's ordering (not node order), by
        :meth:`ordered_csr` (built on the first product and kept)."""
        return self.ordered_csr() @ X

    def __matmul__(self, x):
        """``A x`` for x (ndof,) or (ndof, k) in node order (by :meth:`product`)."""
        x = np.asarray(x, dtype=float)
        p = self.system.node_order
        dof_at = np.empty_like(p)
        dof_at[p] = np.arange(p.size)  # node-order DOF at each position: a gather, faster than X[p] = x
        X = np.take(x.reshape(x.shape[0], -1), dof_at, axis=0)
        return np.take(self.product(X), p, axis=0).reshape(x.shape)

    def symmetric_part(self) -> SystemMatrix:
        """``(A + A^T) / 2``: block (I, J) and the transpose of block (J, I) averaged diagonal by
        diagonal, the couplings ``Kbi`` with ``Kib^T``."""
        bw = self.system.block_bandwidth
        B = self.blocks
        out = B.copy()
        n = B.shape[0]
        for d in range(1, bw + 1):  # block (I, I + d) with block (I + d, I)^T
            upper = 0.5 * (B[:n - d, bw + d] + np.swapaxes(B[d:, bw - d], -1, -2))
            out[:n - d, bw + d] = upper
            out[d:, bw - d] = np.swapaxes(upper, -1, -2)
        D = B[:, bw]
        out[:, bw] = 0.5 * (D + np.swapaxes(D, -1, -2))
        couplings = []
        for Kbi, Kib in self.couplings:
            avg = 0.5 * (Kbi + np.swapaxes(Kib, -1, -2)) if Kbi.size else Kbi.copy()
            couplings.append((avg, np.ascontiguousarray(np.swapaxes(avg, -1, -2)) if Kbi.size else Kib.copy()))
        return SystemMatrix(self.system, out, couplings)

    def symmetrize(self) -> SystemMatrix:
        """``A <- (A + A^T) / 2`` in place (:meth:`symmetric_part` without a copy: the band in one
        compiled pass, :func:`blockband.band_symmetrize`); returns the matrix."""
        blocks = self.blocks
        if not blocks.flags.c_contiguous:
            raise ValueError("symmetrize needs C-contiguous blocks")
        blockband.band_symmetrize(blocks, self.system.block_bandwidth)
        for Kbi, Kib in self.couplings:
            if Kbi.size:
                KibT = np.swapaxes(Kib, -1, -2)
                Kbi += KibT
                Kbi *= 0.5
                KibT[...] = Kbi
        self._csr = self._ordered = None
        return self

    def asymmetry(self) -> float:
        """``max |A - A^T| / max |A|``: 0 for a symmetric matrix (up to round-off).  From the block
        band itself, block (I, J) against the transpose of block (J, I) diagonal by diagonal, and
        the couplings ``Kbi`` against ``Kib^T`` (no sparse matrix is built: a factorisation asks
        this every time, and converting to CSR cost four times the factorisation); the band in
        one compiled pass (:func:`blockband.band_asymmetry`)."""
        diff, big = blockband.band_asymmetry(np.ascontiguousarray(self.blocks), self.system.block_bandwidth)
        for Kbi, Kib in self.couplings:
            if Kbi.size:  # one compiled pass too (numpy's |Kbi - Kib^T| made 12 MB of temporaries)
                d, b = blockband.coupling_asymmetry(np.ascontiguousarray(Kbi), np.ascontiguousarray(Kib))
                diff, big = max(diff, d), max(big, b)
        return diff / big if big > 0 else 0.0

    def is_symmetric(self, rtol: float = 1e-10) -> bool:
        """Symmetric to ``rtol`` relative to the largest entry (assembly sums in different orders
        differ by a few eps; 1e-10 leaves room for that and nothing more)."""
        return self.asymmetry() <= rtol

    def factor(self) -> Factorization:
        """Factorise once (the matrix is left intact); see :class:`Factorization`."""
        return Factorization(self)


def _interior_blocks(blocks, inner, bw):
    """The condensed elements' interior blocks ``Kii`` (ne, 6m, 6m), gathered from the band
    ``blocks`` for their interior node positions ``inner`` (ne, m)."""
    ne, m = inner.shape
    Kii = np.empty((ne, m, 6, m, 6))
    for a in range(m):  # m interior nodes per element (1 quadratic, 2 cubic): not an element loop
        for b in range(m):
            Kii[:, a, :, b, :] = blocks[inner[:, a], bw + inner[:, b] - inner[:, a]]
    return Kii.reshape(ne, 6 * m, 6 * m)


def _sym_negatives(blocks) -> int:
    """Negative eigenvalues of the symmetric parts of a stack of square blocks."""
    if blocks.size == 0:
        return 0
    return int(np.count_nonzero(np.linalg.eigvalsh(0.5 * (blocks + np.swapaxes(blocks, -1, -2))) < 0.0))


class Factorization:
    """A factorisation of a :class:`SystemMatrix`, kept for any number of solves.

    ``solve(b)`` takes b of shape (ndof,) or (ndof, k) in node order and returns ``A^-1 b`` of the
    same shape.  ``det_sign`` (+1, -1) and ``log_abs_det`` describe the determinant;
    ``n_negative`` is the number of negative eigenvalues of a symmetric matrix (None for a
    non-symmetric one, and for one that needed LAPACK's pivoted LU, whose pivots do not tell it);
    ``method`` says which factorisation holds ("block LU" or "LAPACK gbtrf").  Raises
    ``numpy.linalg.LinAlgError`` for a singular matrix.

    ``check``: the block LU checked at construction by the backward error of a probe solve
    (LAPACK's pivoted LU where it fails); ``checked`` says whether it was.  ``overwrite=True``
    lets the factorisation take the matrix's blocks over instead of copying them (30 MB for
    120,000 DOFs): for a temporary such as ``A.combined(B, 1, -sigma)`` that nothing else reads.
    The matrix is then consumed -- its band rows hold the factorisation's Schur complements, and
    ``self.matrix`` is None -- so the symmetry test behind :attr:`n_negative` needs ``symmetric``
    given (True or False) at construction; the factors and solves are the same bit for bit."""

    def __init__(self, matrix: SystemMatrix, check: bool = True, overwrite: bool = False,
                 symmetric: bool | None = None):
        s = matrix.system
        self.system = s
        self.matrix = None if overwrite else matrix
        self._symmetric = symmetric  # asked for only when the inertia is (see n_negative)
        self.checked = bool(check)
        self._cholesky = ...
        self._p = s.node_order
        nb, bw = s._n_band_nodes, s.block_bandwidth
        self._nb, self._bw = nb, bw
        # the Schur complements go in here: a copy (the matrix left intact), or the matrix's own blocks
        # (overwrite: its interior rows, the Kii read below, are not written by the condensation)
        if overwrite:
            blocks = np.ascontiguousarray(matrix.blocks)
        else:  # the band rows, and of the condensed nodes' rows only their elements' Kii (all that is read)
            blocks = np.empty_like(matrix.blocks)
            blocks[:nb] = matrix.blocks[:nb]
            h = s._interior_half_band
            blocks[nb:, bw - h:bw + h + 1] = matrix.blocks[nb:, bw - h:bw + h + 1]
        sign, logdet = 1.0, 0.0
        self._pivot_blocks = []  # the symmetric inertia's pivots: Kii per condensed group, then P
        # 1. condensation (kernels.condense, as in Newton's solve: X = Kii^-1 Kib, Kbb -= Kbi X), with
        # Kii^-1 kept for the right-hand sides (kernels.condense_columns, kernels.expand_columns)
        self._condensed = []
        self._interior = []  # the condensed groups' Kii, for cholesky()
        for g, (Kbi, Kib), c in zip(s.disc.groups, matrix.couplings, s.condensed):
            if not c:
                continue
            inner = s.perm[g.conn[:, 1:-1]]  # (ne, m) node positions
            ne, m = inner.shape
            Kii = _interior_blocks(blocks, inner, bw)
            Kii_inv = np.empty_like(Kii)
            sg, ld = blockband.inverse_logdet(Kii, Kii_inv)
            if sg == 0.0 or not np.isfinite(ld):
                raise np.linalg.LinAlgError("singular matrix (interior nodes of a condensed element)")
            sign *= sg
            logdet += ld
            self._pivot_blocks.append(Kii)
            if overwrite:  # the couplings consumed too (Kbi read, X = Kii^-1 Kib written over Kib)
                Kbi, X = np.ascontiguousarray(Kbi), np.ascontiguousarray(Kib)
            else:
                Kbi, X = Kbi.copy(), Kib.copy()
            if kernels.condense(g.conn, s.dof0, blocks, bw, Kbi, X, np.zeros(s.ndof), X, np.zeros((ne, 6 * m)),
                                np.zeros(6 * nb)):
                raise np.linalg.LinAlgError("singular matrix (interior nodes of a condensed element)")
            self._condensed.append((g.conn, Kbi, Kii_inv, X))
            self._interior.append(Kii)
        self._condensed_det = (sign, logdet)  # the interior blocks' part of the determinant
        band = blocks[:nb]
        self._band = band
        self._P = None
        # 2. the band: block LU, checked; LAPACK's pivoted LU where it breaks down or is inaccurate
        self.method = "block LU"
        self._W = np.empty_like(band)
        self._piv = np.zeros((nb, 6), dtype=np.int64)
        P = np.empty((nb, 6, 6))
        ok = blockband.factor(band, bw, self._W, self._piv, P) == 0
        if ok:  # the determinant from the pivot blocks' LU in W: U's diagonal and the row exchanges
            d = self._W[:, bw].reshape(nb, 36)[:, ::7]
            swaps = int(np.count_nonzero(self._piv != np.arange(6)))
            self.det_sign = int(sign * (-1) ** (swaps + int(np.count_nonzero(d < 0))))
            self.log_abs_det = logdet + float(np.sum(np.log(np.abs(d))))
            self._pivot_blocks.append(P)
            self._P = P
            self._n_negative = ...  # counted on first use (n_negative)
            if check:
                ok = self._probe_ok()
        if not ok:
            self._lapack(sign, logdet)

    def _probe_ok(self) -> bool:
        """Whether the block LU solves a right-hand side with every entry of the matrix's scale
        within :data:`blockband.BACKWARD_ERROR`."""
        probe = np.linspace(1.0, 2.0, 6 * self._nb)
        return self._backward_error(probe, self._band_solve_lu(probe.copy())) <= blockband.BACKWARD_ERROR

    def verify(self):
        """The check at construction, for a factorisation made with ``check=False``: the probe's
        backward error, LAPACK's pivoted LU where it fails (see :class:`Factorization`)."""
        if not self.checked and self.method == "block LU" and not self._probe_ok():
            self._lapack(*self._condensed_det)
        self.checked = True
        return self

    def cholesky(self) -> CholeskyFactor | None:
        """The factor ``F`` of ``A = F F^T`` for a symmetric positive definite matrix, from this
        block LU (:class:`CholeskyFactor`); None where the matrix is not symmetric, not positive
        definite, or was factorised by LAPACK.  Made on first use and kept."""
        if self._cholesky is ...:
            self._cholesky = None
            if self.method == "block LU" and self.symmetric:
                self._cholesky = CholeskyFactor.of(self)
        return self._cholesky

    def _lapack(self, sign, logdet):
        ab, kl, ku = blockband.to_lapack(self._band, self._bw, self._nb)
        lu, piv, info = lapack.dgbtrf(ab, kl, ku)
        if info > 0:
            raise np.linalg.LinAlgError(f"singular matrix (LAPACK gbtrf info={info})")
        d = lu[kl + ku]  # U's diagonal
        swaps = int(np.count_nonzero(piv != np.arange(piv.size)))
        self.det_sign = int(sign * np.prod(np.sign(d)) * (-1) ** swaps)
        self.log_abs_det = logdet + float(np.sum(np.log(np.abs(d))))
        self._n_negative = None
        self.method = "LAPACK gbtrf"
        self._cholesky = None
        self._lu, self._lu_piv, self._kl, self._ku = lu, piv, kl, ku

    @property
    def symmetric(self) -> bool:
        """Whether the matrix is symmetric (:meth:`SystemMatrix.is_symmetric`)."""
        if self._symmetric is None:
            if self.matrix is None:
                raise ValueError("the factorised matrix was overwritten (overwrite=True) and its symmetry was not "
                                 "given: pass symmetric= to Factorization for its inertia")
            self._symmetric = self.matrix.is_symmetric()
        return self._symmetric

    @property
    def n_negative(self):
        """The number of negative eigenvalues of a symmetric matrix from its block pivots
        (Sylvester; Haynsworth for the condensed Kii), None for a non-symmetric one or after
        LAPACK's pivoted LU.  Counted on first use: a factorisation for solves alone (Newton's
        iterations of a path) does not pay for the symmetry test and the pivots' eigenvalues."""
        if self._n_negative is ...:
            self._n_negative = (sum(_sym_negatives(B) for B in self._pivot_blocks) if self.symmetric
                                else None)
        return self._n_negative

    def _band_solve_lu(self, B):
        """``B <- (L U)^-1 B`` in place for B (6 nb, k) C-contiguous (a view of it is solved)."""
        blockband.solve_factored(self._W, self._piv, self._bw, B.reshape(self._nb, 6, -1))
        return B

    def _backward_error(self, B, X):
        nb = self._nb
        return blockband.backward_error(self._band, self._bw, np.ascontiguousarray(B.reshape(nb, 6, -1)),
                                        np.ascontiguousarray(X.reshape(nb, 6, -1)))

    def _band_solve(self, B, check=True):
        """``B <- A_band^-1 B`` in place, B (6 nb, k) C-contiguous; with ``check``, the block LU's
        solve is checked by its backward error and redone by LAPACK's pivoted LU if it fails."""
        if self.method == "block LU":
            B0 = B.copy() if check else None
            self._band_solve_lu(B)
            if not check or self._backward_error(B0, B) <= blockband.BACKWARD_ERROR:
                return B
            self._lapack(*self._condensed_det)  # the block LU lost accuracy: pivot
            B[:] = B0
        X, info = lapack.dgbtrs(self._lu, self._kl, self._ku, B, self._lu_piv)
        if info != 0:
            raise np.linalg.LinAlgError(f"LAPACK gbtrs info={info}")
        B[:] = X.reshape(B.shape)
        return B

    def solve_ordered(self, B, check: bool = True):
        """``B <- A^-1 B`` in place for B (ndof, k) C-contiguous in the system's ordering (not node
        order), tied slave DOFs left at zero: the solve of :meth:`solve` without its permutations
        and copies, for an eigensolver that works in the system's ordering throughout."""
        dof0, nb6 = self.system.dof0, 6 * self._nb
        for conn, Kbi, Kii_inv, _ in self._condensed:  # b_i <- Kii^-1 b_i, b_e -= Kbi b_i
            kernels.condense_columns(conn, dof0, Kbi, Kii_inv, B)
        self._band_solve(B[:nb6], check)
        for conn, _, _, X in self._condensed:  # x_i = Kii^-1 b_i - X x_e
            kernels.expand_columns(conn, dof0, X, B)
        return B

    def solve(self, b, check: bool = True):
        """``A^-1 b`` for b (ndof,) or (ndof, k) in node order.  ``check=False`` skips the
        backward-error check of this solve (two band products, more than the solve itself),
        trusting the factorisation's check at construction: for the many solves of an iterative
        eigensolver, whose first solve is checked."""
        b = np.asarray(b, dtype=float)
        cols = b.reshape(b.shape[0], -1)
        B = np.empty((cols.shape[0], cols.shape[1]))
        B[self._p] = cols  # to the system's ordering
        self.solve_ordered(B, check)
        return self.system.expand_ties(np.take(B, self._p, axis=0)).reshape(b.shape)  # ties: masters' values


class CholeskyFactor:
    """``A = F F^T`` for a symmetric positive definite :class:`SystemMatrix`, from its block LU
    (:meth:`Factorization.cholesky`): the two halves of a solve, ``F^-1`` (:meth:`forward`) and
    ``F^-T`` (:meth:`back`), each the exact transpose of the other's operations, for the
    symmetric standard form ``F^-1 B F^-T`` of a pencil (symmetric Lanczos without products with
    A or B in its inner product: :func:`gebeam.buckling.solve_buckling`).

    With the condensed interior blocks ``Kii = L L^T``, ``X = Kii^-1 Kib`` (kept by the
    factorisation) and the band's Schur complement ``S = U^T D U`` (the block LU of a symmetric
    matrix: U unit upper with the blocks ``G = D_k^-1 S_k,k+j``, D the pivot blocks),
    ``D_k = C_k C_k^T``:

        F = [[F_s, X^T L], [0, L]],   F_s = U^T C   (block lower: F_kk = C_k, F_k+j,k = (C_k^T G_k,k+j)^T)

    (``F F^T = [[S + X^T Kii X, X^T Kii], [Kii X, Kii]]`` is A: ``Kii X = Kib``, ``X^T Kii X =
    Kbi Kii^-1 Kib``).  Positive definiteness is tested on the way: every Kii and every pivot
    block has a Cholesky factor exactly when A is positive definite (Sylvester's law of inertia
    and Haynsworth's additivity, as for :attr:`Factorization.n_negative`).  Block elimination
    without pivoting between blocks is backward stable for such a matrix (no growth: the pivot
    blocks are Schur complements of a positive definite matrix), so the factor needs no probe."""

    def __init__(self, lu, interior, C, H, system=None, nb=None, bw=None):
        self.lu = lu  # the block LU it was made from (None: factorised straight, :meth:`factor`)
        self.system = lu.system if lu is not None else system
        self._nb = lu._nb if lu is not None else nb
        self._bw = lu._bw if lu is not None else bw
        self._interior = interior  # (conn, X, L) per condensed group
        self._C, self._H = C, H

    @classmethod
    def of(cls, lu: Factorization) -> CholeskyFactor | None:
        interior = []
        for (conn, _, _, X), Kii in zip(lu._condensed, lu._interior):
            L = np.empty_like(Kii)
            if blockband.cholesky_blocks(Kii, L):
                return None
            interior.append((conn, X, L))
        nb, bw = lu._nb, lu._bw
        C = np.empty((nb, 6, 6))
        H = np.empty((nb, bw, 6, 6))
        if blockband.band_cholesky(lu._P, lu._W, bw, C, H):
            return None
        return cls(lu, interior, C, H)

    @classmethod
    def factor(cls, matrix: SystemMatrix, overwrite: bool = False) -> CholeskyFactor | None:
        """``F`` of the symmetric part of ``matrix`` straight, without a block LU first: per
        condensed group ``Kii = L L^T`` and the condensation in that form
        (:func:`blockband.cholesky_condense`: ``X = Kii^-1 Kib``, ``Kbb -= Kbi Kii^-1 Kib``), then
        the band's block Cholesky (:func:`blockband.band_cholesky_factor`) -- the factor of
        :meth:`of` to round-off, for half the LU's work and none of its pivoting, inverses and
        copies.  None where the matrix is not positive definite (a Kii or a pivot block without a
        Cholesky factor: Sylvester, Haynsworth).  ``overwrite=True``: the matrix's band rows take
        the Schur complements (it is consumed, as :class:`Factorization`'s ``overwrite``; its
        couplings are only read); the factor's arrays are its own either way."""
        s = matrix.system
        nb, bw = s._n_band_nodes, s.block_bandwidth
        if overwrite:
            blocks = matrix.blocks
            if not blocks.flags.c_contiguous:
                raise ValueError("overwrite needs C-contiguous blocks")
        else:
            blocks = np.empty((nb,) + matrix.blocks.shape[1:])
            blocks[:] = matrix.blocks[:nb]  # the band rows alone: the Kii are gathered below
        interior = []
        for g, (Kbi, Kib), c in zip(s.disc.groups, matrix.couplings, s.condensed):
            if not c:
                continue
            inner = s.perm[g.conn[:, 1:-1]]  # (ne, m) node positions
            ne, m = inner.shape
            Kii = _interior_blocks(matrix.blocks, inner, bw)
            L = np.empty_like(Kii)
            if blockband.cholesky_blocks(Kii, L):
                return None
            X = np.empty((ne, 6 * m, 12))
            blockband.cholesky_condense(g.conn, s.dof0, blocks, bw, np.ascontiguousarray(Kbi),
                                        np.ascontiguousarray(Kib), L, X)
            interior.append((g.conn, X, L))
        C = np.empty((nb, 6, 6))
        H = np.empty((nb, bw, 6, 6))
        if blockband.band_cholesky_factor(blocks, bw, nb, C, H):
            return None
        return cls(None, interior, C, H, system=s, nb=nb, bw=bw)

    def solve(self, b):
        """``A^-1 b = F^-T F^-1 b`` for b (ndof,) or (ndof, k) in node order (as
        :meth:`Factorization.solve`; a positive definite matrix's factor needs no check)."""
        b = np.asarray(b, dtype=float)
        cols = b.reshape(b.shape[0], -1)
        p = self.system.node_order
        B = np.empty((cols.shape[0], cols.shape[1]))
        B[p] = cols  # to the system's ordering
        self.back(self.forward(B))
        return self.system.expand_ties(np.take(B, p, axis=0)).reshape(b.shape)

    def standard_operator(self, Bc):
        """The symmetric standard form's product ``x -> F^-1 B F^-T x`` (B as
        :meth:`SystemMatrix.ordered_csr` gives it) for x (ndof,) C-contiguous in the system's
        ordering, which it consumes (``op(x, y)`` writes the product in y, ``op(x)`` returns a new
        array): the band's part of ``F^-T``, then one
        sweep per condensed group through its elements (:func:`blockband.standard_form_interior`:
        the interior parts of ``F^-T`` and ``F^-1`` and B's interior rows, each element's factor
        read once), B's band rows, the band's part of ``F^-1`` -- :meth:`forward` of ``Bc @``
        :meth:`back` to round-off (the band rows' sums in another order), a quarter less data
        read.  Those three in turn where B's indices are not 32-bit."""
        if Bc.indices.dtype != np.int32 or Bc.indptr.dtype != np.int32:
            def halves(x, y=None):
                z = self.forward(Bc @ self.back(x))
                if y is None:
                    return z
                y[:] = z
                return y

            return halves
        s = self.system
        nb, bw, ndof, dof0 = self._nb, self._bw, s.ndof, s.dof0
        nb6 = 6 * nb
        indptr, indices, data = Bc.indptr, Bc.indices, np.ascontiguousarray(Bc.data)
        band_rows = Bc[:nb6]  # B's band rows, multiplied by SciPy's CSR product (faster than a loop here)
        C, H = self._C, self._H

        def op(x, y=None):  # y: where to put the product (overwritten), else a new array
            blockband.cholesky_back(C, H, bw, x[:nb6].reshape(nb, 6, 1))
            if y is None:
                y = np.zeros(ndof)
            else:
                y.fill(0.0)
            for conn, X, L in self._interior:
                blockband.standard_form_interior(conn, dof0, X, L, indptr, indices, data, x, y)
            yb = y[:nb6]
            np.add(yb, band_rows @ x, out=yb)
            blockband.cholesky_forward(C, H, bw, yb.reshape(nb, 6, 1))
            return y

        return op

    def forward(self, B):
        """``B <- F^-1 B`` in place for B (ndof,) or (ndof, k) C-contiguous in the system's ordering."""
        B2 = B.reshape(B.shape[0], -1)
        dof0 = self.system.dof0
        for conn, X, L in self._interior:
            kernels.condense_cholesky(conn, dof0, X, L, B2)
        nb = self._nb
        blockband.cholesky_forward(self._C, self._H, self._bw, B2[:6 * nb].reshape(nb, 6, -1))
        return B

    def back(self, B):
        """``B <- F^-T B`` in place for B (ndof,) or (ndof, k) C-contiguous in the system's ordering."""
        B2 = B.reshape(B.shape[0], -1)
        nb = self._nb
        blockband.cholesky_back(self._C, self._H, self._bw, B2[:6 * nb].reshape(nb, 6, -1))
        dof0 = self.system.dof0
        for conn, X, L in self._interior:
            kernels.expand_cholesky(conn, dof0, X, L, B2)
        return B
