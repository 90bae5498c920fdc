"""Modal results in files and tools: HDF5 round trip, CSV, figures, animation, ParaView export."""

from __future__ import annotations

import numpy as np
import pytest

import gebeam as gb
from gebeam.cli import main
from gebeam.io.modes import load_modes, write_modes
from gebeam.rotating import Rotation, blade, campbell

h5py = pytest.importorskip("h5py")
pytest.importorskip("matplotlib")


def cantilever(n=6):
    sec = gb.Section(EA=1e5, GA1=1e5, GA2=1e5, EI1=1.0, EI2=2.0, GJ=1.0, rhoA=1.0, rhoI=(1e-4, 1e-4, 2e-4))
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=n, order=2, section=sec)],
                    supports=[gb.Clamped("b.start")])


def test_modes_round_trip_and_tools(tmp_path, capsys):
    m = gb.solve_modal(cantilever(), n_modes=4, rayleigh=(0.1, 0.0))  # complex shapes
    path = write_modes(tmp_path / "modes.h5", m, model_text="# test", meta={"case": "test"})
    back = load_modes(path)
    assert np.array_equal(back.eigenvalues, m.eigenvalues) and np.array_equal(back.shapes, m.shapes)
    assert np.array_equal(back.effective_mass, m.effective_mass) and np.array_equal(back.rigid, m.rigid)
    assert np.allclose(back.damping_ratio, 0.1 / (2 * back.omega), rtol=1e-7)
    with h5py.File(path) as f:  # the layout of docs/results-format.md
        assert f.attrs["format"] == "gebeam-modes" and f.attrs["kind"] == "modes"
        assert f["modes/frequency_hz"].shape == (4,) and f["modes/shapes"].shape == (4, 13, 6)
        assert "shapes_imag" in f["modes"]
    with pytest.raises(FileExistsError):
        write_modes(path, m)
    # the command line: animation of a mode, mode-shape figure, ParaView series, CSV
    assert main(["animate", str(path), "--mode", "2", "-o", str(tmp_path / "m2.gif")]) == 0
    assert (tmp_path / "m2.gif").stat().st_size > 1000
    assert main(["plot", str(path), "-o", str(tmp_path / "shapes.png")]) == 0
    assert main(["export", str(path), "--vtk", str(tmp_path / "vtk"), "--mode", "1"]) == 0  # XDMF
    xmf = (tmp_path / "vtk" / "mode1.xmf").read_text()
    assert xmf.count("<Time ") == 25  # one period in 24 frames, both ends
    assert main(["export", str(path), "--vtk", str(tmp_path / "vtu"), "--mode", "1", "--format", "vtu"]) == 0
    pvd = (tmp_path / "vtu" / "mode1.pvd").read_text()
    assert pvd.count("<DataSet") == 25
    assert main(["export", str(path), "--csv", "-o", str(tmp_path / "modes.csv")]) == 0
    table = np.loadtxt(tmp_path / "modes.csv", delimiter=",", skiprows=1)
    assert np.allclose(table[:, 1], m.frequency_hz)
    capsys.readouterr()
    # bad input: exit 2 and a clear message
    assert main(["animate", str(path), "--mode", "9"]) == 2
    assert "holds modes 1 to 4" in capsys.readouterr().err
    assert main(["animate", str(path)]) == 2
    assert "choose a mode with --mode K" in capsys.readouterr().err


def test_campbell_file_csv_and_figure(tmp_path):
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1e-8)
    model = gb.Model(beams=[blade("blade", 1.0, hub_radius=0.1, n_elements=6, section=sec)],
                     supports=[gb.Clamped("blade.start")])
    sw = campbell(model, Rotation(), np.linspace(0.0, 8.0, 5), n_modes=3)
    path = write_modes(tmp_path / "campbell.h5", sw)
    back = load_modes(path)
    assert back.parameter_name == "rotation_speed"
    assert np.array_equal(back.eigenvalues, sw.eigenvalues) and np.array_equal(back.mac, sw.mac)
    with h5py.File(path) as f:
        assert f["sweep/per_rev"].shape == (6, 5)
        assert np.allclose(f["sweep/per_rev"][1], 2 * np.linspace(0, 8, 5) / (2 * np.pi))
    sw.to_csv(tmp_path / "campbell.csv")
    data = np.loadtxt(tmp_path / "campbell.csv", delimiter=",", skiprows=1)
    assert data.shape == (5, 1 + 3 * 3) and np.allclose(data[:, 0], sw.parameter)
    assert main(["plot", str(path), "-o", str(tmp_path / "campbell.png")]) == 0
    assert (tmp_path / "campbell.png").stat().st_size > 5000


