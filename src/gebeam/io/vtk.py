"""ParaView export: an XDMF time series that points into the results file (the default), or a
``.pvd`` series of ``.vtu`` files (VTK XML, binary and zlib-compressed, or ASCII).

Three formats (``export_vtk(..., format=...)``, ``gebeam export --vtk DIR --format ...``):

``xdmf`` (default)
    ``DIR/NAME.xmf`` (XDMF 2, a temporal collection) whose heavy data are the datasets of the
    HDF5 results file itself, step by step through hyperslabs: nothing stored there is copied.
    A small ``DIR/NAME.xdmf.h5`` beside it holds what the results file does not: the cells, the
    reference positions (the displacement is the XDMF function ``x - X``) and the section triads
    as float32 (9 numbers per node and step, what ParaView draws in). Exporting costs a few
    per cent of the run that made the results (``python -m benchmarks export``); the ``.xmf``
    needs the results file where it was (the path is stored relative to ``DIR``).  A result held
    in memory (not read from a results file) has its fields written into ``NAME.xdmf.h5`` too, with
    HDF5's shuffle and deflate filters.  Open it in ParaView with the "XDMF Reader".
``vtu``
    ``DIR/NAME.pvd`` with one ``NAME_NNNNN.vtu`` per stored step: VTK XML with the arrays in
    appended raw binary (no base64), each compressed with zlib, float64 as computed (it reads
    back to the bit).  Self-contained, read by every VTK reader (ParaView, PyVista, meshio),
    but compressing costs more than the run itself at 10,000 elements.
``ascii``
    The same ``.pvd``/``.vtu`` layout in ASCII (17 significant digits): gebeam's former format.

Contents of each step (all formats):

* cells: the elements as line cells: ``.vtu`` writes ``VTK_LINE``, ``VTK_QUADRATIC_EDGE`` and
  ``VTK_LAGRANGE_CURVE`` for 2-, 3- and 4-node elements (VTK's node order: both ends, then the
  interior); XDMF writes a ``Mixed`` topology of ``Polyline`` (2 and 4 nodes, in order along the
  element) and ``Edge_3`` cells, in the order of the global element index;
* point data: ``displacement``, ``velocity``, ``angular_velocity`` (spatial), and the section
  triad ``t1``, ``t2``, ``t3`` (t3 the section normal, t1 and t2 in the cross-section);
* cell data (when the run kept section results): ``force`` and ``moment`` (spatial resultants
  n, m), ``force_material`` and ``moment_material`` (N, M in the section frame), ``strain``
  (Gamma: shear 1, shear 2, axial) and ``curvature`` (K - K0: bending 1, bending 2, torsion);
  ``element`` is the element index.  ``.vtu`` writes the mean over the element's Gauss points;
  XDMF points at the Gauss-point values: one array each where elements have one Gauss point,
  else ``force_gp1``, ``force_gp2``, ... (NaN past an element's own Gauss points).

>>> import gebeam as gb, tempfile
>>> from gebeam.io.vtk import export_vtk
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
>>> res = gb.solve_dynamic(model, t_end=0.2, dt=0.1)
>>> pvd = export_vtk(res, tempfile.mkdtemp(), format="vtu")
>>> pvd.name, len(list(pvd.parent.glob("*.vtu")))
('result.pvd', 3)
>>> export_vtk(res, tempfile.mkdtemp()).name  # xdmf
'result.xmf'
"""

from __future__ import annotations

import os
import tempfile
import zlib
from pathlib import Path

import numpy as np

from .. import so3

__all__ = ["export_vtk", "VTK_CELL_TYPES", "FORMATS"]

FORMATS = ("xdmf", "vtu", "ascii")
VTK_CELL_TYPES = {1: 3, 2: 21, 3: 68}  # element order -> VTK_LINE, VTK_QUADRATIC_EDGE, VTK_LAGRANGE_CURVE
CELL_FIELDS = (("force", "stress_spatial", 0), ("moment", "stress_spatial", 3),
               ("force_material", "stress", 0), ("moment_material", "stress", 3),
               ("strain", "strain", 0), ("curvature", "strain", 3))
