"""ParaView export: a ``.pvd`` time series of ``.vtu`` unstructured grids (VTK XML, ASCII).

Each stored step is one ``.vtu`` file with the beam in its current configuration:

* cells: the elements as line cells, ``VTK_LINE`` for 2-node, ``VTK_QUADRATIC_EDGE`` for 3-node
  and ``VTK_LAGRANGE_CURVE`` for 4-node elements (VTK's node order: both ends, then the interior);
* point data: ``displacement``, ``velocity``, ``angular_velocity`` (spatial), and the section
  triad ``t1``, ``t2``, ``t3`` (t3 the section normal, t1 and t2 in the cross-section);
* cell data (when the run kept section results), averaged over the element's Gauss points:
  ``force`` and ``moment`` (spatial resultants n, m), ``force_material`` and ``moment_material``
  (N, M in the section frame), ``strain`` (Gamma: shear 1, shear 2, axial) and ``curvature``
  (K - K0: bending 1, bending 2, torsion); ``element`` is the element index.

Numbers are written with 17 significant digits, so they read back exactly.

>>> import gebeam as gb, tempfile
>>> from gebeam.io.vtk import export_vtk
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
>>> pvd = export_vtk(gb.solve_dynamic(model, t_end=0.2, dt=0.1), tempfile.mkdtemp())
>>> pvd.name, len(list(pvd.parent.glob("*.vtu")))
('result.pvd', 3)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import so3

__all__ = ["export_vtk", "VTK_CELL_TYPES"]

VTK_CELL_TYPES = {1: 3, 2: 21, 3: 68}  # element order -> VTK_LINE, VTK_QUADRATIC_EDGE, VTK_LAGRANGE_CURVE


def _vtk_order(order: int) -> np.ndarray:
    """Position in our element connectivity (nodes along the element) of each VTK cell point."""
    return np.r_[0, order, np.arange(1, order)]


def _array(name, values, ncomp):
    values = np.ascontiguousarray(values, dtype=float).reshape(-1)
    body = " ".join(repr(float(v)) for v in values)
    return (f'        <DataArray type="Float64" Name="{name}" NumberOfComponents="{ncomp}" '
            f'format="ascii">\n          {body}\n        </DataArray>\n')


def _int_array(name, values, dtype="Int64"):
    body = " ".join(str(int(v)) for v in np.asarray(values).reshape(-1))
    return (f'        <DataArray type="{dtype}" Name="{name}" format="ascii">\n          {body}\n'
            '        </DataArray>\n')


def _cells(result):
    """(connectivity, offsets, types, element ids) of all elements, group by group."""
    elements = result.info.get("group_elements")
    if elements is None:  # one group: elements in order
        elements, start = [], 0
        for c in result.conn:
            elements.append(np.arange(start, start + c.shape[0]))
            start += c.shape[0]
    conn, offsets, types, ids = [], [], [], []
    end = 0
    for c, e in zip(result.conn, elements):
        order = c.shape[1] - 1
        if order not in VTK_CELL_TYPES:
            raise ValueError(f"no VTK cell for elements of order {order}")
        cc = np.asarray(c)[:, _vtk_order(order)]
        conn.append(cc.reshape(-1))
        offsets.append(end + (order + 1) * np.arange(1, cc.shape[0] + 1))
        end += cc.size
        types.append(np.full(cc.shape[0], VTK_CELL_TYPES[order]))
        ids.append(np.asarray(e))
    return np.concatenate(conn), np.concatenate(offsets), np.concatenate(types), np.concatenate(ids)


def _cell_means(result, k, ids):
    """Gauss-point averages (n_cells, 6) of the section arrays of step k, in cell order."""
    out = {}
    for key in ("strain", "stress", "stress_spatial"):
        if key not in result.data:
            return {}
        arr = np.asarray(result.data[key][k])[ids]  # (n_cells, nq_max, 6), NaN past a group's nq
        used = ~np.isnan(arr[..., 0])
        out[key] = np.where(used[..., None], arr, 0.0).sum(axis=1) / used.sum(axis=1)[:, None]
    return out


def export_vtk(result, directory, name: str = "result", overwrite: bool = False, progress: bool = False) -> Path:
    """Write ``result`` as ``directory/name.pvd`` with one ``name_NNNNN.vtu`` per stored step;
    returns the path of the ``.pvd``.  Raises :class:`FileExistsError` if that ``.pvd`` exists
    and ``overwrite`` is false; the ``.pvd`` is written last (under a temporary name, then renamed),
    so a half-finished export never looks complete.  ``progress``: count the steps on a
    :func:`gebeam.progress.bar` (stderr, when it is a terminal)."""
    from ..progress import iterate

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    pvd = directory / f"{name}.pvd"
    if pvd.exists() and not overwrite:
        raise FileExistsError(f"{pvd}: exists (use overwrite to replace it)")
    conn, offsets, types, ids = _cells(result)
    X = np.asarray(result.X)
    t = np.asarray(result.t)
    x, v, q = (np.asarray(result.data[k]) for k in ("x", "v", "q"))
    omega = np.asarray(result.data["omega"])
    width = max(5, len(str(len(t) - 1)))
    cells_xml = ('      <Cells>\n' + _int_array("connectivity", conn) + _int_array("offsets", offsets)
                 + _int_array("types", types, "UInt8") + '      </Cells>\n')
    entries = []
    # buckling modes and the critical modes of a path: the same arrays on every step, for
    # ParaView's Warp By Vector (mode_N: displacements, mode_N_rotation: rotation increments)
    modes = "".join(_array(f"mode_{i + 1}", np.asarray(cp["mode"])[:, :3], 3)
                    + _array(f"mode_{i + 1}_rotation", np.asarray(cp["mode"])[:, 3:], 3)
                    for i, cp in enumerate(cp if isinstance(cp, dict) else cp.as_dict()
                                           for cp in result.info.get("critical_points") or []))
    for k in iterate(range(len(t)), "VTK export", unit="step", enabled=progress):
        R = so3.quat_to_matrix(q[k])
        point = (_array("displacement", x[k] - X, 3) + modes + _array("velocity", v[k], 3)
                 + _array("angular_velocity", omega[k], 3)
                 + "".join(_array(f"t{i + 1}", R[:, :, i], 3) for i in range(3)))
        means = _cell_means(result, k, ids)
        cell = _int_array("element", ids)
        if means:
            cell += (_array("force", means["stress_spatial"][:, :3], 3)
                     + _array("moment", means["stress_spatial"][:, 3:], 3)
                     + _array("force_material", means["stress"][:, :3], 3)
                     + _array("moment_material", means["stress"][:, 3:], 3)
                     + _array("strain", means["strain"][:, :3], 3)
                     + _array("curvature", means["strain"][:, 3:], 3))
        fname = f"{name}_{k:0{width}d}.vtu"
        text = ('<?xml version="1.0"?>\n'
                '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">\n'
                '  <UnstructuredGrid>\n'
                f'    <Piece NumberOfPoints="{X.shape[0]}" NumberOfCells="{ids.size}">\n'
                f'      <Points>\n{_array("Points", x[k], 3)}      </Points>\n'
                f'{cells_xml}'
                f'      <PointData Vectors="displacement">\n{point}      </PointData>\n'
                f'      <CellData>\n{cell}      </CellData>\n'
                '    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n')
        (directory / fname).write_text(text)
        entries.append(f'    <DataSet timestep="{float(t[k])!r}" group="" part="0" file="{fname}"/>\n')
    tmp = directory / f".{name}.pvd.tmp"
    tmp.write_text('<?xml version="1.0"?>\n'
                   '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                   '  <Collection>\n' + "".join(entries) + '  </Collection>\n</VTKFile>\n')
    os.replace(tmp, pvd)
    return pvd