def test_analysis_kind_modal_through_run():
    model = cantilever()
    res = gb.run(model, gb.Analysis(kind="modal", modal={"n_modes": 3}))
    assert isinstance(res, gb.ModalResult) and res.n_modes == 3
    with pytest.raises(ValueError, match="n_modes"):
        gb.Analysis(kind="modal", modal={"n_modes": 0})
    with pytest.raises(ValueError, match="needs time"):
        gb.Analysis(kind="modal", modal={"about": "dynamic"})
    with pytest.raises(ValueError, match="only one of"):
        gb.Analysis(kind="modal", modal={"rotation_speed": 1.0, "load_factors": [1, 2]})


def test_readme_modal_snippet_runs():
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    code = re.findall(r"```python\n(.*?)```", readme, re.S)
    ns = {}
    exec(compile(code[0] + code[1], "README.md", "exec"), ns)
    m = ns["modes"]
    assert m.info["about"] == "static" and m.n_modes == 6 and not m.rigid.any()


MODAL_FILE = """
schema_version = 1

[sections.s]
EA = 1e6
GA1 = 1e6
GA2 = 1e6
EI1 = 1.0
EI2 = 1.0
GJ = 1.0
rhoA = 1.0
rhoI = 1e-8

[[beams]]
name = "blade"
type = "line"
start = [0.0, 0.0, 0.0]
end = [1.0, 0.0, 0.0]
n_elements = 8
order = 2
section = "s"

[[supports]]
nodes = "blade.start"
dofs = "all"

[analysis]
kind = "modal"

[analysis.modal]
n_modes = 4
campbell_speeds = [0.0, 3.0, 6.0]
"""


def test_model_file_modal_keys_run_and_round_trip(tmp_path, capsys):
    from gebeam.io.model_file import dumps_model, loads_model

    model, analysis = loads_model(MODAL_FILE)
    assert analysis.kind == "modal" and analysis.modal.campbell_speeds == (0.0, 3.0, 6.0)
    again = loads_model(dumps_model(model, analysis))[1]
    assert again.modal == analysis.modal
    path = tmp_path / "blade.toml"
    path.write_text(MODAL_FILE)
    assert main(["run", str(path), "-q"]) == 0
    sw = load_modes(tmp_path / "blade.h5")
    # the flap mode at lambda = 6 (Hodges & Rutkowski 1981: 7.3604), 8 elements
    assert sw.parameter_name == "rotation_speed" and np.isclose(sw.omega[-1].max(), 26.81, rtol=1e-3) \
        and np.any(np.isclose(sw.omega[-1], 7.3604, rtol=1e-4))
    capsys.readouterr()
    bad = {
        "analysis.modal.n_modes=0": "analysis.modal.n_modes: must be >= 1",
        'analysis.modal.about="moving"': "analysis.modal.about: 'moving' is not one of",
        "analysis.modal.campbell_speeds=[0, 2, 1]": "increasing",
        "analysis.modal.rayleigh_beta=-1.0": "analysis.modal.rayleigh_beta: must be >= 0",
        "analysis.modal.rotation_axis=[0, 0, 0]": "analysis.modal.rotation_axis: must not be the zero vector",
        'analysis.kind="static"': "[analysis.modal] is for kind = \"modal\"",
        "analysis.modal.n_mode=3": "unknown key (did you mean 'n_modes'?)",
    }
    for override, message in bad.items():
        assert main(["run", str(path), "--overwrite", "--set", override]) == 2, override
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (override, err)
