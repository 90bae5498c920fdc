"""Eigenpairs of ``A phi = lambda B phi`` nearest a shift, through the band factorisation.

Shift-invert (Ericsson & Ruhe 1980): the eigenvalues ``lambda`` of the pencil nearest ``sigma``
are the largest ``mu = 1 / (lambda - sigma)`` of ``OP = (A - sigma B)^-1 B``, which ARPACK's
implicitly restarted Arnoldi method (SciPy's ``eigs``) finds from products with OP alone: one
:class:`~gebeam.linalg.Factorization` of ``A - sigma B``, kept, and a solve per product.  The
operator is not symmetric in the Euclidean inner product even for symmetric A and B, so Arnoldi
serves every case alike: symmetric (vibration, buckling under dead loads), non-symmetric
(follower loads).  Fixed DOFs, with ones on A's diagonal and zero rows in B, give ``mu = 0``
and never come out among the largest; the start vector ``B r`` has no component on them.

Used by linearised buckling (``A = K``, ``B = -K_G``) and modal analysis (``A = K``, ``B = M``,
``lambda = omega^2``).

Two eigensolvers share the factorisation (``method``):

* ``"arpack"`` (default): single-vector Krylov, one solve per step -- for a symmetric A and a
  positive semi-definite B (vibration) gebeam's lean shift-invert Lanczos (:func:`_lanczos`: full
  reorthogonalisation by one Gram-Schmidt pass with ``B V`` kept, Rayleigh-Ritz on the projection
  as computed; half of ARPACK's reads of the basis and a third of its products with B; the whole
  modal call for 20 modes of 120,006 DOFs 0.41 s where it took 0.62 s with ARPACK,
  docs/performance.md section 15), ARPACK's Lanczos (``eigsh``) where
  it does not converge within its basis; ARPACK's Arnoldi (``eigs``) for everything else;
* ``"block"``: a block shift-invert Krylov method with full reorthogonalisation by matrix products,
  explicit Rayleigh-Ritz and thick restarts (in the spirit of the shifted block Lanczos of Grimes,
  Lewis & Simon 1994), for the real symmetric problems -- vibration in the B inner product,
  buckling under dead loads in the ``A - sigma B`` inner product where that is positive definite
  -- blocks of 6 to 12 vectors through one multi-column solve.  It returns every copy of a
  multiple eigenvalue (a free beam's six rigid-body modes, the two bending planes of a round beam)
  with independent, B-orthonormal vectors and all copies to round-off, where ARPACK's second
  copy of a double eigenvalue is measured 3e-11 (24,006 DOFs) to 9e-10 (120,006 DOFs) off.  It
  is not the faster one here (docs/performance.md, section 15): block Krylov needs 1.5 to 3
  times the basis of single-vector Lanczos for the same residuals (its polynomial degree is the
  basis divided by the block size), and the multi-column solve costs 0.45 (12 columns) to 0.85 (6 columns) of a
  one-column solve per vector, so the two are about even on the solves, and the block solver's
  O(n m^2) orthogonalisation, at BLAS-3 rates, still costs more than ARPACK's at BLAS-2 over its
  smaller basis.  Where the block solver does not apply (non-symmetric, an indefinite ``A -
  sigma B`` with an indefinite B) or does not converge within :data:`BLOCK_RESTARTS` thick
  restarts, ARPACK answers; ``info["method"]`` says which solver gave the result and why (no
  warning).  Arnoldi's vectors of a multiple real eigenvalue are replaced by an
  orthonormal basis of their span; where they are dependent (fewer directions than copies) and
  the problem is symmetric, the block solver answers instead.

>>> import numpy as np, gebeam as gb
>>> sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1e-8)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=16, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")])
>>> system = gb.System(model.discretize())
>>> state = system.initial_state()
>>> lam, phi = eigen_pairs(system.stiffness(state), system.mass(state), 2)
>>> np.round(np.sqrt(lam.real[:2]) / 1.8751**2, 4)  # Euler-Bernoulli cantilever: (1.8751)^2
array([1., 1.])
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import eigh
from scipy.linalg.blas import daxpy, dgemv, dger
from scipy.sparse.linalg import LinearOperator, eigs, eigsh

from .linalg import Factorization, SystemMatrix

__all__ = ["EIGENSOLVERS", "eigen_pairs", "quadratic_pairs"]

EIGENSOLVERS = ("arpack", "block")

# ARPACK's convergence test for eigen_pairs: a Ritz pair's residual estimate below TOL times its
# Ritz value.  The eigenvalue's error is of the residual's square over the gap for a symmetric
# problem (Rayleigh quotient), and measured at 10,000 elements (120,006 DOFs) 1e-10 moved the
# lowest 20 vibration frequencies by 1e-12 and the lowest 10 buckling factors by 2e-14 against
# machine precision (tol 0), with a fifth fewer shift-invert solves (benchmarks/eigen.py)
TOL = 1e-10

# the block solver's budget: thick restarts before it gives up and ARPACK runs instead (its
# problems converge in 0 to 3 at the default basis; 30 is far past a stagnating iteration)
BLOCK_RESTARTS = 30
# a new Krylov direction whose N norm fell below DEFLATE times the operator's largest Ritz value
# in the Gram-Schmidt is taken as lying in the basis (an invariant subspace: deflated, and a fresh
# vector put in its place); 1e-12 is below TOL, so a direction that matters is never dropped
DEFLATE = 1e-12

# the lean Lanczos' basis cap, as a multiple of the wanted pairs (plus a constant for few pairs):
# ARPACK's default ncv, 2 n + 1 (at least 20), holds the 20 modes of the P3 bar at 120,006 DOFs
# without a restart, and the Lanczos converges within it (41 vectors; the test below stops it at
# the first step whose n Ritz pairs pass); past 3 n + 30 a Lanczos without restarts costs more in its
# O(m^2 ndof) Gram-Schmidt than ARPACK's restarted iteration, which answers instead
LANCZOS_BASIS = (3, 30)


def eigen_pairs(A: SystemMatrix, B: SystemMatrix, n: int, sigma: float | complex = 0.0, tol: float = TOL,
                seed: int = 0, ncv: int | None = None, symmetric: bool = False, factorization=None,
                semidefinite: bool | None = None, method: str = "arpack", block: int | None = None,
                basis: int | None = None, max_restarts: int = BLOCK_RESTARTS, info: dict | None = None,
                lanczos: bool = True, ordered: bool = False):
    """The ``n`` eigenpairs of ``A phi = lambda B phi`` nearest ``sigma``, sorted by distance
    from it: (values (n,), vectors (ndof, n) in node order, each scaled to unit largest entry).

    Values and vectors are real where the problem is real-symmetric (imaginary parts below
    round-off are dropped), complex otherwise.  ``symmetric=True`` (A and B symmetric up to
    round-off: vibration about an equilibrium, buckling under dead loads; B is used through its
    symmetric part) runs ARPACK's Lanczos (``eigsh``) instead of Arnoldi, on the same
    factorisation, in an inner product in which ``OP`` is self-adjoint:

    * B positive semi-definite (a mass: vibration): Lanczos in the B inner product (ARPACK's
      mode 3, shift-invert);
    * else Arnoldi, as for a non-symmetric problem.  (Buckling's indefinite B would need Lanczos
      in the ``A - sigma B`` inner product, ARPACK's mode 2 or 4; measured on a stiff column,
      EA / EI = 1e7, its Ritz values settled 4e-7 from Arnoldi's and it needs two more products
      per step: Arnoldi serves there.)

    Lanczos' vectors are orthogonal in that inner product also inside a multiple eigenvalue (a
    free beam's six rigid-body modes), where Arnoldi may return one vector twice, and each of its
    steps costs less.  ``method="block"`` runs the block solver instead for ``symmetric=True``
    (see the module's docstring and :func:`_block_shift_invert`): in the B inner product for a
    positive semi-definite B, in the ``A - sigma B`` one where that has no negative pivot
    (:attr:`Factorization.n_negative`), with ``block`` vectors per block (default
    :func:`block_size`), at most ``basis`` in the basis (default ``2 n + 8 block``) and
    ``max_restarts`` thick restarts; ARPACK otherwise.  ``info`` (a dict) receives ``"method"``:
    "ARPACK", "block", or "ARPACK (the block solver did not converge within its budget)", and the
    block solver's counts.  Everything runs in the system's ordering (no permutation per product), the
    products with B by the band kernels (:meth:`SystemMatrix.product`), the solves trusting the
    factorisation's check at construction (a factorisation given unchecked: its first solve
    checked by its backward error).  ``factorization``: a kept factorisation of ``A -
    sigma B`` to use (a driver that has one already); ``semidefinite``: whether B is positive
    semi-definite, where the caller knows it (a mass: True; a geometric stiffness: False; None:
    tested).  ``tol`` is ARPACK's relative accuracy of
    the Ritz values (0: machine precision; default :data:`TOL`).  ``lanczos`` (for
    ``method="arpack"`` with a positive semi-definite B, the vibration problem): the lean Lanczos of
    :func:`_lanczos` first (``info["method"]`` "Lanczos"), ARPACK's ``eigsh`` where it does not
    converge within its basis (False: ARPACK's alone).  ``ordered=True``: the vectors as rows (n,
    ndof) in the system's ordering (:func:`node_order_vectors` takes them to node order), real ones
    B-normalised (``x^T B x = 1``; a B-null one to unit length), complex ones as they come; for a
    caller that normalises them itself (modal analysis).  Raises ``ValueError`` if ``n`` is not below the number
    of DOFs, ``numpy.linalg.LinAlgError`` if ``sigma`` is itself an eigenvalue (choose another)."""
    ndof = A.shape[0]
    n = int(n)
    if not 1 <= n < ndof - 1:
        raise ValueError(f"the number of eigenpairs must be between 1 and {ndof - 2}, got {n}")
    if method not in EIGENSOLVERS:
        raise ValueError(f"the eigensolver must be one of {', '.join(EIGENSOLVERS)}, not {method!r}")
    complex_shift = isinstance(sigma, complex) and sigma.imag != 0.0
    if complex_shift:
        raise ValueError("a complex shift is not supported; give a real sigma")
    sigma = float(np.real(sigma))
    system = A.system
    Bc = B.ordered_csr()

    def Bproduct(x):
        return Bc @ x

    v0 = Bproduct(np.random.default_rng(seed).uniform(0.5, 1.5, ndof))  # nothing on fixed DOFs
    if not np.any(v0):
        raise ValueError("B is zero: there is no eigenproblem")
    psd = symmetric and (semidefinite if semidefinite is not None else _semidefinite(B, v0))
    # A - sigma B is a temporary: where its inertia is never asked for (Lanczos in the B inner
    # product, ARPACK's or the block solver's), the factorisation takes its blocks over instead of
    # copying them (30 MB at 120,000 DOFs; the same factors bit for bit)
    if factorization is not None:
        lu = factorization
    elif sigma:
        lu = Factorization(A.combined(B, 1.0, -sigma), overwrite=psd)
    else:
        lu = A.factor()
    # a factorisation checked at construction (the backward error of a probe solve) is trusted;
    # one that was not has its first solve checked
    checked = [True] if getattr(lu, "checked", False) else []

    def solve(x):  # ARPACK's vector copied: it is solved in place
        return solve_fresh(np.array(x, dtype=float))

    def solve_fresh(x):  # x (ndof,) or (ndof, b), a C-contiguous array of ours: solved in place, no copy
        lu.solve_ordered(x.reshape(ndof, -1), check=not checked)
        checked.append(True)
        return x

    k = min(n, ndof - 2)
    ncv = ncv or min(ndof - 1, max(2 * k + 1, 20))

    def operator(matvec):
        return LinearOperator((ndof, ndof), matvec=matvec, dtype=float)

    how = "ARPACK"
    if symmetric and method == "block":
        # the block solver's inner product: B's (a mass), else that of A - sigma B where that
        # is positive definite (no negative pivot: buckling about a stable state)
        inner = "B" if psd else ("A" if lu.n_negative == 0 else None)
        out = None
        if inner is not None:
            out = _block_shift_invert(solve_fresh, Bc, ndof, k, inner, tol=tol, seed=seed, block=block, basis=basis,
                                      restarts=max_restarts, info=info)
        if out is not None:
            how = "block"
        elif inner is not None:
            how = "ARPACK (the block solver did not converge within its budget)"
    if how == "block":
        theta, vec = out
        lam = sigma + 1.0 / theta
    elif psd:
        out = _lanczos(solve_fresh, Bc, ndof, k, v0, tol=tol, least=ncv) if lanczos and method == "arpack" else None
        if out is not None:
            theta, vecT, steps = out
            lam = sigma + 1.0 / theta
            how = "Lanczos"
            if info is not None:
                info["solves"] = steps
        else:
            if lanczos and method == "arpack":
                how = "ARPACK (the Lanczos did not converge within its basis)"
            # mode 3, in the B inner product
            Bop = operator(Bproduct)
            lam, vec = eigsh(Bop, k=k, M=Bop, sigma=sigma, which="LM", v0=v0, tol=tol, ncv=ncv,
                             OPinv=operator(solve), mode="normal")
            # eigsh's A enters only through OPinv = (A - sigma B)^-1 in mode 3; the values it returns
            # are sigma + 1 / nu of the Lanczos Ritz values nu, whatever the first operand
    else:
        mu, vec = eigs(operator(lambda x: solve_fresh(Bproduct(x))), k=k, which="LM", v0=v0, tol=tol, ncv=ncv)
        keep = mu != 0
        mu, vec = mu[keep], vec[:, keep]
        lam = sigma + 1.0 / mu
        if np.all(np.abs(lam.imag) <= 1e-10 * np.maximum(np.abs(lam.real), 1e-300)):
            lam = lam.real
            # a real eigenvector comes out of ARPACK times an arbitrary complex phase: rotate it back
            phase = np.exp(-1j * np.angle(vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])]))
            vec = (vec * phase).real
            vec, dependent = _cluster_bases(lam, vec)
            if dependent and method == "arpack" and A.is_symmetric(1e-6) and B.is_symmetric(1e-6) \
                    and lu.n_negative == 0:
                # a multiple eigenvalue whose copies came out as one vector: the block solver, which
                # returns every copy, on the same factorisation (buckling of a round section)
                return eigen_pairs(A, B.symmetric_part(), n, sigma, tol=tol, seed=seed, symmetric=True,
                                   factorization=lu, semidefinite=False, method="block", block=block, basis=basis,
                                   max_restarts=max_restarts, info=info, ordered=ordered)
            if dependent:
                how += " (a multiple eigenvalue's copies returned with dependent vectors)"
    if info is not None:
        info["method"] = how
    if how != "Lanczos":
        vecT = np.ascontiguousarray(vec.T)  # one vector per row (ARPACK's are in Fortran's order: no copy)
        if ordered and not np.iscomplexobj(vecT):
            vecT *= _b_scale(vecT, Bc)[:, None]
    order = np.argsort(np.abs(lam - sigma), kind="stable")
    if np.any(order != np.arange(order.size)):
        lam, vecT = lam[order], vecT[order]
    if ordered:
        return lam, vecT
    vec = node_order_vectors(system, vecT)
    vec /= vec[largest_entries(vec.T), np.arange(vec.shape[1])]
    return lam, vec


def _b_scale(XT, Bc):
    """``1 / ||x||_B`` of real rows x (``1 / ||x||`` for a B-null row)."""
    m = np.einsum("ij,ji->i", XT, Bc @ XT.T)
    m = np.where(m > 0, m, np.einsum("ij,ij->i", XT, XT))
    return 1.0 / np.sqrt(m)


def node_order_vectors(system, XT):
    """Vectors given as rows (k, ndof) in the system's ordering as columns (ndof, k) in node order
    (a Fortran-ordered array: each row gathered along its length), the ties' slaves given their
    masters' values."""
    k = XT.shape[0]
    dof0 = system.dof0
    if XT.shape[1] == 6 * dof0.size and not np.any(dof0 % 6):
        # each node's six DOFs consecutive in the system's ordering: gathered six at a time (twice
        # as fast as one by one)
        out = np.take(XT.reshape(k, -1, 6), dof0 // 6, axis=1).reshape(k, -1)
    else:
        out = np.take(XT, system.node_order, axis=1)
    return system.expand_ties(out.T)


def largest_entries(XT):
    """Per row of XT (k, n), the index of its entry of largest magnitude (the first of equal
    ones): ``argmax(|x|)``, from the largest and the smallest entry (no array of magnitudes)."""
    rows = np.arange(XT.shape[0])
    if np.iscomplexobj(XT):
        return np.argmax(np.abs(XT), axis=1)
    hi, lo = np.argmax(XT, axis=1), np.argmin(XT, axis=1)
    a, b = np.abs(XT[rows, hi]), np.abs(XT[rows, lo])
    return np.where(a > b, hi, np.where(b > a, lo, np.minimum(hi, lo)))


# real eigenvalues closer than this, relative, are one multiple eigenvalue for _cluster_bases:
# ARPACK's copies of a double buckling load of a round column agree to 1e-13 (40 quadratic
# elements), distinct loads of a beam differ by far more; a mixture of two vectors whose values
# differ by this much is an eigenvector to the same relative accuracy
CLUSTER = 1e-8


def _cluster_bases(lam, vec):
    """Arnoldi's vectors of a multiple real eigenvalue are independent but not orthogonal (ARPACK
    measured: |cos| 0.84 between the two buckling modes of a round column): each cluster's are
    replaced by an orthonormal basis of their span (the SVD's left vectors), which are eigenvectors
    of that eigenvalue as well.  Returns (vectors, whether a cluster's vectors were dependent:
    their span smaller than the eigenvalue's multiplicity)."""
    order = np.argsort(lam, kind="stable")
    scale = max(float(np.max(np.abs(lam), initial=0.0)), 1e-300)
    dependent = False
    vec = np.array(vec)
    i = 0
    while i < order.size:
        j = i + 1
        while j < order.size and lam[order[j]] - lam[order[j - 1]] <= CLUSTER * max(abs(lam[order[j]]), 1e-12 * scale):
            j += 1
        if j - i > 1:
            idx = order[i:j]
            V = vec[:, idx] / np.linalg.norm(vec[:, idx], axis=0)
            U, S, _ = np.linalg.svd(V, full_matrices=False)
            dependent |= bool(S[-1] < 1e-6 * S[0])
            vec[:, idx] = U
        i = j
    return vec, dependent


def block_size(n: int) -> int:
    """The block solver's block size for ``n`` wanted eigenpairs: ceil(n / 4) between 6 and 12 --
    six holds a free beam's six rigid-body modes in one block; more vectors per block read the
    factors fewer times per vector but lower the Krylov polynomial's degree for the same basis
    (measured, benchmarks/eigen.py: 20 modes of 120,006 DOFs converge at a basis of 66 vectors in
    blocks of 6, of 96 in blocks of 12)."""
    return int(min(12, max(6, -(-int(n) // 4))))


def _block_shift_invert(solve, Bc, ndof, n, inner, tol=TOL, seed=0, block=None, basis=None,
                        restarts=BLOCK_RESTARTS, info=None):
    """The ``n`` largest-magnitude eigenpairs ``(theta, x)`` of ``OP = (A - sigma B)^-1 B`` by
    block Krylov iteration with full reorthogonalisation and thick restarts (a shifted block
    Lanczos in the spirit of Grimes, Lewis & Simon 1994), in the system's ordering; None where it
    cannot run (a space too small for its basis) or did not converge within ``restarts``.

    ``solve(X)``: ``X <- (A - sigma B)^-1 X`` in place for X (ndof, b) C-contiguous (one
    multi-column solve: the factors read once per block); ``Bc``: B as CSR.  ``inner``: the
    inner product ``<x, y> = x^T N y`` in which OP is self-adjoint, ``"B"`` (N = B, positive
    semi-definite: a mass) or ``"A"`` (N = A - sigma B, positive definite: buckling about a stable
    state).  Every vector of the basis is in the range of OP, ``w = OP v``, so ``N w = B v`` is
    known without a product with A: the ``"A"`` inner product is computed from products with B
    alone (a stiff column's A, EA / EI = 1e7, is never multiplied; ARPACK's mode 4 multiplies it
    and loses 4e-7).  With ``N V`` kept beside the basis V (``V^T N V = I``):

    1. start: ``V_0`` = OP of a random block, N-orthonormalised;
    2. per block: ``W = OP V_j`` (one solve of b columns), two passes of classical Gram-Schmidt
       in the N inner product (the first against ``V_j-1, V_j``, the blocks W couples to in exact
       arithmetic, the second against all of V: full reorthogonalisation by matrix products),
       ``W = V_j+1 R_j`` (the Gram matrix's eigendecomposition; directions below DEFLATE are
       replaced by fresh vectors: deflation of an invariant subspace);
    3. Rayleigh-Ritz: ``H = V^T N OP V`` (the Gram-Schmidt coefficients, symmetrised), ``H S =
       S Theta``; a Ritz pair's residual ``OP x - theta x = V_j+1 R_j s_j`` (s_j: the last block
       of s), converged where ``||R_j s_j|| <= tol |theta|`` -- ARPACK's test, in the N norm;
    4. where the basis reaches ``basis`` vectors: thick restart (Wu & Simon 2000) with the
       ``n + b`` wanted Ritz vectors, their coupling to ``V_j+1`` kept (``R_j S_j``);
    5. the converged vectors purified, ``x = OP (V s) / theta = V s + V_j+1 R_j s_j / theta``
       (Ericsson & Ruhe 1980: no component left in B's null space).

    A multiple eigenvalue (up to b copies) is found with all its copies and N-orthonormal vectors;
    ``info`` gets the solves (blocks), restarts, block size and basis cap."""
    rng = np.random.default_rng(seed)
    b = int(block or block_size(n))
    # B's rank is at most its nonzero rows (Bc None: B = I, a symmetric standard operator OP)
    rank = ndof if Bc is None else int(np.count_nonzero(np.diff(Bc.indptr)))
    m = int(basis or 2 * n + 8 * b)
    m = min(m, rank - b)
    if m < n + b:
        return None
    V = np.zeros((ndof, m + b), order="F")
    NV = np.zeros((ndof, m + b), order="F")
    H = np.zeros((m + b, m + b))
    scale = [0.0]

    def fresh(k):
        """k vectors OP r (random r: in OP's range) and their N products."""
        Z = np.ascontiguousarray(Bc @ rng.uniform(-1.0, 1.0, (ndof, k)))
        W = solve(Z.copy())
        return W, (Bc @ W if inner == "B" else Z)  # N OP r = B r for N = A - sigma B

    def against(W, NW, q, extra=None, lo=0):
        """W (and NW) N-orthogonal to V[:, :q] (and to the columns of extra = (Q, NQ)) by two
        passes of classical Gram-Schmidt, the first against V[:, lo:q] alone (the blocks that
        W = OP V_j couples to in exact arithmetic: V_j, V_j-1; after a restart the kept Ritz
        vectors too), the second, which takes out what round-off left, against all."""
        C = np.zeros((q, W.shape[1]))
        for first in (lo, 0):
            if q > first:
                D = NV[:, first:q].T @ W
                W -= V[:, first:q] @ D
                if NW is not None:
                    NW -= NV[:, first:q] @ D
                C[first:] += D
            if extra is not None and extra[0].shape[1]:
                E = extra[1].T @ W
                W -= extra[0] @ E
                if NW is not None:
                    NW -= extra[1] @ E
        return C

    def orthonormal(W, NW):
        """W = Q R with Q^T N Q = I by the eigendecomposition of the Gram matrix ``W^T N W =
        U g U^T`` (``Q = W U g^-1/2``), a second time where that matrix was ill-conditioned (the
        first pass leaves ``Q^T N Q - I`` of eps times its condition number); the directions with
        ``g`` below DEFLATE (relative) are dropped: Q has fewer columns, R as many rows."""
        R = np.eye(W.shape[1])
        small = (DEFLATE * scale[0]) ** 2
        for _ in range(2):
            G = W.T @ NW
            g, U = eigh(0.5 * (G + G.T))
            ok = g > small
            T = U[:, ok] / np.sqrt(g[ok])
            W, NW = W @ T, NW @ T
            R = (np.sqrt(g[ok])[:, None] * U[:, ok].T) @ R
            if not np.any(ok) or g[ok].min() >= 1e-3 * g.max():  # eps * 1e3: orthonormal to 1e-13
                break
            small = DEFLATE**2  # the second pass: g ~ 1
        return W, NW, R

    def new_block(W, NW, q):
        Q, NQ, R = orthonormal(W, NW)
        for _ in range(3):  # deflated directions: fresh vectors in their place
            k = b - Q.shape[1]
            if not k:
                return np.ascontiguousarray(Q), np.ascontiguousarray(NQ), R
            Wf, NWf = fresh(k)
            against(Wf, NWf if inner == "A" else None, q, (Q, NQ))
            if inner == "B":
                NWf = Bc @ Wf
            Qf, NQf, _ = orthonormal(Wf, NWf)
            Q, NQ = np.hstack([Q, Qf]), np.hstack([NQ, NQf])
            R = np.vstack([R, np.zeros((Qf.shape[1], R.shape[1]))])
        return None

    W, NW = fresh(b)
    G = W.T @ NW
    scale[0] = float(np.sqrt(max(np.max(np.abs(np.diag(G))), 1e-300)))
    blk = new_block(W, NW, 0)
    if blk is None:
        return None
    V[:, :b], NV[:, :b] = blk[0], blk[1]
    p, q, lo = 0, b, 0
    n_solves, n_restarts = 1, 0
    while True:
        P = np.ascontiguousarray(NV[:, p:q]) if inner == "B" else np.ascontiguousarray(Bc @ V[:, p:q])
        W = solve(P.copy())
        n_solves += 1
        NW = None if inner == "B" else P
        C = against(W, NW, q, lo=lo)
        if inner == "B":
            NW = Bc @ W
        H[:q, p:q] = C
        scale[0] = float(np.max(np.abs(H[:q, :q])))
        blk = new_block(W, NW, q)
        if blk is None:
            return None
        Qn, NQn, Rn = blk
        theta, S = eigh(0.5 * (H[:q, :q] + H[:q, :q].T))
        order = np.argsort(-np.abs(theta), kind="stable")
        theta, S = theta[order], S[:, order]
        resid = np.linalg.norm(Rn @ S[p:q], axis=0)
        conv = resid <= tol * np.abs(theta)
        if np.all(conv[:n]):
            w = slice(0, n)
            X = V[:, :q] @ S[:, w] + Qn @ ((Rn @ S[p:q, w]) / theta[w])  # purified: OP x / theta
            if info is not None:
                info.update(solves=n_solves, restarts=n_restarts, block=b, basis=m)
            return theta[w], X
        if q + b > m:  # thick restart: the wanted Ritz vectors kept
            if n_restarts >= restarts:
                return None
            n_restarts += 1
            k = min(q - b, n + b)
            Sk = S[:, :k]
            V[:, :k] = V[:, :q] @ Sk
            NV[:, :k] = NV[:, :q] @ Sk
            H[:] = 0.0
            H[:k, :k] = np.diag(theta[:k])
            H[k:k + b, :k] = Rn @ S[p:q, :k]
            p, q, lo = k, k + b, 0
        else:
            H[q:q + b, p:q] = Rn
            p, q, lo = q, q + b, p
        V[:, p:q], NV[:, p:q] = Qn, NQn


def _lanczos(solve, Bc, ndof, n, start, tol=TOL, basis=None, least=0, seed=0, first=None, copy=True):
    """The ``n`` largest-magnitude eigenpairs ``(theta, X^T)`` of ``OP = (A - sigma B)^-1 B`` for
    a symmetric A and a positive semi-definite B (a mass), by shift-invert Lanczos in the B inner
    product (Ericsson & Ruhe 1980) with full reorthogonalisation and no restart, in the system's
    ordering: theta (n,) by decreasing magnitude, ``X^T`` (n, ndof) C-ordered (one Ritz vector per
    row, B-orthonormal: normalised from the recurrence's own numbers, no product with B), and the
    count of solves; None where it did not converge within ``basis`` vectors (default
    :data:`LANCZOS_BASIS`) or met an invariant subspace holding fewer than n pairs (ARPACK then
    answers).

    ``solve(x)``: ``x <- (A - sigma B)^-1 x`` in place for a C-contiguous x (ndof,); ``Bc``: B as
    CSR, or None for B = I: then ``solve`` applies any symmetric operator OP (the standard form of
    buckling, :func:`gebeam.buckling._standard_pairs`) and the inner product is the Euclidean one;
    ``start``: ``B r`` of a random r (the first vector is ``OP r``: in OP's range, as ARPACK's
    ``dgetv0`` makes it); ``first``: ``OP r`` itself where the caller has it (``start`` is then
    not used; it is counted as a solve); ``copy=False``: ``solve`` leaves its argument as it is
    (no copy of a basis vector is made for it).  Step j, with ``v_j`` and ``B v_j`` kept (``V^T B V = I``):

    1. ``w = OP v_j`` (one solve of ``B v_j``), ``alpha_j = (B v_j)^T w``;
    2. ``w -= alpha_j v_j + beta_j v_j-1`` (the three-term recurrence), then one pass of classical
       Gram-Schmidt against the whole basis, ``h = (B V)^T w``, ``w -= V h`` (full
       reorthogonalisation: the recurrence leaves w B-orthogonal to V in exact arithmetic, so this
       pass only takes out round-off -- the second pass of CGS2, "twice is enough", Giraud et al.
       2005; with ``B V`` kept beside V, each step reads ``B V`` once and V once, as ARPACK's
       reads its basis two to four times (its DGKS test), and multiplies by B once, where
       ARPACK's multiplies two or three times); column j of the projection ``H = V^T B OP V``
       is ``h`` plus ``alpha_j`` and ``beta_j`` on its diagonal and above;
    3. ``beta_j+1 = ||w||_B``, ``v_j+1 = w / beta_j+1``;
    4. H symmetrised (:func:`_projection`) and diagonalised, ``H S = S Theta`` -- Rayleigh-Ritz on
       the projection as computed, not the tridiagonal of alpha and beta alone: the Gram-Schmidt's
       coefficients, of round-off size against the largest Ritz value, are not against the small
       ones (measured at 120,006 DOFs: the 20 frequencies' largest error 2.4e-10 with them, 8.7e-10
       without, ARPACK's 8.7e-10; errors against the block solver at tol 1e-14): a Ritz
       pair's residual is ``OP x - theta x = beta_j+1 s_j v_j+1`` (``s_j``: its vector's last
       entry), converged where ``beta_j+1 |s_j| <= tol max(|theta|, eps^(2/3))`` -- ARPACK's test
       (``dsconv``), at every step once the basis holds ``least`` vectors (the caller: ARPACK's
       ncv, the Krylov space that ARPACK's Lanczos builds before its first test) and n at least;
       the iteration stops at the first step where the n largest pass;
    5. the Ritz vectors ``X = V S`` (one matrix product) purified, ``x + beta_j+1 s_j v_j+1 /
       theta = OP x / theta`` (Ericsson & Ruhe 1980; ARPACK's ``dseupd`` does the same): no
       component left in B's null space.

    A multiple eigenvalue's copies after the first come out of round-off, amplified by OP, as
    they do in ARPACK's Lanczos: a Krylov space of a single start vector holds one direction of
    each eigenspace in exact arithmetic, and a test at the first step where n Ritz pairs pass can
    come before a copy has grown out of round-off (measured: a cantilever's second copy of its
    third bending frequency missing at 6 pairs asked and 13 vectors); so the test waits for
    ``least`` vectors, the space ARPACK accepts from its first Lanczos pass.  A Krylov space that
    becomes invariant before that (OP of low rank, as a geometric stiffness acting on a plane
    column's lateral DOFs alone) continues from a random direction in OP's range, B-orthogonal to
    it and coupled to nothing (ARPACK's ``dgetv0`` does the same); where none is left (OP's range
    exhausted) the pairs it holds are exact and are tested as they are."""
    tol = tol if tol > 0 else np.finfo(float).eps  # 0: machine precision, as ARPACK takes it
    # B's rank is at most its nonzero rows (Bc None: B = I, a symmetric standard operator OP)
    rank = ndof if Bc is None else int(np.count_nonzero(np.diff(Bc.indptr)))
    if basis is None:
        basis = LANCZOS_BASIS[0] * n + LANCZOS_BASIS[1]
    m = int(min(basis, rank - 1))
    if m <= n:
        return None
    V = np.empty((m + 1, ndof))  # the basis, one vector per row: V[:j].T @ h is one BLAS-2 call
    BV = V if Bc is None else np.empty((m + 1, ndof))  # B V, kept: BV[:j] @ w without a product with B
    H = np.zeros((m, m))  # column j: V^T B OP v_j, the recurrence's and the Gram-Schmidt's coefficients
    beta = np.zeros(m + 1)
    eps23 = np.finfo(float).eps ** (2.0 / 3.0)
    solves = 0  # beyond one a step: the fresh directions' solves
    w = solve(np.array(start, dtype=float)) if first is None else np.array(first, dtype=float)
    Bw = w if Bc is None else Bc @ w
    b = np.sqrt(max(float(w @ Bw), 0.0))
    if not b > 0.0:
        return None
    np.divide(w, b, out=V[0])
    if Bc is not None:
        np.divide(Bw, b, out=BV[0])
    for j in range(m):
        w = solve(BV[j].copy() if copy else BV[j])
        a = float(BV[j] @ w)
        w = daxpy(V[j], w, a=-a)  # w -= a v_j in place (no temporary)
        if j:
            w = daxpy(V[j - 1], w, a=-beta[j])
        h = BV[:j + 1] @ w  # V^T B w (B symmetric)
        w = dgemv(-1.0, V[:j + 1].T, h, 1.0, w, overwrite_y=True)  # w -= V^T h in place
        h[j] += a
        if j:
            h[j - 1] += beta[j]
        H[:j + 1, j] = h
        Bw = w if Bc is None else Bc @ w
        b = np.sqrt(max(float(w @ Bw), 0.0))
        beta[j + 1] = b
        if j + 1 < max(n, least):
            if b > DEFLATE * np.abs(H[:j + 1, :j + 1]).max():
                np.divide(w, b, out=V[j + 1])
                if Bc is not None:
                    np.divide(Bw, b, out=BV[j + 1])
                continue
            # an invariant Krylov space: on from a fresh direction (the docstring's last paragraph)
            solves += 1
            if _fresh_direction(solve, Bc, V, BV, j + 1, np.random.default_rng(seed + j)):
                beta[j + 1] = 0.0
                continue
            if j + 1 < n:  # OP's range holds fewer than n pairs
                return None
            b = beta[j + 1] = 0.0  # the basis spans OP's range: its pairs are exact
        theta, S = eigh(_projection(H[:j + 1, :j + 1], beta[1:j + 1]))
        order = np.argsort(-np.abs(theta), kind="stable")[:n]
        theta, S = theta[order], S[:, order]
        conv = b * np.abs(S[j]) <= tol * np.maximum(np.abs(theta), eps23)
        if np.all(conv):
            # the Ritz vectors x = V s purified, x + c w = OP x / theta (c = s_j / theta, w = beta_j+1
            # v_j+1), B-normalised: w is B-orthogonal to V, so ||x + c w||_B^2 = 1 + (c beta_j+1)^2
            # (1 + tol^2 at most); the scale folded into S and c, the purification a rank-one update
            c = S[j] / theta
            scale = 1.0 / np.sqrt(1.0 + (c * b) ** 2)
            XT = (S * scale).T @ V[:j + 1]  # (n, ndof): one Ritz vector per row
            XT = dger(1.0, w, c * scale, a=XT.T, overwrite_a=True).T  # XT += (c scale) w^T, in place (XT.T: Fortran)
            return theta, XT, j + 2 + solves  # solves: the start, j + 1 steps and the fresh directions
        if not b > DEFLATE * np.abs(theta).max():
            return None
        np.divide(w, b, out=V[j + 1])
        if Bc is not None:
            np.divide(Bw, b, out=BV[j + 1])
    return None


def _fresh_direction(solve, Bc, V, BV, k, rng) -> bool:
    """``V[k]`` (and ``BV[k]``) <- a random direction in OP's range (``OP r = solve(B r)``),
    B-orthogonal to ``V[:k]`` by two Gram-Schmidt passes ("twice is enough") and B-normalised;
    False where nothing is left of it (relative 1e-8: OP's range is spanned by ``V[:k]``)."""
    r = rng.uniform(-1.0, 1.0, V.shape[1])
    w = solve(r if Bc is None else Bc @ r)
    size = np.sqrt(max(float(w @ (w if Bc is None else Bc @ w)), 0.0))
    for _ in range(2):
        w -= V[:k].T @ (BV[:k] @ w)
    Bw = w if Bc is None else Bc @ w
    b = np.sqrt(max(float(w @ Bw), 0.0))
    if not b > 1e-8 * size:
        return False
    np.divide(w, b, out=V[k])
    if Bc is not None:
        np.divide(Bw, b, out=BV[k])
    return True


def _projection(U, beta):
    """The symmetric projection ``V^T B OP V`` of the Lanczos: the upper triangle from the columns
    U (the recurrence's ``alpha_j``, ``beta_j`` plus the Gram-Schmidt's coefficients), the
    coupling of ``v_j`` and ``v_j+1`` the mean of ``U[j, j+1]`` and the norm ``beta_j+1`` (equal in
    exact arithmetic)."""
    T = np.triu(U)
    T += np.triu(U, 1).T
    k = np.arange(U.shape[0] - 1)
    T[k + 1, k] = T[k, k + 1] = 0.5 * (U[k, k + 1] + beta)  # beta[k] = ||w||_B after step k
    return T


def _semidefinite(B: SystemMatrix, x) -> bool:
    """Whether the symmetric B is positive semi-definite, as a mass matrix is: its diagonal blocks
    (the nodes' own) have no negative eigenvalue and ``x^T B x >= 0`` for a positive vector --
    necessary conditions, enough to tell a mass (a sum of element masses, each semi-definite)
    from a geometric stiffness, whose diagonal blocks are indefinite."""
    bw = B.system.block_bandwidth
    D = B.blocks[:, bw]
    if D.size and np.linalg.eigvalsh(0.5 * (D + np.swapaxes(D, -1, -2))).min() < -1e-12 * max(np.abs(D).max(), 1e-300):
        return False
    return float(np.dot(x, B.ordered_csr() @ x)) >= 0.0


def quadratic_pairs(K: SystemMatrix, C: SystemMatrix | None, M: SystemMatrix, n: int, sigma: float | complex = 0.0,
                    tol: float = 0.0, seed: int = 0, ncv: int | None = None, start=None):
    """The ``n`` eigenpairs of the quadratic problem ``(K + s C + s^2 M) phi = 0`` nearest the real
    shift ``sigma``, sorted by distance from it: (values s (n,) complex, vectors (ndof, n) complex
    in node order, each scaled to unit largest entry).

    The first-order (state-space) form ``A z = s B z``, ``z = [phi; s phi]``, ``A = [[0, I],
    [-K, -C]]``, ``B = [[I, 0], [0, M]]`` (Tisseur & Meerbergen 2001, sec. 3.4), by shift-invert
    as in :func:`eigen_pairs`: ``OP = (A - sigma B)^-1 B`` applied to ``[b1; b2]`` is ``x = -(K +
    sigma C + sigma^2 M)^-1 (M b2 + (C + sigma M) b1)``, ``y = b1 + sigma x`` -- one kept
    :class:`~gebeam.linalg.Factorization` of ``K + sigma C + sigma^2 M``, a combination of
    system matrices, so the band factorisation serves as it does for the linear problem.  The
    rows of C and M on fixed DOFs are zero, so OP is nilpotent there (``mu = 0``: never among the
    largest).  ``C = None``: no velocity operator.  A real problem's complex eigenvalues come in
    conjugate pairs; both are returned.  A complex ``sigma`` (the modes near a frequency omega:
    ``sigma = i omega``) is factorised by SuperLU instead (the band factorisation is real).
    ``start``: displacement shapes (ndof, k) to start the
    Arnoldi iteration from (their sum), e.g. the modes of a nearby problem in a sweep."""
    ndof = K.shape[0]
    n = int(n)
    if not 1 <= n < 2 * ndof - 1:
        raise ValueError(f"the number of eigenpairs must be between 1 and {2 * ndof - 2}, got {n}")
    complex_shift = np.iscomplexobj(sigma) and np.imag(sigma) != 0.0
    sigma = complex(sigma) if complex_shift else float(np.real(sigma))
    Mcsr = M.tocsr()
    free = np.ones(ndof)
    free[np.asarray(K.system.fixed_by_node).reshape(-1)] = 0.0
    Ccsr = C.tocsr() if C is not None else None
    CsM = (Ccsr + sigma * Mcsr) if Ccsr is not None else sigma * Mcsr
    if complex_shift:
        # a complex shift (modes near a frequency, s = i omega): K + sigma C + sigma^2 M is complex,
        # which the band factorisation does not hold; SuperLU factorises it (node order)
        from scipy.sparse.linalg import splu

        Kc = K.tocsr()
        A = (Kc + (sigma * Ccsr if Ccsr is not None else 0 * Kc) + (sigma * sigma) * Mcsr).tocsc()
        slu = splu(A)

        def solve(b, check):
            return slu.solve(b.astype(complex))
    else:
        A = K
        if C is not None and sigma:
            A = A + sigma * C
        if sigma:
            A = A + (sigma * sigma) * M
        lu = A.factor()

        def solve(b, check):
            return lu.solve(b, check=check)

    checked = []

    def op(z):
        b1, b2 = z[:ndof] * free, z[ndof:]
        x = -solve(Mcsr @ b2 + CsM @ b1, not checked)  # the first solve checked
        checked.append(True)
        return np.concatenate([x, b1 + sigma * x])

    OP = LinearOperator((2 * ndof, 2 * ndof), matvec=op, dtype=complex if complex_shift else float)
    rng = np.random.default_rng(seed)
    v0 = np.concatenate([free * rng.uniform(0.5, 1.5, ndof), Mcsr @ rng.uniform(0.5, 1.5, ndof)])
    if start is not None:  # the nearby modes' displacements, the velocities of a random start
        x0 = np.real(np.asarray(start).reshape(ndof, -1)).sum(axis=1) * free
        if np.any(x0):
            v0[:ndof] = x0 / np.abs(x0).max()
    k = min(n, 2 * ndof - 2)
    ncv = ncv or min(2 * ndof - 1, max(2 * k + 1, 20))
    mu, vec = eigs(OP, k=k, which="LM", v0=v0, tol=tol, ncv=ncv)
    keep = mu != 0
    mu, vec = mu[keep], vec[:ndof, keep]
    s = sigma + 1.0 / mu
    order = np.argsort(np.abs(s - sigma), kind="stable")
    s, vec = s[order], vec[:, order]
    big = vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])]
    return s, vec / big