SECTION_KEYS = ("strain", "stress", "stress_spatial")
_ZLIB_LEVEL = 1  # floats compress about equally at every level (measured: 0.57 at 1 and at 6), 1 is fastest


def _vtk_order(order: int) -> np.ndarray:
    """Position in our element connectivity (nodes along the element) of each VTK cell point."""
    return np.r_[0, order, np.arange(1, order)]


def _group_elements(result):
    elements = result.info.get("group_elements")
    if elements is None:  # one group after the other: elements in order
        elements, start = [], 0
        for c in result.conn:
            elements.append(np.arange(start, start + c.shape[0]))
            start += c.shape[0]
    return [np.asarray(e) for e in elements]


def _cells(result):
    """(connectivity, offsets, types, element ids) of all elements, group by group."""
    conn, offsets, types, ids = [], [], [], []
    end = 0
    for c, e in zip(result.conn, _group_elements(result)):
        order = c.shape[1] - 1
        if order not in VTK_CELL_TYPES:
            raise ValueError(f"no VTK cell for elements of order {order}")
        cc = np.asarray(c)[:, _vtk_order(order)]
        conn.append(cc.reshape(-1))
        offsets.append(end + (order + 1) * np.arange(1, cc.shape[0] + 1))
        end += cc.size
        types.append(np.full(cc.shape[0], VTK_CELL_TYPES[order]))
        ids.append(e)
    return np.concatenate(conn), np.concatenate(offsets), np.concatenate(types), np.concatenate(ids)


def _cell_means(result, k, ids):
    """Gauss-point averages (n_cells, 6) of the section arrays of step k, in cell order."""
    out = {}
    for key in SECTION_KEYS:
        if key not in result.data:
            return {}
        arr = np.asarray(result.data[key][k])[ids]  # (n_cells, nq_max, 6), NaN past a group's nq
        used = ~np.isnan(arr[..., 0])
        out[key] = np.where(used[..., None], arr, 0.0).sum(axis=1) / used.sum(axis=1)[:, None]
    return out


def _modes(result) -> dict:
    """Buckling modes and the critical modes of a path: the same arrays on every step, for
    ParaView's Warp By Vector (``mode_N``: displacements, ``mode_N_rotation``: rotation increments)."""
    out = {}
    for i, cp in enumerate(result.info.get("critical_points") or []):
        mode = np.asarray((cp if isinstance(cp, dict) else cp.as_dict())["mode"], dtype=np.float64)
        out[f"mode_{i + 1}"], out[f"mode_{i + 1}_rotation"] = mode[:, :3], mode[:, 3:]
    return out


def _step_arrays(result, k, X, ids, modes):
    """(point arrays, cell arrays) of stored step k, {name: (n, 3)} each (cells: also ``element``)."""
    x = np.asarray(result.data["x"][k])
    R = so3.quat_to_matrix(np.asarray(result.data["q"][k]))
    point = {"displacement": x - X, **modes, "velocity": np.asarray(result.data["v"][k]),
             "angular_velocity": np.asarray(result.data["omega"][k]),
             **{f"t{i + 1}": R[:, :, i] for i in range(3)}}
    cell = {"element": ids}
    means = _cell_means(result, k, ids)
    for name, key, c in CELL_FIELDS if means else ():
        cell[name] = means[key][:, c:c + 3]
    return x, point, cell


def _check_target(directory, final: Path, overwrite: bool):
    directory.mkdir(parents=True, exist_ok=True)
    if final.exists() and not overwrite:
        raise FileExistsError(f"{final}: exists (use overwrite to replace it)")


