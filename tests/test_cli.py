"""The gebeam command as a user runs it (subprocesses): success paths, every class of bad input, --help."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys

import pytest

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

have_hdf5 = importlib.util.find_spec("gebeam.io.hdf5") is not None
needs_hdf5 = pytest.mark.skipif(not have_hdf5, reason="gebeam.io.hdf5 (results writer) not in this tree yet")


def gebeam(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "gebeam", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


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


# ----------------------------------------------------------------------------------------------
# help
# ----------------------------------------------------------------------------------------------
def test_help_of_the_command_and_every_subcommand():
    top = gebeam("--help")
    assert top.returncode == 0
    commands = ["run", "plot", "snapshots", "animate", "export", "examples", "example"]
    for c in commands:
        assert re.search(rf"^\s+{c}\s", top.stdout, re.M), c
    assert "Exit status" in top.stdout
    for c in commands:
        h = gebeam(c, "--help")
        assert h.returncode == 0 and h.stdout.startswith(f"usage: gebeam {c}"), c
    run = gebeam("run", "--help").stdout
    for opt in ("-o", "--set", "--overwrite", "--resume", "--t-end", "--quiet"):
        assert opt in run


def test_no_command_prints_help_and_fails():
    p = gebeam()
    assert p.returncode == 2 and "usage: gebeam" in p.stdout


# ----------------------------------------------------------------------------------------------
# bad input: exit 2, one line, no traceback, nothing written
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("old,new,fragments", [
    ("n_elements = 2", "n_elemnts = 2",
     ["free.toml: beams[0].n_elemnts: unknown key (did you mean 'n_elements'?)"]),
    ("t0 = 0.0, t1 = 0.2", "t0 = 0.3, t1 = 0.2", ["free.toml: loads[0].amplitude.t1: must be >= t0"]),
    ('nodes = "bar.start"', 'nodes = "bar.begin"',
     ["free.toml: loads[0].nodes: undefined node set 'bar.begin'"]),
    ("dt = 0.1", "dt = nan", ["free.toml: analysis.dt: must be a finite number"]),
    ("[analysis]", "[analysis", ["free.toml: not valid TOML"]),
])
def test_bad_model_file(tmp_path, old, new, fragments):
    p = tmp_path / "free.toml"
    p.write_text(FREE.replace(old, new))
    assert_user_error(gebeam("run", p), *fragments)
    assert not (tmp_path / "free.h5").exists()


def test_bad_override_and_options(model, tmp_path):
    """The in-process tests of test_model_file.py cover every validation error; here each class of bad
    input is run once through the command."""
    assert_user_error(gebeam("run", model, "--set", "beams[3].n_elements=2"), "beams[3] does not exist")
    assert_user_error(gebeam("run", model, "--t-end", "0"), "analysis.t_end: must be > 0")
    assert_user_error(gebeam("run", model, "--bogus"), "unrecognized arguments: --bogus")
    assert_user_error(gebeam("run", model, "--t-end", "soon"), "invalid float value: 'soon'")
    assert_user_error(gebeam("run", tmp_path / "missing.toml"), "missing.toml: no such file")
    assert_user_error(gebeam("plot", tmp_path / "missing.h5", "--node", "bar.end", "--quantity", "ux"),
                      "missing.h5: no such file")
    assert_user_error(gebeam("plot", tmp_path / "x.h5", "--node", "bar.end", "--quantity", "ux,uxx"),
                      "unknown quantity 'uxx' (did you mean 'ux'?)")
    assert_user_error(gebeam("export", tmp_path / "x.h5"), "one of the arguments --vtk --csv is required")
    assert not list(tmp_path.glob("*.h5"))


def test_existing_results_are_not_overwritten(model, tmp_path):
    out = tmp_path / "free.h5"
    out.write_bytes(b"precious")
    assert_user_error(gebeam("run", model), "free.h5: results file exists; use --overwrite")
    assert out.read_bytes() == b"precious"


def test_results_may_not_replace_the_model(model):
    assert_user_error(gebeam("run", model, "-o", model, "--overwrite"), "would replace the model file")
    assert model.read_text() == FREE


# ----------------------------------------------------------------------------------------------
# success and failure of a run
# ----------------------------------------------------------------------------------------------
@needs_hdf5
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
    res = load_results(out)
    assert res.t[-1] == pytest.approx(0.4)
    assert res.linear_momentum[-1, 0] == pytest.approx(0.25, rel=1e-7)
    assert "(0.25, " in p.stdout.split("linear momentum: ")[1].split("\n")[0]
    # the stored model is the one that ran, overrides included
    p = gebeam("run", model, "--overwrite", "--set", "analysis.dt=0.05", "--t-end", "0.3", "-q")
    assert p.returncode == 0 and p.stdout == "", p.stderr
    res = load_results(out)
    assert len(res.t) == 7 and res.t[-1] == pytest.approx(0.3)
    # 0.2 + h/2 with h = 0.05
    assert res.linear_momentum[-1, 0] == pytest.approx(0.225, rel=1e-7)


@needs_hdf5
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


@needs_hdf5
def test_failed_analysis_exits_1_and_keeps_the_steps(model, tmp_path):
    """Two Newton iterations cannot converge a strongly nonlinear static step (tip load P L^2/EI = 0.5
    in one step); a static analysis has no step cutting, so the run fails."""
    from gebeam.io.hdf5 import load_results

    text = FREE.replace("force = [1.0, 0.0, 0.0]", "force = [0.0, 50.0, 0.0]").replace(
        'nodes = "bar.start"', 'nodes = "bar.end"').replace(
        "[analysis]", '[[supports]]\nnodes = "bar.start"\n\n[analysis]\nkind = "static"').replace(
        "dt = 0.1", "dt = 0.1\n[analysis.newton]\nmax_iter = 2")
    model.write_text(text)
    p = gebeam("run", model)
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    assert "analysis failed: static step 1 (load factor 1) failed after 2 Newton iterations" in p.stderr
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
    p = gebeam("run", d / "free.toml", "-q")
    assert p.returncode == 0, p.stderr
    return d / "free.h5"


@needs_hdf5
def test_plot_snapshots_and_bad_node(stored):
    out = stored.with_name("tip.svg")
    p = gebeam("plot", stored, "--node", "bar.end", "--quantity", "ux,vx", "-o", out)
    assert p.returncode == 0, p.stderr
    assert out.read_text().lstrip().startswith("<?xml") and "<svg" in out.read_text()
    assert_user_error(gebeam("plot", stored, "--node", "bar.edn", "--quantity", "ux"),
                      "unknown node set 'bar.edn' (did you mean 'bar.end'?)")
    assert_user_error(gebeam("plot", stored, "--node", "bar.end", "--quantity", "ux", "-o", out),
                      "tip.svg: file exists; use --overwrite")
    p = gebeam("snapshots", stored, "--every", "0.1")
    assert p.returncode == 0, p.stderr
    png = stored.with_name("free_snapshots.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@needs_hdf5
def test_export_csv_matches_the_results(stored):
    import numpy as np

    from gebeam.io.hdf5 import load_results

    out = stored.with_name("end.csv")
    p = gebeam("export", stored, "--csv", "--node", "bar.end", "-o", out)
    assert p.returncode == 0, p.stderr
    rows = out.read_text().splitlines()
    header = rows[0].split(",")
    table = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    res = load_results(stored)
    assert np.allclose(table[:, header.index("t")], res.t, rtol=0, atol=0)
    assert np.allclose(table[:, header.index("ux")], res.history("bar.end", "ux"), rtol=1e-15, atol=0)
    assert_user_error(gebeam("export", stored, "--csv"), "--csv needs --node NAME")


def test_bad_results_file(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    line = assert_user_error(gebeam("plot", bad, "--node", "end", "--quantity", "ux"))
    assert "bad.h5" in line


def test_examples_list_copy_and_run(tmp_path):
    p = gebeam("examples")
    assert p.returncode == 0
    names = [ln.split()[0] for ln in p.stdout.splitlines()]
    assert "p4_flying_beam" in names and all(len(ln.split()) > 2 for ln in p.stdout.splitlines())
    p = gebeam("example", "p4_flying_beam", "-C", tmp_path)
    assert p.returncode == 0, p.stderr
    copied = tmp_path / "p4_flying_beam.toml"
    from gebeam.io.model_file import load_model

    load_model(copied)  # a valid model file
    assert_user_error(gebeam("example", "p4_flying_beam", "-C", tmp_path), "file exists; use --overwrite")
    assert_user_error(gebeam("example", "p4_flyng_beam"), "unknown example 'p4_flyng_beam' (did you mean")


@needs_hdf5
def test_example_run_shortened(tmp_path):
    """P4 shortened to t = 0.3, inside the pulse F = 8 along x: the trapezoidal rule gives the linear
    momentum h (F0 + F1)/2 per step exactly for a free body, so p_x = 8 * 0.3 (to the Newton tolerance)."""
    from gebeam.io.hdf5 import load_results

    p = gebeam("example", "p4_flying_beam", "--run", "--set", "analysis.t_end=0.3", "-C", tmp_path, "-q")
    assert p.returncode == 0, p.stderr
    written = [ln for ln in p.stdout.splitlines() if ln]
    assert any(w.endswith(".gif") for w in written) and any(w.endswith(".png") for w in written)
    res = load_results(tmp_path / "p4_flying_beam.h5")
    assert res.t[-1] == pytest.approx(0.3)
    assert res.linear_momentum[-1, 0] == pytest.approx(2.4, rel=1e-7)
