"""ParaView (XDMF, .pvd/.vtu binary and ASCII) and CSV export, read back with independent readers
(VTK's XDMF reader, the one ParaView's "XDMF Reader" is; meshio; xml; csv).

The comparisons with the Result are exact: binary .vtu and XDMF hold the float64 arrays themselves
(XDMF the results file's own datasets), ASCII writes 17 significant digits; the XDMF triads are
float32 by design and compared with the float32 of the computed triads, bit for bit.
Physics check of the cell data: a cantilever of linear elements in static equilibrium under a dead
tip force P carries the spatial section force n = P in every element (n' = 0 without distributed
loads; one Gauss point per linear element samples it exactly), to the Newton tolerance (1e-9).
"""

from __future__ import annotations

import csv
import os
import shutil
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
from helpers import read_xdmf

import gebeam as gb
from gebeam.io.csv import export_csv
from gebeam.io.hdf5 import ResultsWriter, load_results
from gebeam.io.vtk import export_vtk

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=50, EI2=80, GJ=60, rhoA=1.0, rhoI=(1, 1, 2))
P = (0.0, -2.0, 1.0)


def three_cantilevers():
    """Cantilevers of linear, quadratic and cubic elements, tip loads, a short dynamic run."""
    beams = [gb.Line(f"b{p}", (0, 2 * p, 0), (4, 2 * p, 1), n_elements=3, order=p, section=SEC)
             for p in (1, 2, 3)]
    return gb.Model(beams=beams, supports=[gb.Clamped(f"b{p}.start") for p in (1, 2, 3)],
                    loads=[gb.PointLoad(f"b{p}.end", force=P, moment=(0.5, 0, 0)) for p in (1, 2, 3)])


@pytest.fixture(scope="module")
def dynamic():
    return gb.solve_dynamic(three_cantilevers(), t_end=0.3, dt=0.1)


CELL_FIELDS = (("force", "stress_spatial", slice(0, 3)), ("moment", "stress_spatial", slice(3, 6)),
               ("force_material", "stress", slice(0, 3)), ("moment_material", "stress", slice(3, 6)),
               ("strain", "strain", slice(0, 3)), ("curvature", "strain", slice(3, 6)))


def _read_pvd(pvd):
    root = ET.parse(pvd).getroot()
    return [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in root.iter("DataSet")]


def _check_vtk_against(result, pvd):
    series = _read_pvd(pvd)
    assert [t for t, _ in series] == list(result.t)
    cell_types = {1: "line", 2: "line3", 3: "VTK_LAGRANGE_CURVE"}
    elements = result.info["group_elements"]
    for k, (_, f) in enumerate(series):
        mesh = meshio.read(f)
        x = np.asarray(result.data["x"][k])
        assert np.array_equal(mesh.points, x)
        # cells: our node order along the element, VTK's ends first then the interior
        blocks = {b.type: b.data for b in mesh.cells}
        for conn in result.conn:
            p = conn.shape[1] - 1
            assert np.array_equal(blocks[cell_types[p]], conn[:, np.r_[0, p, np.arange(1, p)]])
        pd = mesh.point_data
        assert np.array_equal(pd["displacement"], x - result.X)
        assert np.array_equal(pd["velocity"], result.data["v"][k])
        assert np.array_equal(pd["angular_velocity"], result.data["omega"][k])
        R = result.rotation_matrices[k]
        for i in range(3):
            assert np.array_equal(pd[f"t{i + 1}"], R[:, :, i])
        T = np.stack([pd["t1"], pd["t2"], pd["t3"]], axis=2)  # an orthonormal right-handed triad
        assert np.allclose(np.einsum("nji,njk->nik", T, T), np.eye(3), atol=1e-14)
        assert np.allclose(np.linalg.det(T), 1.0, atol=1e-14)
        # cell data: Gauss-point means, block by block in the order of result.conn
        for b, (conn, e) in enumerate(zip(result.conn, elements)):
            p = conn.shape[1] - 1
            for name, key, sl in CELL_FIELDS:
                expect = np.asarray(result.data[key][k])[e, :p, sl].mean(axis=1)
                assert np.allclose(mesh.cell_data[name][b], expect, rtol=1e-15, atol=1e-300), (name, p)
            assert np.array_equal(mesh.cell_data["element"][b], e)


@pytest.mark.parametrize("fmt", ["vtu", "ascii"])
def test_vtk_series_reads_back(dynamic, tmp_path, fmt):
    pvd = export_vtk(dynamic, tmp_path / "vtk", format=fmt)
    assert pvd == tmp_path / "vtk" / "result.pvd" and len(list(pvd.parent.glob("*.vtu"))) == 4
    _check_vtk_against(dynamic, pvd)
    head = (pvd.parent / "result_00001.vtu").read_bytes()[:400]
    assert (b'compressor="vtkZLibDataCompressor"' in head) == (fmt == "vtu")
    assert (b'format="ascii"' in head) == (fmt == "ascii")
    with pytest.raises(FileExistsError):
        export_vtk(dynamic, tmp_path / "vtk", format=fmt)
    assert export_vtk(dynamic, tmp_path / "vtk", overwrite=True, format=fmt) == pvd


@pytest.fixture(scope="module")
def stored_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "r.h5"
    writer = ResultsWriter(path, model_text="", meta={})
    fresh = gb.run(three_cantilevers(), gb.Analysis(t_end=0.2, dt=0.1), observer=writer)
    writer.close("completed")
    return path, fresh


def test_vtk_from_a_results_file(stored_run, tmp_path):
    path, fresh = stored_run
    with load_results(path) as stored:
        pvd = export_vtk(stored, tmp_path / "from_file", format="vtu")
        _check_vtk_against(fresh, pvd)