def export_vtk(result, directory, name: str = "result", overwrite: bool = False, format: str = "xdmf",
               progress: bool = False) -> Path:
    """Write ``result`` for ParaView into ``directory`` in ``format`` (``"xdmf"``: ``name.xmf``
    and ``name.xdmf.h5``; ``"vtu"`` or ``"ascii"``: ``name.pvd`` and one ``name_NNNNN.vtu`` per stored
    step); returns the path of the ``.xmf`` or ``.pvd``.  Raises :class:`FileExistsError` if that
    file exists and ``overwrite`` is false.  It is written last (under a temporary name, then
    renamed), so a half-finished export never looks complete.  ``progress``: count the steps on a
    :func:`gebeam.progress.bar` (stderr, when it is a terminal)."""
    if format not in FORMATS:
        raise ValueError(f"unknown format {format!r}; choose from {', '.join(FORMATS)}")
    directory = Path(directory)
    if format == "xdmf":
        return _export_xdmf(result, directory, name, overwrite, progress)
    return _export_vtu(result, directory, name, overwrite, progress, binary=format == "vtu")


# ---------------------------------------------------------------------------------------- .vtu
def _ascii_array(name, values, ncomp, vtk_type):
    values = np.asarray(values).reshape(-1)
    body = " ".join(repr(float(v)) for v in values) if vtk_type.startswith("Float") else \
        " ".join(str(int(v)) for v in values)
    comps = f' NumberOfComponents="{ncomp}"' if ncomp else ""
    return (f'        <DataArray type="{vtk_type}" Name="{name}"{comps} format="ascii">\n          {body}\n'
            '        </DataArray>\n')


def _zlib_block(values) -> bytes:
    """An array in VTK's compressed appended layout (UInt64 header): one block of the whole
    array, [1, raw size, raw size, compressed size] then the zlib stream."""
    raw = np.ascontiguousarray(values).tobytes()
    packed = zlib.compress(raw, _ZLIB_LEVEL)
    return np.array([1, len(raw), len(raw), len(packed)], dtype="<u8").tobytes() + packed


class _Appended:
    """The arrays of one ``.vtu`` in appended raw binary: their XML elements and the data block."""

    def __init__(self):
        self.blocks, self.offset = [], 0

    def array(self, name, values, ncomp, vtk_type, block=None):
        block = _zlib_block(values) if block is None else block
        comps = f' NumberOfComponents="{ncomp}"' if ncomp else ""
        xml = (f'        <DataArray type="{vtk_type}" Name="{name}"{comps} format="appended" '
               f'offset="{self.offset}"/>\n')
        self.blocks.append(block)
        self.offset += len(block)
        return xml


_INT_TYPES = {"connectivity": ("Int64", "<i8"), "offsets": ("Int64", "<i8"), "types": ("UInt8", "u1"),
              "element": ("Int64", "<i8")}


