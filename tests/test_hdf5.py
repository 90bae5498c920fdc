"""HDF5 results store: round trip, queries by node set, bad files, SIGKILL mid-run, exact resume.

Every comparison here is exact (``==`` on float64): the file stores the solver's float64 arrays
unchanged, and a resumed run restores the exact State, step times and step-size control, so the
Newmark steps after a restart are the same floating-point operations as without the restart.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

import gebeam as gb
from gebeam.io.hdf5 import SCHEMA_VERSION, ResultsFileError, ResultsWriter, load_results, resume

# P4, the seed's free-flying beam (references.md), with the rectangular pulse; EI = 500.
MODEL_SRC = textwrap.dedent("""
    import gebeam as gb

    def p4_model(EI=500.0):
        sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=(10, 10, 20))
        beam = gb.Line("beam", (6, 0, 0), (0, 8, 0), n_elements=5, order=2, section=sec)
        return gb.Model(beams=[beam], node_sets=[gb.NodeSet("tips", nodes=[10, 0])],
                        loads=[gb.PointLoad("beam.start", force=(8, 0, 0), moment=(0, 0, -80),
                                            amplitude=gb.Rectangular(t1=2.5))])
""")
_ns: dict = {}
exec(MODEL_SRC, _ns)
p4_model = _ns["p4_model"]

QUERIES = [("beam.end", q) for q in ("x", "uy", "vx", "ay", "wz", "rz", "angle_z")] + [
    ("tips", "ux"), ("beam", "rz"), ("all", "angle_z"), (3, "vy")]


def _run_to_file(path, t_end=1.0, dt=0.1, output_every=1, **kw):
    writer = ResultsWriter(path, model_text="p4 model\n  built in Python\n", meta={"case": "p4", "n": 5},
                           **kw)
    res = gb.run(p4_model(), gb.Analysis(t_end=t_end, dt=dt, output_every=output_every), observer=writer)
    writer.close("completed", "done")
    return res


def _same_state(a, b):
    for name in ("x", "q", "v", "a", "W", "A"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.t == b.t and a.dynamic == b.dynamic
    for (Qa, Ka), (Qb, Kb) in zip(a.gauss, b.gauss):
        assert np.array_equal(Qa, Qb) and np.array_equal(Ka, Kb)
    assert a.aux.keys() == b.aux.keys()
    for k in a.aux:
        assert np.array_equal(a.aux[k], b.aux[k])


def _same_result(stored, fresh):
    assert set(fresh.data) <= set(stored.data)
    for name, arr in fresh.data.items():
        assert np.array_equal(stored.data[name], arr, equal_nan=True), name


def test_round_trip_is_exact_and_queries_match(tmp_path):
    path = tmp_path / "run.h5"
    fresh = _run_to_file(path, t_end=1.0, dt=0.1, output_every=2)
    with load_results(path) as stored:
        assert stored.status == "completed" and stored.message == "done"
        assert stored.model_text == "p4 model\n  built in Python\n"  # verbatim
        assert stored.meta == {"case": "p4", "n": 5}
        assert stored.gebeam_version == gb.__version__ and stored.start_time and stored.end_time
        assert stored.run_info["dt"] == 0.1 and stored.run_info["integrator"] == "newmark"
        assert np.array_equal(stored.X, fresh.X) and np.array_equal(stored.Q0, fresh.Q0)
        assert all(np.array_equal(a, b) for a, b in zip(stored.conn, fresh.conn))
        assert stored.node_sets.keys() == fresh.node_sets.keys()
        # histories by node set read only their columns from the file; identical to the fresh ones
        for name, q in QUERIES:
            assert np.array_equal(stored.history(name, q), fresh.history(name, q)), (name, q)
        _same_result(stored, fresh)
        for name, q in QUERIES:  # and again with the fields loaded
            assert np.array_equal(stored.history(name, q), fresh.history(name, q)), (name, q)
        assert np.array_equal(stored.u, fresh.u) and np.array_equal(stored.total_energy, fresh.total_energy)
        _same_state(stored.final_state, fresh.final_state)
        assert [int(v) for v in stored.t * 10 + 0.5] == [0, 2, 4, 6, 8, 10]
    with h5py.File(path, "r") as f:  # plain h5py, as in docs/results-format.md
        assert f.attrs["schema_version"] == SCHEMA_VERSION
        n = int(f["progress"][0])
        assert f["fields/x"][:n].shape == (6, 11, 3)
        assert f["steps/newton_iterations"].shape == (10,)


def test_stored_result_continues_a_run(tmp_path):
    """A loaded result's final state starts a new run like the fresh one does."""
    path = tmp_path / "a.h5"
    fresh = _run_to_file(path, t_end=0.5, dt=0.1)
    with load_results(path) as stored:
        r1 = gb.solve_dynamic(p4_model(), 0.8, 0.1, initial_state=stored)
    r2 = gb.solve_dynamic(p4_model(), 0.8, 0.1, initial_state=fresh)
    _same_result(r1, r2)


