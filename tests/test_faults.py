"""Fault injection (issue 21): a results file that says "completed" is complete and true.

Real faults, no mocks: a file-size limit (RLIMIT_FSIZE, which makes the kernel refuse writes past
it with EFBIG, as a full disk refuses them with ENOSPC) set in a child process, a small tmpfs when
the tests run as root, SIGKILL of a running ``gebeam run`` at random moments, and stdout a pipe
whose reader has gone.  Each run is compared with an uninterrupted reference to the bit.
Spurious-root steps are tests/test_step_check.py; huge meshes are refused in test_resources.py.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

pytest.importorskip("h5py")

from gebeam.cli import main  # noqa: E402
from gebeam.examples import MODEL_DIR  # noqa: E402
from gebeam.io.hdf5 import ResultsFileError, ResultsWriteError, load_results  # noqa: E402

# seed P3 (follower load), 21 nodes, 5.2 kB per stored row with the sections, 0.85 MB of empty
# chunks and mesh: to t = 2 the file grows to 1.9 MB
T_END = 2.0
LIMITED = textwrap.dedent("""
    import resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of the signal
    limit = int(sys.argv[1])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    from gebeam.cli import main
    sys.exit(main(sys.argv[2:]))
""")


def _gebeam(*args, limit=None, timeout=300):
    """``gebeam ARGS`` in a fresh interpreter, with writes past ``limit`` bytes refused."""
    if limit is None:
        cmd = [sys.executable, "-m", "gebeam", *map(str, args)]
    else:
        cmd = [sys.executable, "-c", LIMITED, str(int(limit)), *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def p3(tmp_path_factory):
    d = tmp_path_factory.mktemp("p3")
    model = d / "p3.toml"
    shutil.copy(MODEL_DIR / "p3_follower.toml", model)
    text = model.read_text().replace("t_end = 10.0", f"t_end = {T_END}")
    model.write_text(text)
    ref = d / "reference.h5"
    proc = _gebeam("run", model, "-o", ref, "-q")
    assert proc.returncode == 0, proc.stderr
    return model, ref


def _same_rows(a, b, n=None):
    """The first ``n`` rows (all of b's) of every field and step statistic equal to the bit."""
    for name in b.data:
        x, y = np.asarray(a.data[name]), np.asarray(b.data[name])
        k = len(y) if n is None else min(n, len(y))
        if name in ("step_time", "newton_iterations", "newton_residual", "step_cuts", "substeps", "min_step"):
            k = len(y) if n is None else min(n - 1, len(y))  # one statistic per step, none for row 0
        assert len(x) >= k and np.array_equal(x[:k], y[:k], equal_nan=True), name


def _one_error_line(proc, *fragments):
    assert "Traceback" not in proc.stderr + proc.stdout and "Exception ignored" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def test_disk_full_during_a_run_then_resume(p3, tmp_path):
    model, ref = p3
    out = tmp_path / "full.h5"
    proc = _gebeam("run", model, "-o", out, limit=1.5e6)
    assert proc.returncode == 1
    line = _one_error_line(proc, "writing results failed", "File too large", "gebeam run --resume")
    with load_results(out) as r, load_results(ref) as reference:
        assert r.status == "failed" and "File too large" in r.message
        assert 1 <= r.n_steps < reference.n_steps and f"the {r.n_steps} stored steps" in line
        _same_rows(r, reference, r.n_steps)  # what the file holds is true
    proc = _gebeam("run", "--resume", out, "-q")  # the space is back
    assert proc.returncode == 0, proc.stderr
    with load_results(out) as r, load_results(ref) as reference:
        assert r.status == "completed" and r.n_steps == reference.n_steps
        _same_rows(r, reference)


def test_disk_full_during_a_resume(p3, tmp_path):
    model, ref = p3
    out = tmp_path / "half.h5"
    assert _gebeam("run", model, "-o", out, "-q", "--t-end", T_END / 2).returncode == 0
    size, full = out.stat().st_size, ref.stat().st_size
    before = out.read_bytes()
    # no room for the copy a resume continues in: refused, the file untouched
    proc = _gebeam("run", "--resume", out, "--t-end", T_END, limit=size // 2)
    assert proc.returncode == 1
    _one_error_line(proc, "cannot continue the run", "ulimit -f", "the file is unchanged")
    assert out.read_bytes() == before
    # room for the copy, not for the rest of the run
    proc = _gebeam("run", "--resume", out, "--t-end", T_END, limit=size + (full - size) // 3)
    assert proc.returncode == 1
    _one_error_line(proc, "writing results failed", "gebeam run --resume")
    with load_results(out) as r, load_results(ref) as reference:
        assert r.status == "failed"
        n = r.n_steps
        assert n >= 101 and n < reference.n_steps  # the first half, and perhaps some of the rest
        _same_rows(r, reference, n)
    proc = _gebeam("run", "--resume", out, "-q")
    assert proc.returncode == 0, proc.stderr
    with load_results(out) as r, load_results(ref) as reference:
        assert r.status == "completed"
        _same_rows(r, reference)


def test_write_failure_in_the_writer_keeps_progress_at_the_durable_rows(p3, tmp_path):
    """The API: flushing every row, a write refused at row k leaves /progress at row k - 1
    (measured: the rows before the failure all read back equal to the reference)."""
    model, ref = p3
    out = tmp_path / "api.h5"
    code = textwrap.dedent(f"""
        import resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1_500_000, 1_500_000))
        import gebeam as gb
        from gebeam.io.hdf5 import ResultsWriter, ResultsWriteError
        from gebeam.io.model_file import load_model
        model, analysis = load_model({str(model)!r})
        w = ResultsWriter({str(out)!r}, model_text="", meta={{}}, flush_interval=0.0)
        try:
            gb.run(model, analysis, observer=w, keep_history=False)
        except ResultsWriteError as e:
            try:
                w.close("failed", str(e))
            except ResultsWriteError:
                print("closed after the failure")
            print("failed:", e)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert "failed:" in proc.stdout and "File too large" in proc.stdout
    with load_results(out) as r, load_results(ref) as reference:
        assert r.status == "failed" and 20 < r.n_steps < reference.n_steps
        _same_rows(r, reference, r.n_steps)
        assert r.final_state.t == r.t[-1]  # the restart state is the last durable row's


def test_a_failed_writer_refuses_more_rows(tmp_path):
    import gebeam as gb
    from gebeam.io.hdf5 import ResultsWriter

    w = ResultsWriter(tmp_path / "x.h5", model_text="", meta={})
    w.failed = "x.h5: writing results failed: injected"
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1, EI2=1, GJ=1, rhoA=1, rhoI=1)
    m = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, section=sec)],
                 supports=[gb.Clamped("b.start")])
    with pytest.raises(ResultsWriteError, match="injected"):
        gb.run(m, gb.Analysis(t_end=0.2, dt=0.1), observer=w)
    assert not (tmp_path / "x.h5").exists()  # nothing half-written


@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("mount"), reason="mounting a tmpfs needs root")
def test_full_tmpfs(p3, tmp_path):
    model, ref = p3
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1500k", "tmpfs", str(mnt)]).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = mnt / "run.h5"
        proc = _gebeam("run", model, "-o", out)
        assert proc.returncode == 1
        _one_error_line(proc, "No space left on device", "gebeam run --resume")
        with load_results(out) as r, load_results(ref) as reference:
            assert r.status == "failed" and r.n_steps >= 1
            _same_rows(r, reference, r.n_steps)
        proc = _gebeam("run", "--resume", out)  # still full: refused, file unchanged
        assert proc.returncode == 1
        _one_error_line(proc, "MiB free", "the file is unchanged")
        assert subprocess.run(["mount", "-o", "remount,size=8m", str(mnt)]).returncode == 0
        proc = _gebeam("run", "--resume", out, "-q")
        assert proc.returncode == 0, proc.stderr
        with load_results(out) as r, load_results(ref) as reference:
            assert r.status == "completed"
            _same_rows(r, reference)
    finally:
        subprocess.run(["umount", "-l", str(mnt)])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_sigkill_at_a_random_moment_then_resume_to_the_bit(p3, tmp_path, seed):
    model, ref = p3
    out = tmp_path / "killed.h5"
    rng = random.Random(seed)
    proc = subprocess.Popen([sys.executable, "-m", "gebeam", "run", str(model), "-o", str(out), "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    # from before the first row to the end of the run (the process' start takes 1 to 3 s here)
    time.sleep(rng.uniform(0.5, 4.0))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    for _ in range(3):  # resume until complete (a run killed before its first row starts again)
        if not out.exists():
            args = ("run", model, "-o", out, "-q")
        else:
            try:
                with load_results(out) as r:
                    if r.status == "completed":
                        break
            except ResultsFileError as exc:  # killed between making its file and its first row:
                assert "no complete step yet" in str(exc)  # --resume runs it from the start
            args = ("run", "--resume", out, "-q")
        p = _gebeam(*args)
        assert p.returncode == 0, p.stderr
    with load_results(out) as r, load_results(ref) as reference:
        assert r.status == "completed"
        _same_rows(r, reference)
        assert np.array_equal(r.final_state.x, reference.final_state.x)


# a run killed in the instant between making its file and storing its first step: the process
# ends (os._exit, as SIGKILL would: no cleanup) right after the file is made
KILLED_AFTER_CREATE = textwrap.dedent("""
    import os, sys
    from gebeam.io import hdf5
    made = hdf5.ResultsWriter._create
    def create_then_die(self, *args):
        made(self, *args)
        os._exit(9)
    hdf5.ResultsWriter._create = create_then_die
    from gebeam.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def test_killed_before_its_first_step_resumes_from_the_start(p3, tmp_path):
    """``--resume`` of a file that holds no complete step runs its stored model from the start, in
    place: the same rows, to the bit, as the uninterrupted run (a plain ``gebeam run`` would refuse
    the existing file, and ``load_results`` refuses it: nothing in it to keep)."""
    model, ref = p3
    out = tmp_path / "started.h5"
    p = subprocess.run([sys.executable, "-c", KILLED_AFTER_CREATE, "run", str(model), "-o", str(out), "-q"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 9 and out.exists(), p.stderr
    with pytest.raises(Exception, match="no complete step yet"):
        load_results(out)
    p = _gebeam("run", "--resume", out, "-q")
    assert p.returncode == 0, p.stderr
    with load_results(out) as r, load_results(ref) as reference:
        assert r.status == "completed"
        assert r.meta == reference.meta  # the stored model and settings kept
        _same_rows(r, reference)
        assert np.array_equal(r.final_state.x, reference.final_state.x)


# ------------------------------------------------------------------------------------------
# every command with stdout a pipe whose reader has gone
def _closed_stdout(monkeypatch):
    r, w = os.pipe()
    os.close(r)  # the reader has gone: writes raise BrokenPipeError (Python ignores SIGPIPE)
    stream = os.fdopen(w, "w")
    monkeypatch.setattr(sys, "stdout", stream)
    return stream


@pytest.mark.parametrize("args", [
    ["--version"], ["--help"], ["run", "--help"], ["examples"], ["example", "p2_robot_arm", "-C", "{d}"],
    ["run", "{model}", "-o", "{d}/r.h5"], ["run", "--resume", "{d}/r.h5", "--t-end", "2.2"],
    ["plot", "{ref}", "--node", "beam.end", "--quantity", "uy", "-o", "{d}/p.png"],
    ["snapshots", "{ref}", "--every", "1", "-o", "{d}/s.png"],
    ["export", "{ref}", "--csv", "--node", "beam.end", "-o", "{d}/e.csv"],
    ["export", "{ref}", "--vtk", "{d}/vtk"],
    ["compile", "--help"],
], ids=lambda a: " ".join(a[:2]))
def test_every_command_into_a_closed_pipe(args, p3, tmp_path, monkeypatch, capfd):
    model, ref = p3
    if args[:2] == ["run", "--resume"]:
        shutil.copy(ref, tmp_path / "r.h5")
    argv = [a.format(d=tmp_path, model=model, ref=ref) for a in args]
    stream = _closed_stdout(monkeypatch)
    try:
        code = main(argv)
    finally:
        try:
            stream.close()
        except BrokenPipeError:
            pass
    err = capfd.readouterr().err
    assert code == 0 and "Traceback" not in err and "BrokenPipe" not in err, err
    if args[0] == "run" and "--help" not in args:
        with load_results(tmp_path / "r.h5") as r:  # the run itself is complete
            assert r.status == "completed"


def test_run_piped_to_head_in_a_shell(p3, tmp_path):
    if not shutil.which("sh") or not shutil.which("head"):
        pytest.skip("no sh/head")
    model, _ = p3
    out = tmp_path / "h.h5"
    cmd = f"'{sys.executable}' -m gebeam run '{model}' -o '{out}' | head -1"
    proc = subprocess.run(["sh", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr
    assert proc.stdout.startswith("completed:") and len(proc.stdout.splitlines()) == 1
    with load_results(out) as r:
        assert r.status == "completed"


def test_results_file_mode_follows_the_umask(p3, tmp_path):
    model, _ = p3
    old = os.umask(0o022)
    try:
        assert main(["run", str(model), "-o", str(tmp_path / "m.h5"), "-q", "--t-end", "0.05"]) == 0
    finally:
        os.umask(old)
    assert (tmp_path / "m.h5").stat().st_mode & 0o777 == 0o644


def test_messages_name_the_users_paths(p3, tmp_path, capsys):
    model, _ = p3
    assert main(["run", str(model), "-o", str(tmp_path / "nodir" / "x.h5"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "nodir: no such directory" in err and ".tmp-" not in err
    (tmp_path / "adir").mkdir()
    assert main(["run", str(model), "-o", str(tmp_path / "adir"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "is a directory" in err and "exists" not in err


def test_results_write_error_is_an_oserror():
    assert issubclass(ResultsWriteError, OSError)
