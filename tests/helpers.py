"""Shared helpers of the test suite: dense views of the tangent, finite differences."""

from __future__ import annotations

import numpy as np

from gebeam.system import System


def dense_tangent(system: System) -> np.ndarray:
    """The assembled tangent as a dense matrix in node order (rows/cols 6*node + k)."""
    return system.tangent_matrix().toarray()


def residual_nodes(system: System) -> np.ndarray:
    return system.residual_by_node().reshape(-1).copy()


def fd_tangent(system: System, state, evaluate, eps=1e-6):
    """Central differences of ``evaluate(state) -> residual (node order)`` over nodal increments."""
    n = system.n_nodes
    cols = []
    for j in range(6 * n):
        rs = []
        for s in (+1.0, -1.0):
            st = state.copy()
            dx = np.zeros((n, 6))
            dx.reshape(-1)[j] = s * eps
            system.update(st, dx)
            rs.append(evaluate(st))
        cols.append((rs[0] - rs[1]) / (2 * eps))
    return np.array(cols).T


def linear_modes(model, dofs_of_interest):
    """Eigenpairs of the linearised system on the free DOFs among ``dofs_of_interest`` (node
    order): the generalised eigenproblem of the stiffness and the mass at the reference state
    (System.stiffness, System.mass), dense."""
    from scipy.linalg import eig

    system = System(model.discretize())
    st = system.initial_state()
    K = system.stiffness(st).tocsr().toarray()
    M = system.mass(st).tocsr().toarray()
    free = np.nonzero(dofs_of_interest & ~system.fixed[(system.dof0[:, None] + np.arange(6)).reshape(-1)])[0]
    w2, V = eig(K[np.ix_(free, free)], M[np.ix_(free, free)])
    order = np.argsort(w2.real)
    return np.sqrt(w2.real[order]), V[:, order].real, free, system