def test_never_overwrites_without_permission(tmp_path):
    path = tmp_path / "run.h5"
    path.write_bytes(b"precious")
    with pytest.raises(FileExistsError, match="exists"):
        ResultsWriter(path, model_text="", meta={})
    assert path.read_bytes() == b"precious"
    _run_to_file(path, t_end=0.2, overwrite=True)
    with load_results(path) as r:
        assert r.n_steps == 3
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp-")]  # no temporary left


def test_failed_run_keeps_converged_steps_and_why(tmp_path):
    path = tmp_path / "fail.h5"
    writer = ResultsWriter(path, model_text="", meta={})
    # P4 at h = 1 fails after some steps: the step to t = 12 turns a node by 2.1 rad, rejected as a
    # spurious root (its successor failed to converge at t = 13 when it was taken)
    analysis = gb.Analysis(t_end=30.0, dt=1.0, max_cuts=0)
    with pytest.raises(gb.ConvergenceError) as err:
        gb.run(p4_model(), analysis, observer=writer)
    writer.close("failed", str(err.value))
    with load_results(path) as r:
        assert r.status == "failed" and "spurious root" in r.message
        # every converged step is stored (the initial state, then steps 1 .. failed step - 1)
        assert r.n_steps == err.value.result.n_steps == err.value.step >= 2
        assert np.array_equal(r.x, err.value.result.x)
        assert np.all(np.isfinite(r.x))


def test_bad_files_get_clear_errors(tmp_path):
    good = tmp_path / "good.h5"
    _run_to_file(good, t_end=0.3)
    text = tmp_path / "text.h5"
    text.write_text("time,ux\n0,0\n")
    with pytest.raises(ResultsFileError, match="not an HDF5 file"):
        load_results(text)
    cut = tmp_path / "cut.h5"
    data = good.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ResultsFileError, match="truncated"):
        load_results(cut)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1.0
    with pytest.raises(ResultsFileError, match="not a gebeam results file"):
        load_results(other)
    future = tmp_path / "future.h5"
    shutil.copy(good, future)
    with h5py.File(future, "r+") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(ResultsFileError, match=f"schema version {SCHEMA_VERSION + 1}"):
        load_results(future)
    with pytest.raises(FileNotFoundError):
        load_results(tmp_path / "missing.h5")


KILLED_RUN = MODEL_SRC + textwrap.dedent("""
    import sys
    from gebeam.io.hdf5 import ResultsWriter
    writer = ResultsWriter(sys.argv[1], model_text="p4", meta={}, flush_interval=0.05)
    gb.run(p4_model(), gb.Analysis(t_end=1000.0, dt=0.0625, output_every=3), observer=writer)
""")


