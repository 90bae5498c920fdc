"""The gebeam command as a user runs it: one subprocess per class of input (success, failure, each class
of bad input, --help), and the many variants of each class through :func:`gebeam.cli.main` in-process,
which is the same code behind the same parser without paying the interpreter start-up again."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gebeam.analysis import Analysis
from gebeam.cli import main, summary

FREE = """\
schema_version = 1

[sections.s]
EA = 1e4
GA1 = 1e4
GA2 = 1e4
EI1 = 100.0
EI2 = 100.0
GJ = 100.0
rhoA = 1.0
rhoI = 1.0

[[beams]]
name = "bar"
type = "line"
start = [0.0, 0.0, 0.0]
end = [1.0, 0.0, 0.0]
n_elements = 2
section = "s"

[[loads]]
type = "point"
nodes = "bar.start"
force = [1.0, 0.0, 0.0]
amplitude = {type = "rectangular", t0 = 0.0, t1 = 0.2, value = 1.0}

[analysis]
t_end = 0.4
dt = 0.1
"""

def gebeam(*args, cwd=None):
    """Run the command in a fresh interpreter, as a user does."""
    return subprocess.run([sys.executable, "-m", "gebeam", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


@dataclasses.dataclass
class Proc:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(capsys):
    """Run the command in-process through gebeam.cli.main (an escaping exception fails the test)."""
    def run(*args):
        capsys.readouterr()
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return Proc(code, out, err)
    return run


def assert_user_error(proc, *fragments):
    """Exit 2, one line on stderr, no traceback, naming what is wrong."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


@pytest.fixture
def model(tmp_path):
    p = tmp_path / "free.toml"
    p.write_text(FREE)
    return p


COMMANDS = ["run", "plot", "snapshots", "animate", "export", "examples", "example", "schema"]


# ----------------------------------------------------------------------------------------------
# help
# ----------------------------------------------------------------------------------------------
def test_help_of_the_command():
    top = gebeam("--help")
    assert top.returncode == 0 and top.stdout.startswith("usage: gebeam")
    for c in COMMANDS:
        assert re.search(rf"^\s+{c}\s", top.stdout, re.M), c
    assert "Exit status" in top.stdout


@pytest.mark.parametrize("command", COMMANDS)
def test_help_of_every_subcommand(cli, command):
    h = cli(command, "--help")
    assert h.returncode == 0 and h.stdout.startswith(f"usage: gebeam {command}")
    assert "options:" in h.stdout and len(h.stdout.splitlines()) > 5


def test_run_help_lists_every_option(cli):
    run = cli("run", "--help").stdout
    for opt in ("-o", "--set", "--overwrite", "--resume", "--t-end", "--quiet"):
        assert opt in run


def test_no_command_prints_help_and_fails(cli):
    p = cli()
    assert p.returncode == 2 and "usage: gebeam" in p.stdout


# ----------------------------------------------------------------------------------------------
# bad input: exit 2, one line, no traceback, nothing written
# ----------------------------------------------------------------------------------------------
def test_bad_model_file_in_a_subprocess(model, tmp_path):
    model.write_text(FREE.replace("n_elements = 2", "n_elemnts = 2"))
    assert_user_error(gebeam("run", model),
                      "free.toml: beams[0].n_elemnts: unknown key (did you mean 'n_elements'?)")
    assert not (tmp_path / "free.h5").exists()


@pytest.mark.parametrize("old,new,fragments", [
    ("EA = 1e4", "EA = -1e4", ["free.toml: sections.s.EA: must be > 0"]),
    ("t0 = 0.0, t1 = 0.2", "t0 = 0.3, t1 = 0.2", ["free.toml: loads[0].amplitude.t1: must be >= t0"]),
    ('nodes = "bar.start"', 'nodes = "bar.begin"',
     ["free.toml: loads[0].nodes: undefined node set 'bar.begin'"]),
    ("dt = 0.1", "dt = nan", ["free.toml: analysis.dt: must be a finite number"]),
    ("schema_version = 1", "schema_version = 7", ["free.toml: schema_version: unsupported schema version 7"]),
    ("[analysis]", "[analysis", ["free.toml: not valid TOML"]),
])
def test_bad_model_file(cli, tmp_path, old, new, fragments):
    p = tmp_path / "free.toml"
    p.write_text(FREE.replace(old, new))
    assert_user_error(cli("run", p), *fragments)
    assert not (tmp_path / "free.h5").exists()