def _check_xdmf_against(result, xmf):
    series = read_xdmf(xmf)
    assert [s[0] for s in series] == list(result.t)
    ne = sum(c.shape[0] for c in result.conn)
    vtk_types = {1: 4, 2: 21, 3: 4}  # VTK_POLY_LINE, VTK_QUADRATIC_EDGE, VTK_POLY_LINE
    for k, (_, points, pd, cd, types, cells) in enumerate(series):
        x = np.asarray(result.data["x"][k])
        assert np.array_equal(points, x)
        for conn, e in zip(result.conn, result.info["group_elements"]):  # cells in element order
            p = conn.shape[1] - 1
            order = np.r_[0, p, np.arange(1, p)] if p == 2 else np.arange(p + 1)
            assert [types[i] for i in e] == [vtk_types[p]] * len(e)
            assert np.array_equal(np.array([cells[i] for i in e]), conn[:, order])
        assert np.array_equal(pd["displacement"], x - result.X)
        assert np.array_equal(pd["velocity"], result.data["v"][k])
        assert np.array_equal(pd["angular_velocity"], result.data["omega"][k])
        R = result.rotation_matrices[k]
        for i in range(3):  # float32 as written: to a float32 rounding (2**-24 of 1, the norm of t_i)
            ti = pd[f"t{i + 1}"]
            assert ti.dtype == np.float32 and np.allclose(ti, R[:, :, i], rtol=0, atol=2.0**-24 + 1e-15)
        assert np.array_equal(cd["element"], np.arange(ne))
        nq = result.data["strain"].shape[2]
        for g in range(nq):
            for name, key, sl in CELL_FIELDS:
                assert np.array_equal(cd[f"{name}_gp{g + 1}"], result.data[key][k][:, g, sl], equal_nan=True)


def test_xdmf_points_into_the_results_file(stored_run, tmp_path):
    path, fresh = stored_run
    with load_results(path) as stored:
        xmf = export_vtk(stored, tmp_path / "xdmf")
    assert xmf == tmp_path / "xdmf" / "result.xmf"
    assert sorted(f.name for f in xmf.parent.iterdir()) == ["result.xdmf.h5", "result.xmf"]
    text = xmf.read_text()
    assert f"{os.path.relpath(path, xmf.parent)}:/fields/x" in text  # relative to the .xmf
    import h5py

    with h5py.File(xmf.parent / "result.xdmf.h5") as side:  # nothing of the results file is copied
        assert sorted(side) == ["X", "element", "topology", "triads"]
    _check_xdmf_against(fresh, xmf)
    with pytest.raises(FileExistsError):
        export_vtk(load_results(path), tmp_path / "xdmf")


def test_xdmf_of_a_result_in_memory(dynamic, tmp_path):
    xmf = export_vtk(dynamic, tmp_path)
    assert "result.xdmf.h5:/fields/x" in xmf.read_text()
    _check_xdmf_against(dynamic, xmf)


def test_xdmf_never_replaces_the_results_file(stored_run, tmp_path):
    path, _ = stored_run
    results = tmp_path / "run.xdmf.h5"  # the name the sidecar of name="run" would take
    shutil.copyfile(path, results)
    with load_results(results) as stored, pytest.raises(ValueError, match="is the results file"):
        export_vtk(stored, tmp_path, name="run")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["run.xdmf.h5"]
    with load_results(results) as stored:  # untouched
        assert stored.n_steps == 3


@pytest.mark.parametrize("fmt", ["vtu", "xdmf"])
def test_section_force_of_a_static_cantilever(tmp_path, fmt):
    res = gb.solve_static(three_cantilevers(), n_steps=2)
    out = export_vtk(res, tmp_path, format=fmt)
    if fmt == "vtu":
        force = meshio.read(_read_pvd(out)[-1][1]).cell_data["force"][0]  # the linear elements
    else:
        force = read_xdmf(out)[-1][3]["force_gp1"][res.info["group_elements"][0]]
    assert np.allclose(force, P, rtol=0, atol=1e-9 * np.linalg.norm(P))


def test_csv_histories(dynamic, tmp_path):
    one = export_csv(dynamic, "b2.end", tmp_path / "tip.csv")
    with open(one, newline="") as fh:
        rows = list(csv.reader(fh))
    header, table = rows[0], np.array(rows[1:], dtype=float)
    assert header[:4] == ["t", "x", "y", "z"] and len(header) == 19
    assert np.array_equal(table[:, 0], dynamic.t)
    for j, q in enumerate(header[1:], start=1):
        assert np.array_equal(table[:, j], dynamic.history("b2.end", q)), q
    many = export_csv(dynamic, "b1", tmp_path / "b1.csv", quantities=["uy", "rz"])
    with open(many, newline="") as fh:
        rows = list(csv.reader(fh))
    nodes = dynamic.nodes("b1")
    assert rows[0] == ["t"] + [f"uy[{n}]" for n in nodes] + [f"rz[{n}]" for n in nodes]
    table = np.array(rows[1:], dtype=float)
    assert np.array_equal(table[:, 1:1 + nodes.size], dynamic.history("b1", "uy"))
    with pytest.raises(FileExistsError):
        export_csv(dynamic, "b1", many)
    with pytest.raises(KeyError, match="unknown quantity"):
        export_csv(dynamic, "b1", tmp_path / "bad.csv", quantities=["speed"])
    with pytest.raises(KeyError, match="unknown node set"):
        export_csv(dynamic, "nowhere", tmp_path / "bad.csv")
    assert not (tmp_path / "bad.csv").exists()
