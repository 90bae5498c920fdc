"""Parameter studies (gebeam.study, gebeam.parameter_sweep, ``gebeam sweep``): study files validated,
designs checked against their definitions, outputs against the impulse of the seed's P4, execution on
a real dask.distributed LocalCluster of two worker processes (one of them killed midway), resume,
failing cases, and bit-identity with serial ``gebeam run`` runs.

Every case here is the seed's P4 flying beam (5 quadratic elements) cut to a few time steps, so that a
case takes tens of milliseconds and each test a few seconds (most of it the workers' start-up)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("xarray")
pytest.importorskip("zarr")

import gebeam as gb  # noqa: E402
from gebeam.cli import main  # noqa: E402
from gebeam.examples import EXAMPLES  # noqa: E402
from gebeam.parameter_sweep import StoreError, open_study_store  # noqa: E402
from gebeam.study import STATUS, StudyFileError, loads_study  # noqa: E402

P4 = EXAMPLES["p4_flying_beam"].cases[0].model_file

STUDY = """\
model = "p4.toml"
set = ["analysis.t_end=0.6"]

[design]
type = "grid"

[[parameters]]
name = "EI"
key = ["sections.spaghetti.EI1", "sections.spaghetti.EI2"]
values = [250.0, 500.0, 1000.0]

[[parameters]]
name = "t1"
key = "loads[0].amplitude.t1"
range = {start = 0.2, stop = 0.4, num = 3}

[[outputs]]
name = "x_final"
quantity = "x"
node = "beam.end"
stat = "final"

[[outputs]]
name = "uy_max"
quantity = "uy"
node = "beam.start"
stat = "max"

[[outputs]]
name = "px"
quantity = "linear_momentum_x"
stat = "final"