def test_bad_option_missing_file_and_existing_results_in_a_subprocess(model, tmp_path):
    assert_user_error(gebeam("run", model, "--bogus"), "unrecognized arguments: --bogus")
    assert_user_error(gebeam("run", tmp_path / "missing.toml"), "missing.toml: no such file")
    out = tmp_path / "free.h5"
    out.write_bytes(b"precious")
    assert_user_error(gebeam("run", model), "free.h5: results file exists; use --overwrite")
    assert out.read_bytes() == b"precious"


def test_bad_overrides_and_options(cli, model, tmp_path):
    assert_user_error(cli("run", model, "--set", "beams[3].n_elements=2"), "beams[3] does not exist")
    assert_user_error(cli("run", model, "--set", "analysis.dtt=0.1"), "analysis.dtt: unknown key")
    assert_user_error(cli("run", model, "--t-end", "0"), "analysis.t_end: must be > 0")
    assert_user_error(cli("run", model, "--t-end", "soon"), "invalid float value: 'soon'")
    assert_user_error(cli("run"), "give a model file")
    assert_user_error(cli("plot", tmp_path / "missing.h5", "--node", "bar.end", "--quantity", "ux"),
                      "missing.h5: no such file")
    assert_user_error(cli("plot", tmp_path / "x.h5", "--node", "bar.end", "--quantity", "ux,uxx"),
                      "unknown quantity 'uxx' (did you mean 'ux'?)")
    assert_user_error(cli("plot", tmp_path / "x.h5", "--node", "bar.end", "--quantity", "ux", "-o", "a.bmp"),
                      "unsupported file type '.bmp'")
    assert_user_error(cli("snapshots", tmp_path / "x.h5", "--every", "-1"), "--every must be a positive time")
    assert_user_error(cli("export", tmp_path / "x.h5"), "one of the arguments --vtk --csv is required")
    assert_user_error(cli("example", "p4_flyng_beam"), "unknown example 'p4_flyng_beam' (did you mean")
    (tmp_path / "afile").write_text("x")
    assert_user_error(cli("example", "p4_flying_beam", "-o", tmp_path / "afile"),
                      "afile: exists and is not a directory")
    assert not list(tmp_path.glob("*.h5"))


def test_results_may_not_replace_the_model(cli, model):
    assert_user_error(cli("run", model, "-o", model, "--overwrite"), "would replace the model file")
    assert model.read_text() == FREE