def _export_vtu(result, directory, name, overwrite, progress, binary):
    from ..progress import iterate

    pvd = directory / f"{name}.pvd"
    _check_target(directory, pvd, overwrite)
    conn, offsets, types, ids = _cells(result)
    ints = {"connectivity": conn, "offsets": offsets, "types": types, "element": ids}
    ints = {k: np.asarray(v, dtype=_INT_TYPES[k][1]) for k, v in ints.items()}
    constant = {k: _zlib_block(v) for k, v in ints.items()} if binary else {}  # compressed once
    X = np.asarray(result.X)
    t = np.asarray(result.t)
    width = max(5, len(str(len(t) - 1)))
    header = ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian"'
              + (' header_type="UInt64" compressor="vtkZLibDataCompressor"' if binary else "") + '>\n'
              '  <UnstructuredGrid>\n'
              f'    <Piece NumberOfPoints="{X.shape[0]}" NumberOfCells="{ids.size}">\n')
    entries = []
    modes = _modes(result)
    for k in iterate(range(len(t)), "VTK export", unit="step", enabled=progress):
        x, point, cell = _step_arrays(result, k, X, ids, modes)
        if binary:
            app = _Appended()

            def arr(nm, v, ncomp=3, app=app):
                if nm in ints:
                    return app.array(nm, None, None, _INT_TYPES[nm][0], constant[nm])
                return app.array(nm, np.asarray(v, dtype="<f8"), ncomp, "Float64")
        else:
            def arr(nm, v, ncomp=3):
                if nm in ints:
                    return _ascii_array(nm, ints[nm], None, _INT_TYPES[nm][0])
                return _ascii_array(nm, v, ncomp, "Float64")
        body = (f'      <Points>\n{arr("Points", x)}      </Points>\n      <Cells>\n'
                + "".join(arr(nm, None) for nm in ("connectivity", "offsets", "types")) + '      </Cells>\n'
                '      <PointData Vectors="displacement">\n'
                + "".join(arr(nm, v) for nm, v in point.items()) + '      </PointData>\n      <CellData>\n'
                + "".join(arr(nm, v) for nm, v in cell.items()) + '      </CellData>\n'
                '    </Piece>\n  </UnstructuredGrid>\n')
        fname = f"{name}_{k:0{width}d}.vtu"
        with open(directory / fname, "wb") as fh:
            fh.write((header + body).encode())
            if binary:
                fh.write(b'  <AppendedData encoding="raw">\n   _')
                for block in app.blocks:
                    fh.write(block)
                fh.write(b'\n  </AppendedData>\n')
            fh.write(b'</VTKFile>\n')
        entries.append(f'    <DataSet timestep="{float(t[k])!r}" group="" part="0" file="{fname}"/>\n')
    tmp = directory / f".{name}.pvd.tmp"
    tmp.write_text('<?xml version="1.0"?>\n'
                   '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                   '  <Collection>\n' + "".join(entries) + '  </Collection>\n</VTKFile>\n')
    os.replace(tmp, pvd)
    return pvd


# ---------------------------------------------------------------------------------------- XDMF
XDMF_POLYLINE, XDMF_EDGE_3 = 2, 34  # XDMF 2 cell type ids of the Mixed topology


def _mixed_topology(result):
    """XDMF 'Mixed' connectivity of all elements in global element order: per element its type,
    for a polyline the node count, then its nodes (Edge_3: both ends, then the middle)."""
    groups = list(zip(result.conn, _group_elements(result)))
    ne = sum(e.size for _, e in groups)
    rows = [None] * len(groups)
    length = np.zeros(ne, dtype=np.int64)
    for g, (c, e) in enumerate(groups):
        c = np.asarray(c, dtype=np.int64)
        order = c.shape[1] - 1
        if order == 2:
            row = np.column_stack([np.full(len(c), XDMF_EDGE_3), c[:, _vtk_order(2)]])
        elif order in (1, 3):
            row = np.column_stack([np.full(len(c), XDMF_POLYLINE), np.full(len(c), order + 1), c])
        else:
            raise ValueError(f"no XDMF cell for elements of order {order}")
        rows[g] = row
        length[e] = row.shape[1]
    start = np.concatenate([[0], np.cumsum(length)[:-1]])
    out = np.empty(int(length.sum()), dtype=np.int64)
    for row, (_, e) in zip(rows, groups):
        out[start[e][:, None] + np.arange(row.shape[1])] = row
    return out, ne


def _stored_fields(result):
    """The open HDF5 file behind a result read by :func:`gebeam.io.hdf5.load_results`, or None."""
    f = result.__dict__.get("_file")
    if f is None or not f.id.valid or not hasattr(result, "path"):
        return None
    return f


def _rows(result, f, name, k0, k1):
    if f is not None:
        return f["fields"][name][k0:k1]
    return np.asarray(result.data[name][k0:k1])


def _h5_item(file, path, shape, dtype):
    precision = np.dtype(dtype).itemsize
    kind = "Float" if np.dtype(dtype).kind == "f" else "Int"
    return (f'<DataItem Dimensions="{" ".join(map(str, shape))}" NumberType="{kind}" Precision="{precision}" '
            f'Format="HDF">{file}:{path}</DataItem>')


def _slab(start, count, shape, source, label=""):
    """A hyperslab of ``source`` (an HDF DataItem of ``shape``): rows start..start+count, given as
    the result's dimensions (count without its 1s).  ``label`` (text before the selection) keys
    the XDMF reader's geometry cache, which else takes the first text in the item, per step."""
    dims = [c for c in count if c != 1] or [1]
    sel = " ".join(map(str, start)) + "  " + " ".join("1" * len(start)) + "  " + " ".join(map(str, count))
    return (f'<DataItem ItemType="HyperSlab" Dimensions="{" ".join(map(str, dims))}">{label}'
            f'<DataItem Dimensions="3 {len(start)}" Format="XML">{sel}</DataItem>{source}</DataItem>')


def _triads(q):
    """Section triads t1, t2, t3 (..., 9) as float32 of unit quaternions q = (w, x, y, z) (..., 4):
    the columns of R(q) (as :func:`gebeam.so3.quat_to_matrix`), term by term in float64 on
    contiguous components."""
    w, x, y, z = np.ascontiguousarray(np.reshape(q, (-1, 4)).T, dtype=np.float64)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    t = np.empty((9, x.size))
    for i, (a, b, sign, diag) in enumerate(((yy, zz, 1, True), (xy, wz, 1, False), (xz, wy, -1, False),   # t1
                                            (xy, wz, -1, False), (xx, zz, 1, True), (yz, wx, 1, False),  # t2
                                            (xz, wy, 1, False), (yz, wx, -1, False), (xx, yy, 1, True))):  # t3
        (np.add if sign > 0 else np.subtract)(a, b, out=t[i])
        if diag:  # 1 - 2 (a + b)
            t[i] *= -2.0
            t[i] += 1.0
        else:  # 2 (a +- b)
            t[i] *= 2.0
    out = np.empty(np.shape(q)[:-1] + (9,), dtype=np.float32)
    out.reshape(-1, 9)[:] = t.T
    return out


def _export_xdmf(result, directory, name, overwrite, progress):
    from ..progress import bar
    from .hdf5 import _h5py

    h5py = _h5py()  # with the install hint when h5py is missing
    xmf = directory / f"{name}.xmf"
    _check_target(directory, xmf, overwrite)
    stored = _stored_fields(result)
    X = np.asarray(result.X, dtype=np.float64)
    t = np.asarray(result.t, dtype=np.float64)
    nt, n = len(t), X.shape[0]
    topology, ne = _mixed_topology(result)
    sections = all(k in result.data for k in SECTION_KEYS)
    side = directory / f"{name}.xdmf.h5"
    if stored is not None and side.resolve() == Path(result.path).resolve():
        raise ValueError(f"{side}: is the results file; export into another directory or under another name")
    fd, tmp = tempfile.mkstemp(prefix=f".{name}-", suffix=".h5", dir=directory)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as s:
            s["topology"] = topology
            s["X"] = X
            modes = _modes(result)
            if modes:  # (n_modes, n, 6): the same on every step
                s["modes"] = np.stack([np.hstack([modes[f"mode_{i + 1}"], modes[f"mode_{i + 1}_rotation"]])
                                       for i in range(len(modes) // 2)])
            s["element"] = np.arange(ne, dtype=np.int64)
            T = s.create_dataset("triads", (nt, n, 9), dtype=np.float32,
                                 chunks=(max(1, min(nt, (1 << 20) // (36 * n + 1))), n, 9))
            block = max(1, (1 << 22) // (32 * n))  # steps of quaternions read at once: about 4 MiB
            with bar(nt, "VTK export", unit="step", enabled=progress) as counter:  # the triads, step by step
                for k0 in range(0, nt, block):
                    k1 = min(k0 + block, nt)
                    T[k0:k1] = _triads(_rows(result, stored, "q", k0, k1))
                    counter.update(k1 - k0)
            if stored is None:  # a result in memory: its fields go here, compressed
                for key in ("x", "v", "omega") + (SECTION_KEYS if sections else ()):
                    arr = np.asarray(result.data[key][:nt], dtype=np.float64)
                    s.create_dataset(f"fields/{key}", data=arr, compression="gzip", compression_opts=1,
                                     shuffle=True, chunks=(1,) + arr.shape[1:])
        if stored is None:
            heavy = side.name
            shapes = {k: np.asarray(result.data[k]).shape[1:] for k in ("x", "v", "omega")
                      + (SECTION_KEYS if sections else ())}
            shapes = {k: (nt,) + tuple(v) for k, v in shapes.items()}
        else:
            heavy = os.path.relpath(Path(result.path).resolve(), directory.resolve())
            shapes = {k: stored["fields"][k].shape for k in ("x", "v", "omega")
                      + (SECTION_KEYS if sections else ())}  # the datasets may hold a row past nt
        src = {k: _h5_item(heavy, f"/fields/{k}", shp, np.float64) for k, shp in shapes.items()}
        triads = _h5_item(side.name, "/triads", (nt, n, 9), np.float32)
        Xitem = _h5_item(side.name, "/X", (n, 3), np.float64)
        modes_item = _h5_item(side.name, "/modes", (len(modes) // 2, n, 6), np.float64) if modes else ""
        nq = shapes["strain"][2] if sections else 0
        topo = (f'<Topology TopologyType="Mixed" NumberOfElements="{ne}">'
                f'{_h5_item(side.name, "/topology", (topology.size,), np.int64)}</Topology>')
        element = (f'<Attribute Name="element" AttributeType="Scalar" Center="Cell">'
                   f'{_h5_item(side.name, "/element", (ne,), np.int64)}</Attribute>')
        grids = []
        for k in range(nt):
            def point(nm, item):
                return f'<Attribute Name="{nm}" AttributeType="Vector" Center="Node">{item}</Attribute>'

            xk = _slab((k, 0, 0), (1, n, 3), shapes["x"], src["x"], f"x[{k}]")
            disp = (f'<DataItem ItemType="Function" Function="$0 - $1" Dimensions="{n} 3">'
                    f'{_slab((k, 0, 0), (1, n, 3), shapes["x"], src["x"])}{Xitem}</DataItem>')
            attrs = [point("displacement", disp)]
            for i in range(len(modes) // 2):
                for nm, c in ((f"mode_{i + 1}", 0), (f"mode_{i + 1}_rotation", 3)):
                    attrs.append(point(nm, _slab((i, 0, c), (1, n, 3), (len(modes) // 2, n, 6), modes_item)))
            attrs += [point("velocity", _slab((k, 0, 0), (1, n, 3), shapes["v"], src["v"])),
                      point("angular_velocity", _slab((k, 0, 0), (1, n, 3), shapes["omega"], src["omega"]))]
            attrs += [point(f"t{i + 1}", _slab((k, 0, 3 * i), (1, n, 3), (nt, n, 9), triads)) for i in range(3)]
            attrs.append(element)
            for g in range(nq):
                suffix = f"_gp{g + 1}" if nq > 1 else ""
                for nm, key, c in CELL_FIELDS:
                    item = _slab((k, 0, g, c), (1, ne, 1, 3), shapes[key], src[key])
                    attrs.append(f'<Attribute Name="{nm}{suffix}" AttributeType="Vector" Center="Cell">'
                                 f'{item}</Attribute>')
            grids.append(f'   <Grid Name="step {k}" GridType="Uniform">\n    <Time Value="{float(t[k])!r}"/>\n'
                         f'    {topo}\n    <Geometry GeometryType="XYZ">{xk}</Geometry>\n    '
                         + "\n    ".join(attrs) + '\n   </Grid>\n')
        os.replace(tmp, side)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    fd, tmpx = tempfile.mkstemp(prefix=f".{name}-", suffix=".xmf", dir=directory)
    with os.fdopen(fd, "w") as fh:
        fh.write('<?xml version="1.0"?>\n<Xdmf Version="2.0">\n <Domain>\n'
                 '  <Grid Name="gebeam" GridType="Collection" CollectionType="Temporal">\n')
        fh.writelines(grids)
        fh.write('  </Grid>\n </Domain>\n</Xdmf>\n')
    os.replace(tmpx, xmf)
    return xmf
