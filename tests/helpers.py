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


def read_xdmf(xmf):
    """Every step of an XDMF file through VTK's XDMF reader: [(t, points, point data, cell data,
    cell types)], read in a shuffled order (the reader caches geometry between steps)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
    from vtkmodules.vtkIOXdmf2 import vtkXdmfReader

    reader = vtkXdmfReader()
    reader.SetFileName(str(xmf))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    out = [None] * len(times)
    for k in np.random.default_rng(0).permutation(len(times)):
        reader.UpdateTimeStep(times[k])
        d = reader.GetOutputDataObject(0)
        pd, cd = d.GetPointData(), d.GetCellData()
        out[k] = (times[k], vtk_to_numpy(d.GetPoints().GetData()).copy(),
                  {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)).copy() for i in range(pd.GetNumberOfArrays())},
                  {cd.GetArrayName(i): vtk_to_numpy(cd.GetArray(i)).copy() for i in range(cd.GetNumberOfArrays())},
                  [d.GetCellType(i) for i in range(d.GetNumberOfCells())],
                  [[d.GetCell(i).GetPointId(j) for j in range(d.GetCell(i).GetNumberOfPoints())]
                   for i in range(d.GetNumberOfCells())])
    return out