def test_bad_results_file(cli, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    line = assert_user_error(cli("plot", bad, "--node", "end", "--quantity", "ux"))
    assert "bad.h5" in line


# ----------------------------------------------------------------------------------------------
# success and failure of a run
# ----------------------------------------------------------------------------------------------
def test_run_writes_results_and_summary(model, tmp_path):
    """A free bar pushed by a rectangular pulse: the trapezoidal rule conserves linear momentum exactly,
    so after the pulse it equals the impulse the scheme samples, F (t1 - t0 + h/2) = 1 * (0.2 + 0.05)
    (step landing on t1, see gebeam.amplitudes.Rectangular). Newton tolerance 1e-9 bounds the error,
    checked to 1e-7 relative."""
    from gebeam.io.hdf5 import load_results

    p = gebeam("run", model)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "free.h5"
    assert out.exists()
    assert p.stdout.startswith("completed: 4 time steps to t = 0.4, ")
    assert "energy: kinetic + strain - initial = " in p.stdout and "linear momentum: " in p.stdout
    assert "time stepping " in p.stdout and "linear solves " in p.stdout  # where the time went
    res = load_results(out)
    assert res.status == "completed"
    assert res.t[-1] == pytest.approx(0.4)
    assert res.linear_momentum[-1, 0] == pytest.approx(0.25, rel=1e-7)
    assert "(0.25, " in p.stdout.split("linear momentum: ")[1].split("\n")[0]
    res.close()
    # the stored model is the one that ran, overrides included
    p = gebeam("run", model, "--overwrite", "--set", "analysis.dt=0.05", "--t-end", "0.3", "-q")
    assert p.returncode == 0 and p.stdout == "", p.stderr
    res = load_results(out)
    assert len(res.t) == 7 and res.t[-1] == pytest.approx(0.3)
    assert res.linear_momentum[-1, 0] == pytest.approx(0.225, rel=1e-7)  # 0.2 + h/2 with h = 0.05
    assert "dt = 0.05" in res.model_text and "t_end = 0.3" in res.model_text


def test_run_to_another_file_and_resume(model, tmp_path):
    from gebeam.io.hdf5 import load_results

    out = tmp_path / "sub" / "r.h5"
    out.parent.mkdir()
    assert gebeam("run", model, "-o", out, "-q").returncode == 0
    p = gebeam("run", "--resume", out, "--t-end", "0.6")
    assert p.returncode == 0, p.stderr
    res = load_results(out)
    assert res.t[-1] == pytest.approx(0.6)
    assert res.linear_momentum[-1, 0] == pytest.approx(0.25, rel=1e-7)  # no load after the pulse


def test_resume_errors(cli, model, tmp_path):
    out = tmp_path / "r.h5"
    assert cli("run", model, "-o", out, "-q").returncode == 0
    assert_user_error(cli("run", "--resume", out, "--set", "analysis.dt=0.1"), "--set cannot be used")
    assert_user_error(cli("run", "--resume", out, "--t-end", "0.1"), "cannot resume")
    other = tmp_path / "other.toml"
    other.write_text(FREE.replace("EI1 = 100.0", "EI1 = 200.0"))
    assert_user_error(cli("run", other, "--resume", out, "--t-end", "1"), "differs from the model stored")


def test_failed_analysis_exits_1_and_keeps_the_steps(model, tmp_path):
    """Two Newton iterations cannot converge a strongly nonlinear static step (tip load P L^2/EI = 0.5
    in one step) when step cutting is off, so the run fails."""
    from gebeam.io.hdf5 import load_results

    no_cuts = "\nmax_cuts = 0" if "max_cuts" in {f.name for f in dataclasses.fields(Analysis)} else ""
    text = FREE.replace("force = [1.0, 0.0, 0.0]", "force = [0.0, 50.0, 0.0]").replace(
        'nodes = "bar.start"', 'nodes = "bar.end"').replace(
        "[analysis]", '[[supports]]\nnodes = "bar.start"\n\n[analysis]\nkind = "static"' + no_cuts).replace(
        "dt = 0.1", "dt = 0.1\n[analysis.newton]\nmax_iter = 2")
    model.write_text(text)
    p = gebeam("run", model)
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    assert "analysis failed: static step 1 (load factor 1) failed" in p.stderr and "2 Newton iterations" in p.stderr
    res = load_results(tmp_path / "free.h5")
    assert res.status == "failed" and "static step 1" in res.message
    assert res.n_steps == 1  # the initial state, kept


# ----------------------------------------------------------------------------------------------
# figures, exports and examples on a stored run
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    d = tmp_path_factory.mktemp("stored")
    (d / "free.toml").write_text(FREE)
    assert main(["run", str(d / "free.toml"), "-q"]) == 0
    return d / "free.h5"


def test_plot_snapshots_animate_and_bad_node(cli, stored):
    out = stored.with_name("tip.svg")
    p = cli("plot", stored, "--node", "bar.end", "--quantity", "ux,vx", "-o", out)
    assert p.returncode == 0, p.stderr
    assert "<svg" in out.read_text()
    assert_user_error(cli("plot", stored, "--node", "bar.edn", "--quantity", "ux"),
                      "unknown node set 'bar.edn' (did you mean 'bar.end'?)")
    assert_user_error(cli("plot", stored, "--node", "bar.end", "--quantity", "ux", "-o", out),
                      "tip.svg: file exists; use --overwrite")
    assert cli("plot", stored, "--node", "bar.end", "--quantity", "ux", "-o", out, "--overwrite").returncode == 0
    p = cli("snapshots", stored, "--every", "0.1")
    assert p.returncode == 0, p.stderr
    png = stored.with_name("free_snapshots.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    p = cli("animate", stored, "-o", stored.with_name("a.gif"))
    assert p.returncode == 0, p.stderr
    assert stored.with_name("a.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_export_csv_matches_the_results_and_vtk(cli, stored):
    import numpy as np

    from gebeam.io.hdf5 import load_results

    out = stored.with_name("end.csv")
    p = cli("export", stored, "--csv", "--node", "bar.end", "-o", out)
    assert p.returncode == 0, p.stderr
    rows = out.read_text().splitlines()
    header = rows[0].split(",")
    table = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    res = load_results(stored)
    assert np.array_equal(table[:, header.index("t")], res.t)
    assert np.allclose(table[:, header.index("ux")], res.history("bar.end", "ux"), rtol=1e-15, atol=0)
    assert_user_error(cli("export", stored, "--csv"), "--csv needs --node NAME")
    vtk = stored.with_name("vtk")
    p = cli("export", stored, "--vtk", vtk)  # XDMF by default, named after the results file
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == [str(vtk / "free.xmf")]
    assert sorted(f.name for f in vtk.iterdir()) == ["free.xdmf.h5", "free.xmf"]
    assert_user_error(cli("export", stored, "--vtk", vtk), "free.xmf: exists (use --overwrite to replace it)")
    p = cli("export", stored, "--vtk", vtk, "--format", "vtu")
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == [str(vtk / "free.pvd")]
    assert len(list(vtk.glob("free_*.vtu"))) == res.n_steps
    assert_user_error(cli("export", stored, "--csv", "--node", "bar.end", "--format", "vtu"),
                      "--format goes with --vtk")


def test_examples_list_and_copy(cli, tmp_path):
    from gebeam.io.model_file import load_model

    p = cli("examples")
    assert p.returncode == 0
    names = [ln.split()[0] for ln in p.stdout.splitlines()]
    assert "p4_flying_beam" in names and all(len(ln.split()) > 2 for ln in p.stdout.splitlines())
    p = cli("example", "p4_flying_beam", "-C", tmp_path)
    assert p.returncode == 0, p.stderr
    load_model(tmp_path / "p4_flying_beam.toml")  # a valid model file
    assert_user_error(cli("example", "p4_flying_beam", "-C", tmp_path), "file exists; use --overwrite")
    p = cli("example", "p4_flying_beam", "-o", tmp_path / "new" / "p4")  # a folder of its own, made
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "new" / "p4" / "p4_flying_beam.toml").is_file()


def test_example_run_shortened(tmp_path):
    """P4 shortened to t = 0.3, inside the pulse F = 8 along x: the trapezoidal rule gives the linear
    momentum h (F0 + F1)/2 per step exactly for a free body, so p_x = 8 * 0.3 (to the Newton tolerance)."""
    from gebeam.io.hdf5 import load_results

    out = tmp_path / "p4"  # not there yet: made
    p = gebeam("example", "p4_flying_beam", "--run", "--set", "analysis.t_end=0.3", "-o", out)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stdout.splitlines() if ln]
    written = lines[lines.index("files written:") + 1:]
    assert any(w.endswith(".gif") for w in written) and any(w.endswith(".png") for w in written)
    assert all(Path(w).parent == out for w in written)
    res = load_results(out / "p4_flying_beam.h5")
    # the run summary of `gebeam run`, before the files: its balance and momentum lines are those of
    # the stored results (the head line has the wall time)
    assert lines[0].startswith("completed: 3 time steps to t = 0.3, ")
    told = lines[1:lines.index("files written:")]
    assert told[0].startswith("time stepping ")  # where the time went, as `gebeam run` says
    assert told[1:] == [ln for ln in summary(res).splitlines()[1:] if not ln.startswith("time stepping")]
    assert res.t[-1] == pytest.approx(0.3)
    assert res.linear_momentum[-1, 0] == pytest.approx(2.4, rel=1e-7)


def test_a_missing_extra_is_named(tmp_path):
    """Model files need pydantic, which the `files` extra installs: without it, the command says
    so in one line (exit 2, no traceback)."""
    import subprocess
    import sys

    (tmp_path / "m.toml").write_text("schema_version = 1\n")
    code = "import sys; sys.modules['pydantic'] = None; from gebeam.cli import main; sys.exit(main(sys.argv[1:]))"
    out = subprocess.run([sys.executable, "-c", code, "run", str(tmp_path / "m.toml")], capture_output=True,
                         text=True, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert "pip install 'gebeam[files]'" in out.stderr and "Traceback" not in out.stderr
