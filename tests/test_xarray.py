"""Result.to_xarray: every array of the Result under its dimensions, unchanged (compared exactly),
with units and long names; node sets as attributes; a results file gives the same Dataset."""

from __future__ import annotations

import numpy as np
import pytest
import xarray  # noqa: F401  (in the test extra: a missing one fails, never skips)

import gebeam as gb
from gebeam.results import XARRAY_VARIABLES

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)


def _model():
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=3, order=2, section=SEC)],
                    supports=[gb.Clamped("b.start")],
                    loads=[gb.PointLoad("b.end", force=(0, -20.0, 10.0), moment=(2.0, 0, 0))])


@pytest.fixture(scope="module")
def result():
    return gb.run(_model(), gb.Analysis(t_end=0.2, dt=0.02))


def test_every_array_under_its_dimensions(result):
    ds = result.to_xarray()
    d = result.data
    nt, n = d["x"].shape[:2]
    ne, nq = d["strain"].shape[1:3]
    assert dict(ds.sizes) == {"time": nt, "node": n, "xyz": 3, "wxyz": 4, "element": ne, "qp": nq,
                              "strain_component": 6, "resultant": 6, "step": d["newton_iterations"].size,
                              "element_node": 3}
    for key, (name, dims, _, _) in XARRAY_VARIABLES.items():
        assert ds[name].dims == ("time",) + dims
        np.testing.assert_array_equal(ds[name].values, d[key])  # the same numbers, not a copy made up
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]
    np.testing.assert_array_equal(ds["time"].values, result.t)
    np.testing.assert_array_equal(ds["displacement"].values, result.u)
    np.testing.assert_array_equal(ds["reference_position"].values, result.X)
    np.testing.assert_array_equal(ds["connectivity"].values, result.conn[0])
    np.testing.assert_array_equal(ds["newton_iterations"].values, d["newton_iterations"])
    assert ds["time"].attrs == {"long_name": "time", "units": "T"}
    assert ds.attrs["analysis"] == "dynamic" and ds.attrs["integrator"] == "newmark"


def test_selection_by_label_and_node_set_matches_history(result):
    ds = result.to_xarray()
    for name, nodes in result.node_sets.items():
        np.testing.assert_array_equal(ds.attrs[f"node_set_{name}"], nodes)
    tip = ds.isel(node=ds.attrs["node_set_b.end"][0])
    np.testing.assert_array_equal(tip["displacement"].sel(xyz="y").values, result.history("b.end", "uy"))
    np.testing.assert_array_equal(tip["angular_velocity"].sel(xyz="x").values, result.history("b.end", "wx"))
    # the axial force of the first Gauss point, by component name
    np.testing.assert_array_equal(ds["stress"].sel(resultant="F3").isel(element=0, qp=0).values,
                                  result.stress[:, 0, 0, 2])


def test_static_run_is_on_the_load_factor():
    res = gb.run(_model(), gb.Analysis(kind="static"))
    ds = res.to_xarray()
    assert ds["time"].attrs["long_name"] == "load factor"
    np.testing.assert_array_equal(ds["position"].values, res.x)


def test_results_file_gives_the_same_dataset(result, tmp_path):
    from gebeam.io import hdf5  # h5py is in the test extra
    from gebeam.io.model_file import dumps_model

    analysis = gb.Analysis(t_end=0.2, dt=0.02)
    path = tmp_path / "r.h5"
    writer = hdf5.ResultsWriter(path, model_text=dumps_model(_model(), analysis), meta={})
    gb.run(_model(), analysis, observer=writer)
    writer.close("completed")
    with hdf5.load_results(path) as stored:
        ds = stored.to_xarray()
    mem = result.to_xarray()
    for name in XARRAY_VARIABLES.values():
        np.testing.assert_array_equal(ds[name[0]].values, mem[name[0]].values)


def test_without_xarray_a_clear_message(result, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "xarray", None)  # as if it were not installed
    with pytest.raises(ImportError, match=r"pip install 'gebeam\[xarray\]'"):
        result.to_xarray()
