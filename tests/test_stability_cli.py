"""Path-following and buckling from model files through the command line: run, results file,
summary, figures, ParaView modes, and bad keys (exit 2, one line)."""

import numpy as np
import pytest

from gebeam.cli import main
from gebeam.io.hdf5 import load_results

COLUMN = """schema_version = 1
[sections.s]
EA = 1e5
GA1 = 1e5
GA2 = 1e5
EI1 = 1.0
EI2 = 1.0
GJ = 1.0
[[beams]]
name = "c"
type = "line"
start = [0, 0, 0]
end = [1, 0, 0]
n_elements = 8
order = 2
section = "s"
[[supports]]
nodes = "c.start"
dofs = "all"
[[supports]]
nodes = "all"
dofs = ["uz", "rx", "ry"]
[[loads]]
type = "point"
nodes = "c.end"
force = [-2.4674011002723395, 0, 0]  # pi^2 EI / (4 L^2): the load factor is P / P_Euler
[analysis]
kind = "path"
[analysis.path]
initial_increment = 0.3
max_steps = 30
branch_switch = true
max_load_factor = 1.3
"""


@pytest.fixture
def column(tmp_path):
    p = tmp_path / "column.toml"
    p.write_text(COLUMN)
    return p


def run(capsys, *args):
    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_path_from_a_model_file(column, tmp_path, capsys):
    code, out, err = run(capsys, "run", column)
    assert code == 0, err
    assert "bifurcation point at load factor 1.0000" in out and "stopped: maximum load factor 1.3" in out
    with load_results(tmp_path / "column.h5") as res:
        assert res.info["analysis"] == "path" and res.status == "completed"
        (cp,) = res.info["critical_points"]
        assert cp["kind"] == "bifurcation" and cp["load_factor"] == pytest.approx(1.0, abs=2e-5)
        assert cp["mode"].shape == (res.X.shape[0], 6)
        assert res.point_kind[cp["step"]] == 2 and res.load_factor[-1] == pytest.approx(1.3, abs=1e-12)
        assert np.all(np.diff(res.arc_length) > 0)
        ds = res.to_xarray()  # the path's fields under the time dimension
        assert ds["load_factor"].dims == ("time",) and ds["point_kind"].values[cp["step"]] == 2
    code, out, err = run(capsys, "plot", tmp_path / "column.h5", "--node", "c.end", "--quantity", "uy,angle_z")
    assert code == 0 and (tmp_path / "column_c.end.png").stat().st_size > 1000
    code, out, err = run(capsys, "plot", tmp_path / "column.h5", "--modes")
    assert code == 0 and (tmp_path / "column_modes.png").stat().st_size > 1000


def test_buckling_from_a_model_file(column, tmp_path, capsys):
    code, out, err = run(capsys, "run", column, "-o", tmp_path / "b.h5", "--set", "analysis.kind=buckling",
                         "--set", "analysis.buckling.n_modes=2")
    assert code == 0, err
    assert "buckling mode 2: critical load factor 9.00" in out  # (2n - 1)^2 of the first
    with load_results(tmp_path / "b.h5") as res:
        assert [cp["kind"] for cp in res.info["critical_points"]] == ["buckling"] * 2
    code, out, err = run(capsys, "plot", tmp_path / "b.h5")  # a buckling result: its modes
    assert code == 0 and (tmp_path / "b_modes.png").exists()
    code, out, err = run(capsys, "export", tmp_path / "b.h5", "--vtk", tmp_path / "vtk")  # XDMF
    assert code == 0
    text = (tmp_path / "vtk" / "b.xmf").read_text()
    assert 'Name="mode_1"' in text and 'Name="mode_2_rotation"' in text
    from helpers import read_xdmf  # through VTK's XDMF reader: the modes as stored, bit for bit

    with load_results(tmp_path / "b.h5") as res:
        modes = [np.asarray(cp["mode"]) for cp in res.info["critical_points"]]
    for _, _, pd, _, _, _ in read_xdmf(tmp_path / "vtk" / "b.xmf"):
        for i, mode in enumerate(modes):
            assert np.array_equal(pd[f"mode_{i + 1}"], mode[:, :3])
            assert np.array_equal(pd[f"mode_{i + 1}_rotation"], mode[:, 3:])
    code, out, err = run(capsys, "export", tmp_path / "b.h5", "--vtk", tmp_path / "vtu", "--format", "vtu")
    assert code == 0
    head = next((tmp_path / "vtu").glob("*.vtu")).read_bytes()  # binary: the names are in the XML part
    assert b'Name="mode_1"' in head and b'Name="mode_2_rotation"' in head


@pytest.mark.parametrize("setting,fragment", [
    ("analysis.path.control=riks", "analysis.path.control: 'riks' is not one of"),
    ("analysis.path.constraint=plane", "analysis.path.constraint: 'plane' is not one of 'crisfield', 'riks'"),
    ('analysis.path.stop_dof=["c.tip", "uy"]', "analysis.path.stop_dof: undefined node set 'c.tip'"),
    ('analysis.path.stop_dof=["c.end", "rz"]', "analysis.path.stop_dof: the DOF must be ux, uy or uz"),
    ('analysis.path.stop_dof=["c.end", "uy"]', "analysis.path: path stop_dof and stop_value go together"),
    ("analysis.path.max_steps=0", "analysis.path.max_steps"),
    ("analysis.path.initial_increment=0", "analysis.path.initial_increment: must not be zero"),
    ("analysis.buckling.n_modes=0", "analysis.buckling.n_modes"),
    ("analysis.kind=riks", "analysis.kind: 'riks' is not one of"),
    ("analysis.static.t_end=-1", "analysis.static.t_end"),
])
def test_bad_keys(column, capsys, setting, fragment):
    extra = ["--set", "analysis.path.stop_value=0.5"] if "c.tip" in setting or "rz" in setting else []
    code, out, err = run(capsys, "run", column, "--set", setting, *extra)
    assert code == 2
    assert fragment in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_buckling_eigensolver_key(column, tmp_path, capsys):
    """``analysis.buckling.eigensolver = "block"``: the block solver, the same loads; a bad value
    exits 2 naming the key."""
    code, out, err = run(capsys, "run", column, "-o", tmp_path / "b.h5", "--set", "analysis.kind=buckling",
                         "--set", "analysis.buckling.n_modes=2", "--set", "analysis.buckling.eigensolver=block")
    assert code == 0, err
    assert "buckling mode 2: critical load factor 9.00" in out
    with load_results(tmp_path / "b.h5") as res:
        assert res.info["buckling_settings"]["eigensolver"] == "block"
    code, out, err = run(capsys, "run", column, "-o", tmp_path / "c.h5", "--set", "analysis.kind=buckling",
                         "--set", "analysis.buckling.eigensolver=lanczos")
    assert code == 2 and "eigensolver" in err and "Traceback" not in err
    assert not (tmp_path / "c.h5").exists()