def test_sigkill_keeps_steps_and_resume_is_bit_for_bit(tmp_path):
    path = tmp_path / "killed.h5"
    script = tmp_path / "run.py"
    script.write_text(KILLED_RUN)
    proc = subprocess.Popen([sys.executable, str(script), str(path)], stderr=subprocess.PIPE)
    rows, deadline = 0, time.monotonic() + 120
    try:
        while rows < 15 and time.monotonic() < deadline:  # the file is readable while the run goes
            time.sleep(0.05)
            if proc.poll() is not None:
                pytest.fail(f"writer died: {proc.stderr.read().decode()}")
            try:
                r = load_results(path)
            except (FileNotFoundError, ResultsFileError) as exc:  # not there yet, or no row flushed yet
                assert "no complete step" in str(exc) or isinstance(exc, FileNotFoundError)
                continue
            with r:
                rows = r.n_steps
                assert np.all(np.isfinite(r.x))
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    with load_results(path) as killed:  # opens after SIGKILL, with every flushed step
        assert killed.status == "running"
        n = killed.n_steps
        t_kill = float(killed.t[-1])
        assert n >= 15 and np.all(np.isfinite(killed.x))
        assert killed.final_state.t == t_kill  # the restart state is that of the last complete row
    t_end = 0.0625 * 3 * (n + 2) + 0.0625  # beyond the kill, on the grid, and not a stored multiple
    reference = gb.solve_dynamic(p4_model(), t_end, 0.0625, output_every=3)
    resumed = resume(path, t_end=t_end, model=p4_model())
    try:
        assert resumed.status == "completed"
        _same_result(resumed, reference)  # the whole history, killed part and resumed part
        _same_state(resumed.final_state, reference.final_state)
        assert resumed.n_steps == reference.n_steps > n
    finally:
        resumed.close()


def test_resume_extends_a_finished_run(tmp_path):
    path = tmp_path / "done.h5"
    _run_to_file(path, t_end=0.5, dt=0.125)
    extended = resume(path, t_end=1.0, model=p4_model())
    reference = gb.solve_dynamic(p4_model(), 1.0, 0.125)
    try:
        _same_result(extended, reference)
        _same_state(extended.final_state, reference.final_state)
        assert extended.t_end == 1.0 and extended.status == "completed"
    finally:
        extended.close()
    again = resume(path, model=p4_model())  # nothing left to do: the file stays as it is
    assert again.n_steps == reference.n_steps
    again.close()


class _Stop(Exception):
    pass


class _StoppingWriter(ResultsWriter):
    """Stops the run (like a kill after a flush) at the first stored row that was reached with a
    cut step size still in force, so the restart must restore the step-size control too."""

    def store(self, recorder, k, state):
        super().store(recorder, k, state)
        if recorder.march["level"] > 0:
            self.flush()
            self.f.close()
            raise _Stop


def test_resume_in_the_middle_of_cut_steps_from_the_embedded_model_text(tmp_path):
    from gebeam.io.model_file import dumps_model

    sys.path.insert(0, os.path.dirname(__file__))
    from test_stepping import p4_flexible  # P4 with EI = 250: needs cut steps near t = 17.5 at h = 0.5

    model, analysis = p4_flexible(), gb.Analysis(t_end=20.0, dt=0.5)
    path = tmp_path / "cut.h5"
    writer = _StoppingWriter(path, model_text=dumps_model(model, analysis), meta={})
    with pytest.raises(_Stop):
        gb.run(model, analysis, observer=writer)
    with load_results(path) as stopped:
        assert stopped.march["level"] > 0 and stopped.t[-1] < 20.0
    resumed = resume(path)  # the model comes from the embedded text
    reference = gb.run(p4_flexible(), analysis)
    try:
        assert reference.info["step_cuts"] > 0
        _same_result(resumed, reference)
        _same_state(resumed.final_state, reference.final_state)
    finally:
        resumed.close()