[[outputs]]
name = "energy"
quantity = "total_energy"
stat = "history"
"""


@pytest.fixture
def study_dir(tmp_path):
    shutil.copy(P4, tmp_path / "p4.toml")
    (tmp_path / "study.toml").write_text(STUDY)
    return tmp_path


@pytest.fixture(scope="module")
def cluster():
    """A real LocalCluster: two worker processes (with their nannies), one thread each."""
    import logging

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as c, Client(c) as client:
        yield c, client


def values(ds, name):
    return np.asarray(ds[name].values)


def same_bits(a, b):
    """Equal to the bit (NaN where the other is NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


OUTPUTS = ("x_final", "uy_max", "px", "energy", "status", "newton_iterations")


# ----------------------------------------------------------------------------------------------
# study files and designs
# ----------------------------------------------------------------------------------------------
def test_grid_design_and_overrides(study_dir):
    from gebeam.study import load_study

    s = load_study(study_dir / "study.toml")
    assert s.dims == ("EI", "t1") and s.shape == (3, 3) and s.n_cases == 9
    np.testing.assert_array_equal(s.columns["t1"], np.linspace(0.2, 0.4, 3))
    # C order: the last parameter varies fastest; every key of a parameter gets its value, after the study's set
    assert s.overrides(5) == ["analysis.t_end=0.6", "sections.spaghetti.EI1=500.0", "sections.spaghetti.EI2=500.0",
                              f"loads[0].amplitude.t1={float(np.linspace(0.2, 0.4, 3)[2])!r}"]
    assert s.time_grid.size == 7  # the base run's stored times: 0 .. 0.6 by dt = 0.1


def _sampled(kind, n, dist, seed=7):
    return loads_study(f"""
example = "p4_flying_beam"
[design]
type = "{kind}"
samples = {n}
seed = {seed}
[[parameters]]
key = "sections.spaghetti.EI1"
distribution = {dist}
[[parameters]]
key = "sections.spaghetti.rhoA"
distribution = {{type = "uniform", low = 0.5, high = 1.5}}
[[outputs]]
name = "E"
quantity = "total_energy"
stat = "final"
""")


def test_latin_hypercube_is_stratified_and_seeded():
    from scipy import stats

    n = 32
    s = _sampled("latin_hypercube", n, '{type = "normal", mean = 500.0, std = 40.0}')
    ei = np.array([p[0] for p in s.points])
    rho = np.array([p[1] for p in s.points])
    # the definition of a Latin hypercube: each of the n equal-probability strata of every marginal holds
    # exactly one sample (the normal's strata through its CDF, the uniform's directly)
    for u in (stats.norm.cdf(ei, loc=500.0, scale=40.0), (rho - 0.5) / 1.0):
        np.testing.assert_array_equal(np.sort(np.floor(u * n).astype(int)), np.arange(n))
    again = _sampled("latin_hypercube", n, '{type = "normal", mean = 500.0, std = 40.0}')
    assert again.points == s.points  # same seed, same cases
    other = _sampled("latin_hypercube", n, '{type = "normal", mean = 500.0, std = 40.0}', seed=8)
    assert other.points != s.points
    assert s.dims == ("case",) and s.shape == (n,)


def test_sobol_balance_and_lognormal():
    from scipy import stats

    n = 16
    s = _sampled("sobol", n, '{type = "lognormal", mu = 6.0, sigma = 0.2}')
    ei = np.array([p[0] for p in s.points])
    # a scrambled Sobol' net of 2^m points has one point in each dyadic interval of length 2^-m of every
    # coordinate; log(EI) ~ N(mu, sigma) maps them through the normal CDF of log(EI)
    u = stats.norm.cdf(np.log(ei), loc=6.0, scale=0.2)
    np.testing.assert_array_equal(np.sort(np.floor(u * n).astype(int)), np.arange(n))


def test_random_design_is_reproducible():
    a = _sampled("random", 5, '{type = "uniform", low = 100.0, high = 200.0}')
    b = _sampled("random", 5, '{type = "uniform", low = 100.0, high = 200.0}')
    assert a.points == b.points and all(100.0 <= p[0] < 200.0 for p in a.points)


BAD = [
    ('key = "sections.spaghetti.EII1"', "parameters[0].key", "EII1"),
    ('key = "analysis.dtt"', "parameters[0].key", "unknown key"),
    ('range = {start = 0.1, stop = 0.2, num = 0}', "parameters[0].range.num", "empty range"),
    ('distribution = {type = "gauss", mean = 1.0, std = 0.1}', "parameters[0].distribution.type",
     "unknown distribution"),
    ('distribution = {type = "normal", mean = 1.0, std = -0.1}', "parameters[0].distribution.std", "> 0"),
    ('distribution = {type = "uniform", low = 1.0}', "parameters[0].distribution.high", "missing"),
    ('values = []', "parameters[0].values", "non-empty"),
    ('range = {start = -1.0, stop = 2.0, num = 3, scale = "log"}', "parameters[0].range", "log range"),
]


@pytest.mark.parametrize("line, path, what", BAD)
def test_bad_study_files_exit_2_and_write_nothing(study_dir, capsys, line, path, what):
    text = STUDY.replace('range = {start = 0.2, stop = 0.4, num = 3}', line) if "key" not in line else \
        STUDY.replace('key = "loads[0].amplitude.t1"', line)
    # the bad parameter first, so that its path is parameters[0]
    head, rest = text.split("[[parameters]]", 1)
    first, second = rest.split("[[parameters]]", 1)
    second, tail = second.split("[[outputs]]", 1)
    text = head + "[[parameters]]" + second + "[[parameters]]" + first + "[[outputs]]" + tail
    study = study_dir / "study.toml"
    study.write_text(text)
    capsys.readouterr()
    assert main(["sweep", str(study), "--workers", "0", "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"study.toml: {path}:" in err and what in err, err
    assert not (study_dir / "study.zarr").exists()
    assert sorted(p.name for p in study_dir.iterdir()) == ["p4.toml", "study.toml"]


@pytest.mark.parametrize("edit, path, what", [
    (("stat = \"final\"", "stat = \"last\"", 1), "outputs[0].stat", "unknown stat"),
    (("node = \"beam.end\"", "node = \"beam.tip\"", 1), "outputs[0].node", "unknown node set"),
    (("type = \"grid\"", "type = \"lattice\"", 1), "design.type", "unknown design"),
    (("type = \"grid\"", "type = \"sobol\"\nsamples = 10", 1), "design.samples", "power of 2"),
    (("name = \"t1\"", "name = \"EI\"", 1), "parameters[1].name", "duplicate"),
    (("model = \"p4.toml\"", "model = \"p5.toml\"", 1), "model", "no such file"),
    (("[design]", "bogus = 1\n[design]", 1), "bogus", "unknown key"),
])
def test_more_bad_study_files(study_dir, edit, path, what):
    text = STUDY.replace(*edit)
    with pytest.raises(StudyFileError) as e:
        loads_study(text, "study.toml", base_dir=study_dir)
    assert e.value.path == path and what in str(e.value), str(e.value)


def test_bad_study_file_in_a_fresh_process(study_dir):
    """As a user runs it: exit 2, one line, no traceback, nothing written."""
    (study_dir / "study.toml").write_text(STUDY.replace("num = 3", "num = 0"))
    p = subprocess.run([sys.executable, "-m", "gebeam", "sweep", "study.toml"], cwd=study_dir, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip() == ("gebeam sweep: error: study.toml: parameters[1].range.num: empty range: num must "
                                "be >= 1, got 0")
    assert sorted(q.name for q in study_dir.iterdir()) == ["p4.toml", "study.toml"]


def test_missing_extra_names_it(study_dir, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "zarr", None)  # as if zarr were not installed
    assert main(["sweep", str(study_dir / "study.toml")]) == 2
    assert "pip install 'gebeam[sweep]'" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------
# outputs against a closed form
# ----------------------------------------------------------------------------------------------
def test_momentum_output_equals_the_applied_impulse(study_dir):
    """P4 flies free: its linear momentum after the pulse is the impulse the trapezoidal rule applies,
    F (t1 + h/2) for a pulse that ends on a step (F = 8, h = 0.1; README). Newton's relative
    residual 1e-9 bounds the momentum balance; 1e-9 relative is what remains of it here."""
    report = gb.sweep(study_dir / "study.toml", workers=0)
    ds = report.dataset
    t1 = ds["t1"].values
    expected = 8.0 * (t1 + 0.05)
    for ei in ds["EI"].values:
        np.testing.assert_allclose(ds["px"].sel(EI=ei).values, expected, rtol=1e-9)
    assert (values(ds, "status") == STATUS["completed"]).all() and report.completed == 9
    # the time histories are on the base run's grid: at t = 0 the beam is at rest, unstrained
    assert ds["energy"].sizes["time"] == 7 and np.all(ds["energy"].isel(time=0).values == 0.0)
    assert ds.attrs["study"] == STUDY and ds.attrs["model"] == P4.read_text() and ds.attrs["gebeam_version"]


# ----------------------------------------------------------------------------------------------
# execution on Dask, serial runs, gebeam run
# ----------------------------------------------------------------------------------------------
def test_local_cluster_serial_and_gebeam_run_agree_to_the_bit(study_dir, capsys):
    """The default execution (an embedded LocalCluster of 2 worker processes, via the command), the
    serial one (--workers 0) and serial gebeam run runs with the same --set values: the same bits."""
    study = study_dir / "study.toml"
    assert main(["sweep", str(study), "--workers", "2", "-o", str(study_dir / "dask.zarr")]) == 0
    out = capsys.readouterr().out
    assert "9 cases run (9 completed, 0 failed" in out and "2 local worker processes" in out
    assert main(["sweep", str(study), "--workers", "0", "-q", "-o", str(study_dir / "serial.zarr")]) == 0
    a, b = open_study_store(study_dir / "dask.zarr"), open_study_store(study_dir / "serial.zarr")
    for name in OUTPUTS:
        assert same_bits(values(a, name), values(b, name)), name
    from gebeam.study import load_study

    s = load_study(study)
    for case in (0, 7):
        h5 = study_dir / f"case{case}.h5"
        sets = [x for ov in s.overrides(case) for x in ("--set", ov)]
        assert main(["run", str(study_dir / "p4.toml"), *sets, "-o", str(h5), "-q"]) == 0
        with gb.load_results(h5) as res:
            i, j = np.unravel_index(case, s.shape)
            assert a["x_final"].values[i, j] == res.history("beam.end", "x")[-1]
            assert a["uy_max"].values[i, j] == np.max(res.history("beam.start", "uy"))
            assert a["px"].values[i, j] == res.linear_momentum[-1, 0]
            assert same_bits(a["energy"].values[i, j], res.kinetic_energy + res.strain_energy)


FAILING = STUDY.replace('values = [250.0, 500.0, 1000.0]', 'values = [250.0, -1.0]').replace(
    'name = "t1"\nkey = "loads[0].amplitude.t1"\nrange = {start = 0.2, stop = 0.4, num = 3}',
    'name = "max_iter"\nkey = "analysis.newton.max_iter"\nvalues = [25, 2]').replace(
    'set = ["analysis.t_end=0.6"]', 'set = ["analysis.t_end=0.6", "analysis.max_cuts=0"]')


def test_failing_cases_on_the_cluster(study_dir, cluster, monkeypatch, capsys):
    """A case the model rejects (EI < 0) and one that does not converge (2 Newton iterations allowed,
    no step cuts) are stored with NaN outputs, their status and message; the others complete. The
    cluster is an existing one, found by DASK_SCHEDULER_ADDRESS as on a user's machine."""
    (study_dir / "study.toml").write_text(FAILING)
    c, client = cluster
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", c.scheduler_address)
    capsys.readouterr()
    assert main(["sweep", str(study_dir / "study.toml")]) == 0  # failed cases are results, not an error
    out = capsys.readouterr().out
    assert f"the cluster at {c.scheduler_address} (2 workers)" in out
    assert "4 cases run (1 completed, 1 failed, 2 rejected by the model)" in out
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
    report = gb.sweep(study_dir / "study.toml", scheduler=c.scheduler_address, overwrite=True)
    assert "the cluster at" in report.where and report.workers == 2
    ds = report.dataset
    status = values(ds, "status")
    assert status.tolist() == [[STATUS["completed"], STATUS["failed"]], [STATUS["invalid"], STATUS["invalid"]]]
    assert (report.completed, report.failed, report.invalid) == (1, 1, 2)
    msg = values(ds, "message")
    assert "no convergence" in str(msg[0, 1]) and "time step 1" in str(msg[0, 1])
    assert "sections.spaghetti.EI1: must be > 0" in str(msg[1, 0])
    assert msg[0, 0] == ""
    assert np.isfinite(ds["x_final"].values[0, 0]) and np.isnan(ds["x_final"].values[0, 1])
    assert np.isnan(ds["energy"].values[1]).all()
    assert "case 1 (EI = 250.0, max_iter = 2)" in report.summary()


def test_a_worker_killed_midway_loses_no_case_and_writes_none_twice(study_dir, cluster):
    c, client = cluster
    (study_dir / "study.toml").write_text(STUDY.replace("num = 3", "num = 6"))  # 18 cases
    pids = list(client.run(os.getpid).values())
    assert len(pids) == 2
    killed = []

    def progress(done, failed, total):
        if done >= 2 and not killed:  # a batch of the victim is running or queued now
            os.kill(pids[0], signal.SIGKILL)
            killed.append(time.perf_counter())

    report = gb.sweep(study_dir / "study.toml", client=client, batch_size=1, progress=progress)
    assert killed, "the worker was not killed"
    assert report.ran == 18 and report.completed == 18
    assert (report.written == 1).all()  # each case written once
    ds = report.dataset
    assert (values(ds, "status") == STATUS["completed"]).all()
    # and every case is the one a serial sweep computes
    serial = gb.sweep(study_dir / "study.toml", study_dir / "serial.zarr", workers=0).dataset
    for name in OUTPUTS:
        assert same_bits(values(ds, name), values(serial, name)), name
    assert pids[0] not in client.run(os.getpid).values()  # the nanny started a new worker


def test_an_unreachable_scheduler_makes_no_store(study_dir):
    """On an existing cluster the store is made once the first tasks are out: a scheduler that
    cannot be reached raises (OSError, as Dask says it) and leaves nothing behind."""
    import dask

    store = study_dir / "study.zarr"
    with dask.config.set({"distributed.comm.timeouts.connect": "0.5s"}), pytest.raises(OSError):
        gb.sweep(study_dir / "study.toml", store, scheduler="tcp://127.0.0.1:9")
    assert not store.exists() and not store.with_name("study.zarr.partial").exists()


def test_resume_runs_only_the_pending_cases(study_dir):
    study = study_dir / "study.toml"
    stop = {"at": 4}

    def interrupt(done, failed, total):
        if done == stop["at"]:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        gb.sweep(study, workers=0, progress=interrupt)
    ds = open_study_store(study_dir / "study.zarr")
    assert int((values(ds, "status") == STATUS["completed"]).sum()) == 4
    assert np.isnan(values(ds, "x_final")).sum() == 5
    with pytest.raises(StoreError, match="exists; use --resume"):
        gb.sweep(study, workers=0)
    report = gb.sweep(study, workers=0, resume=True)
    assert report.ran == 5 and report.completed == 5
    full = gb.sweep(study, study_dir / "full.zarr", workers=0).dataset
    resumed = report.dataset
    for name in OUTPUTS:
        assert same_bits(values(resumed, name), values(full, name)), name
    assert gb.sweep(study, workers=0, resume=True).ran == 0  # nothing left
    # a store is resumed only by its own study
    study.write_text(STUDY.replace("1000.0", "2000.0"))
    with pytest.raises(StoreError, match="another study file"):
        gb.sweep(study, workers=0, resume=True)


def test_retry_failed_recomputes_failed_cases_with_new_settings(study_dir, capsys):
    """--resume keeps failed cases; --retry-failed runs them again (and only them: the completed ones
    keep their bits), here with a smaller time step given by --set, which the store records. A retried
    case equals a serial gebeam run with the new --set values, to the bit; a case the model rejects
    is rejected again."""
    study = study_dir / "study.toml"
    study.write_text(FAILING)
    assert main(["sweep", str(study), "--workers", "0", "-q"]) == 0
    before = open_study_store(study_dir / "study.zarr").load()
    assert values(before, "status").tolist() == [[1, 2], [3, 3]]
    assert main(["sweep", str(study), "--workers", "0", "-q", "--resume"]) == 0  # nothing pending: kept failed
    assert values(open_study_store(study_dir / "study.zarr"), "status").tolist() == [[1, 2], [3, 3]]
    capsys.readouterr()
    assert main(["sweep", str(study), "--workers", "0", "--resume", "--set", "analysis.dt=0.02"]) == 2
    assert "--retry-failed runs the failed cases again" in capsys.readouterr().err
    assert main(["sweep", str(study), "--workers", "0", "--retry-failed", "--set", "analysis.dt=0.02"]) == 0
    assert "3 cases run (1 completed, 0 failed, 2 rejected by the model)" in capsys.readouterr().out
    ds = open_study_store(study_dir / "study.zarr")
    assert values(ds, "status").tolist() == [[1, 1], [3, 3]]
    assert values(ds, "settings").tolist() == [[0, 1], [1, 1]]  # case 0 ran with the store's set, the others retried
    assert ds.attrs["retry_sets"] == [["analysis.t_end=0.6", "analysis.max_cuts=0", "analysis.dt=0.02"]]
    assert values(ds, "message")[0, 1] == "" and "EI1: must be > 0" in str(values(ds, "message")[1, 0])
    for name in ("x_final", "energy", "seconds"):  # the completed case is not run again
        assert same_bits(values(ds, name)[0, 0], values(before, name)[0, 0]), name
    h5 = study_dir / "retried.h5"
    sets = ["analysis.t_end=0.6", "analysis.max_cuts=0", "analysis.dt=0.02", "sections.spaghetti.EI1=250.0",
            "sections.spaghetti.EI2=250.0", "analysis.newton.max_iter=2"]
    assert main(["run", str(study_dir / "p4.toml"), *[x for v in sets for x in ("--set", v)], "-o", str(h5), "-q"]) == 0
    with gb.load_results(h5) as res:
        assert values(ds, "x_final")[0, 1] == res.history("beam.end", "x")[-1]
        assert values(ds, "px")[0, 1] == res.linear_momentum[-1, 0]
    # the energy history is on the base run's grid (dt = 0.1): the retried run's values at those times
    assert np.all(np.isfinite(values(ds, "energy")[0, 1]))
    capsys.readouterr()
    assert main(["sweep", str(study), "--workers", "0", "--retry-failed", "--overwrite"]) == 2
    assert "--retry-failed continues a store" in capsys.readouterr().err
    assert gb.sweep(study, workers=0, retry_failed=True, extra_set=["analysis.dt=0.02"]).ran == 2  # the rejected ones


def test_plot_of_study_stores(study_dir, capsys):
    study = study_dir / "study.toml"
    gb.sweep(study, workers=0)
    assert main(["plot", str(study_dir / "study.zarr")]) == 0
    png = study_dir / "study.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(study_dir / "study.zarr"), "--quantity", "px", "-o", str(study_dir / "px.svg")]) == 0
    assert (study_dir / "px.svg").read_text().lstrip().startswith("<?xml")
    capsys.readouterr()
    assert main(["plot", str(study_dir / "study.zarr"), "--quantity", "pxx", "-o", str(study_dir / "b.png")]) == 2
    assert "unknown output 'pxx' (did you mean 'px'?)" in capsys.readouterr().err
    # a sampled design: a scatter matrix
    (study_dir / "mc.toml").write_text(STUDY.replace('type = "grid"', 'type = "latin_hypercube"\nsamples = 6')
                                       .replace('values = [250.0, 500.0, 1000.0]',
                                                'distribution = {type = "lognormal", mu = 6.2, sigma = 0.3}'))
    gb.sweep(study_dir / "mc.toml", workers=0)
    assert main(["plot", str(study_dir / "mc.zarr")]) == 0
    assert (study_dir / "mc.png").stat().st_size > 10_000


def test_shipped_studies_validate_and_are_listed(tmp_path, capsys):
    from gebeam.examples import STUDIES
    from gebeam.study import load_study

    assert main(["examples"]) == 0
    listing = capsys.readouterr().out
    for name, (_, path) in STUDIES.items():
        assert name in listing
        assert main(["example", name, "-C", str(tmp_path)]) == 0
        copied = tmp_path / path.name
        assert copied.read_text() == path.read_text()
        s = load_study(copied)
        assert s.n_cases == (25 if name == "p4_ei_pulse" else 64)
        assert main(["sweep", str(copied), "--dry-run"]) == 0
        assert not copied.with_suffix(".zarr").exists()
    capsys.readouterr()
    assert main(["sweep", str(tmp_path / "p1_monte_carlo.toml"), "--workers", "2", "--scheduler", "tcp://x:1"]) == 2
    assert "--workers sets up a local cluster" in capsys.readouterr().err


def test_cases_reuse_a_system_only_where_the_mesh_allows(study_dir):
    """Consecutive cases of one process re-use its System (System.update_model); a parameter that
    changes the mesh gets a new one. Either way a case is the fresh run's, to the bit."""
    text = STUDY.replace('range = {start = 0.2, stop = 0.4, num = 3}', 'values = [5, 4, 5]').replace(
        'key = "loads[0].amplitude.t1"', 'key = "beams[0].n_elements"').replace('name = "t1"', 'name = "n"')
    (study_dir / "study.toml").write_text(text.replace("values = [250.0, 500.0, 1000.0]", "values = [250.0, 500.0]"))
    ds = gb.sweep(study_dir / "study.toml", workers=0, batch_size=6).dataset
    from gebeam.io.model_file import load_model
    from gebeam.study import load_study

    s = load_study(study_dir / "study.toml")
    for case in range(s.n_cases):
        model, analysis = load_model(study_dir / "p4.toml", s.overrides(case))
        res = gb.run(model, analysis)
        i, j = np.unravel_index(case, s.shape)
        assert ds["x_final"].values[i, j] == res.history("beam.end", "x")[-1]
        assert same_bits(ds["energy"].values[i, j], res.total_energy)


@pytest.mark.parametrize("sets", [
    ["sections.spaghetti.EI1=250.0", "sections.spaghetti.EI2=250.0"],
    ["loads[0].amplitude.t1=1.5", "loads[0].force[0]=4.0", "analysis.dt=0.05"],
    ["analysis.integrator=generalized_alpha", "analysis.integrator_parameters.rho_inf=0.5", "output.every=2"],
    ["sections.spaghetti.rhoA=2.0", "analysis.newton.max_iter=7", "analysis.t_end=0.3"],
    ["beams[0].n_elements=4"],  # a mesh table: checked with the mesh again
    ["sections.spaghetti.EI1=-1.0"],  # rejected: the same message
    ["loads[0].nodes=\"beam.tip\""],
    ["analysis.dt=0.0", "sections.spaghetti.GJ=0.0"],
])
def test_model_template_variants_equal_the_full_load(sets):
    """A case's model (ModelTemplate.variant: the base parsed and checked once, the case's values
    applied and validated again, the mesh checks skipped where no mesh table changes) is the one
    loads_model builds from the text with all the --set values: the same Model and Analysis, field
    by field (their reprs hold every value, to the bit: floats by repr), or the same error."""
    from gebeam.io.model_file import ModelFileError, ModelTemplate, loads_model

    text, fixed = P4.read_text(), ["analysis.t_end=0.6"]
    template = ModelTemplate(text, P4.name, fixed)
    try:
        full = loads_model(text, P4.name, fixed + sets)
    except ModelFileError as e:
        with pytest.raises(ModelFileError) as fast:
            template.variant(sets)
        assert str(fast.value) == str(e)
        return
    fast = template.variant(sets)
    assert repr(fast) == repr(full)
    assert fast[0].sections is not template.variant(sets)[0].sections  # each variant has objects of its own


def test_zip_design_pairs_values_and_checks_lengths(study_dir):
    text = STUDY.replace('type = "grid"', 'type = "zip"').replace(
        'range = {start = 0.2, stop = 0.4, num = 3}', 'values = [0.2, 0.3, 0.4]')
    s = loads_study(text, "study.toml", base_dir=study_dir)
    assert s.dims == ("case",) and s.points == [(250.0, 0.2), (500.0, 0.3), (1000.0, 0.4)]
    with pytest.raises(StudyFileError, match="parameters\\[1\\]: a zip design needs parameters of equal length"):
        loads_study(text.replace("[0.2, 0.3, 0.4]", "[0.2, 0.3]"), "study.toml", base_dir=study_dir)


class _Terminal:
    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_bar_shows_cases_failures_rate_and_eta():
    from gebeam.parameter_sweep import SweepProgress

    term = _Terminal()
    p = SweepProgress(stream=term, delay=0)
    p(0, 0, 10)
    time.sleep(0.3)
    p(4, 1, 10)
    p.bar.refresh()
    line = term.text.replace("\r", "\n").strip().splitlines()[-1]
    assert "4/10" in line and "1 failed" in line and "case/s" in line and "<" in line, line  # ETA: <mm:ss
    p(10, 1, 10)
    p.clear()
    quiet = _Terminal()
    quiet.isatty = lambda: False
    q = SweepProgress(stream=quiet, delay=0)
    q(1, 0, 2)
    q.clear()
    assert quiet.text == ""  # not a terminal: no progress bar