def test_streaming_run_keeps_one_step_in_memory_and_the_whole_history_in_the_file(tmp_path):
    """keep_history=False (what `gebeam run` does): the recorder holds one stored step whatever the
    run's length, and the file gets exactly the history of an in-memory run (bit for bit: the same
    arithmetic, only where the rows live differs)."""
    ref = gb.run(p4_model(), gb.Analysis(t_end=1.0, dt=0.1, output_every=2))
    path = tmp_path / "stream.h5"
    writer = ResultsWriter(path, model_text="", meta={})
    res = gb.run(p4_model(), gb.Analysis(t_end=1.0, dt=0.1, output_every=2), observer=writer, keep_history=False)
    writer.close("completed")
    assert res.n_steps == 1 and res.t[-1] == ref.t[-1] and "observer" in res.info["history"]
    assert np.array_equal(res.x[-1], ref.x[-1])
    with load_results(path) as r:
        assert r.n_steps == ref.n_steps == 6
        for name in ("t", "x", "q", "v", "a", "omega", "strain", "stress", "kinetic_energy", "angular_momentum"):
            assert np.array_equal(np.asarray(r.data[name]), ref.data[name]), name
        assert np.array_equal(np.asarray(r.data["newton_iterations"]), ref.data["newton_iterations"])
    with pytest.raises(ValueError, match="observer"):
        gb.run(p4_model(), gb.Analysis(t_end=0.2, dt=0.1), keep_history=False)


def test_rows_written_in_blocks_are_the_rows_written_one_by_one(tmp_path):
    """The writer keeps stored rows in memory until a flush and writes them as one block per field:
    the file is the same whether every row is flushed at once (flush_interval 0), rows wait for
    the byte limit (a few rows per block), or everything waits for close(); and what a reader sees
    mid-run (``progress``) always points at rows already written."""
    paths = {}
    for name, kw in (("each", {"flush_interval": 0.0}), ("bytes", {"flush_interval": 1e9, "buffer_bytes": 4000}),
                     ("close", {"flush_interval": 1e9, "buffer_bytes": 2**40})):
        paths[name] = tmp_path / f"{name}.h5"
        _run_to_file(paths[name], t_end=1.0, dt=0.05, **kw)
    with load_results(paths["each"]) as a:
        ref = {k: np.asarray(v) for k, v in a.data.items()}
        assert a.n_steps == 21
    for name in ("bytes", "close"):
        with load_results(paths[name]) as b:
            assert b.n_steps == 21
            for k, v in ref.items():
                assert np.array_equal(np.asarray(b.data[k]), v, equal_nan=True), (name, k)
    # mid-run: rows wait in memory, the file's progress counts only rows on disk
    writer = ResultsWriter(tmp_path / "mid.h5", model_text="", meta={}, flush_interval=1e9, buffer_bytes=2**40)
    seen = []

    class Peek:
        def store(self, recorder, k, state):
            writer.store(recorder, k, state)
            rows = int(writer.f["progress"][0])
            seen.append((k + 1, rows, writer.f["fields/t"].shape[0] >= rows))

        def close(self, *a):
            writer.close(*a)

    gb.run(p4_model(), gb.Analysis(t_end=0.5, dt=0.1), observer=Peek())
    writer.close("completed")
    assert seen[0][:2] == (1, 1)  # the first row is flushed at once (the file is valid from the start)
    assert all(ok for *_, ok in seen) and all(rows == 1 for _, rows, _ in seen[1:])  # the rest waited
    with load_results(tmp_path / "mid.h5") as r:
        assert r.n_steps == 6 and np.allclose(np.asarray(r.data["t"]), np.arange(6) * 0.1, rtol=0, atol=1e-12)


@pytest.mark.parametrize("integrator", ["generalized_alpha", "energy_momentum"])
def test_every_integrator_writes_and_resumes_bit_for_bit(integrator, tmp_path):
    """The other integrators through the results file: their state (with its integrator arrays,
    e.g. the algorithmic accelerations or the last increment) is checkpointed from the first row,
    and a run stopped at t = 0.5 and resumed to t = 1 equals an uninterrupted one bit for bit."""
    path = tmp_path / f"{integrator}.h5"
    writer = ResultsWriter(path, model_text="", meta={})
    gb.run(p4_model(), gb.Analysis(t_end=0.5, dt=0.125, integrator=integrator), observer=writer,
           keep_history=False)
    writer.close("completed")
    reference = gb.run(p4_model(), gb.Analysis(t_end=1.0, dt=0.125, integrator=integrator))
    resumed = resume(path, t_end=1.0, model=p4_model())
    try:
        assert resumed.status == "completed" and resumed.run_info["integrator"] == integrator
        _same_result(resumed, reference)
        _same_state(resumed.final_state, reference.final_state)
    finally:
        resumed.close()
