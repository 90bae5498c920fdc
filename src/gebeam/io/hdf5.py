"""HDF5 results store: written while the run goes, readable while it runs, restartable.

A :class:`ResultsWriter` is an observer of :func:`gebeam.run` / :func:`gebeam.solve_dynamic`: after
every stored step it appends the step's fields to extendible datasets and keeps the full solver
state of the newest stored step, so that :func:`resume` can continue a stopped or killed run
exactly where it was.  :func:`load_results` gives a :class:`~gebeam.results.Result` back, reading
the arrays from the file only when they are used.  The layout is described in
``docs/results-format.md``.

Crash safety (how a file that was killed with SIGKILL still opens):

* The file is built with all its datasets under a temporary name, closed cleanly and only then
  renamed to its final name (``os.link``, so an existing file is never replaced unless
  ``overwrite=True``, and then atomically with ``os.replace``).
* It is then reopened in HDF5's single-writer/multiple-reader (SWMR) mode, whose metadata writes
  are ordered so that the file is consistent on disk at every moment; readers may open it while
  the run goes (``h5py.File(path, "r", swmr=True)``; :func:`load_results` does this by itself).
* Rows are appended as they come; at most every ``flush_interval`` seconds (default 1 s) the
  writer flushes, then records how many rows are complete in ``/progress`` and flushes again.
  Readers trust ``/progress``, never the dataset extents, so a row that was half written when the
  process died is ignored.  The solver state for restarts lives in two alternating slots
  (``/checkpoint/slot0`` and ``slot1``); ``/progress`` names the complete one.

>>> import gebeam as gb, numpy as np, tempfile, os
>>> from gebeam.io.hdf5 import ResultsWriter, load_results
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
>>> path = os.path.join(tempfile.mkdtemp(), "run.h5")
>>> writer = ResultsWriter(path, model_text="# built in Python", meta={"case": "doctest"})
>>> res = gb.run(model, gb.Analysis(t_end=0.2, dt=0.1), observer=writer)
>>> writer.close("completed")
>>> stored = load_results(path)
>>> stored.status, stored.n_steps, bool(np.all(stored.history("b.end", "uy") == res.history("b.end", "uy")))
('completed', 3, True)
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time as _time
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

__all__ = ["ResultsWriter", "ResultsFileError", "ResultsWriteError", "load_results", "resume", "SCHEMA_VERSION",
           "StoredResult"]

SCHEMA_VERSION = 1
FORMAT = "gebeam-results"
STATUS_LEN = 16
MESSAGE_LEN = 4096
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


class ResultsFileError(Exception):
    """A results file that cannot be used: not HDF5, truncated or damaged, not written by gebeam,
    or from an incompatible schema version."""


class ResultsWriteError(OSError):
    """Writing a results file failed (a full disk, a quota, an I/O error): the rows made durable
    before the failure stay readable, the status is never "completed", and ``gebeam run --resume``
    continues the run once the cause is removed."""


def _why(exc: BaseException) -> str:
    """The operating system's reason inside an HDF5 error (``errno = 28, error message = 'No space
    left on device'``), or the error itself."""
    import re

    text = str(exc)
    m = re.search(r"errno = (\d+), error message = '([^']*)'", text)
    if m:
        return f"{m.group(2)} (errno {m.group(1)})"
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror} (errno {exc.errno})"
    return text.splitlines()[0] if text else type(exc).__name__


_H5_ERRORS: list = []  # HDF5 errors h5py could only raise in a destructor (see _Unraisable)


_PREVIOUS_HOOK = [sys.unraisablehook]


def _hook(unraisable, errors=_H5_ERRORS, previous=_PREVIOUS_HOOK):  # bound now: used at shutdown too
    exc = unraisable.exc_value
    if isinstance(exc, (RuntimeError, OSError)) and ("h5py" in str(unraisable.object or "")
                                                     or "write failed" in str(exc)):
        errors.append(exc)  # a write that failed while h5py released an object
        return
    previous[0](unraisable)


class _Unraisable:
    """Collects the exceptions Python can only report as "Exception ignored in": h5py raises the
    errors of HDF5 writes done when an object is released in its destructor, where they are
    otherwise printed and lost (a full disk then goes unnoticed).  The hook that keeps them is
    installed with the first results writer and stays: objects of a failed file are released at
    unforeseeable moments (with a traceback's frames, by the garbage collector)."""

    def __enter__(self):
        import io

        if sys.unraisablehook is not _hook:
            _PREVIOUS_HOOK[0], sys.unraisablehook = sys.unraisablehook, _hook
        self._n = len(_H5_ERRORS)
        self.caught = []
        # h5py's destructors also print the traceback of such an error to stderr before the hook
        self._stderr, sys.stderr = sys.stderr, io.StringIO()
        return self

    def __exit__(self, *exc):
        text, sys.stderr = sys.stderr.getvalue(), self._stderr
        if text and "write failed" not in text:  # not HDF5's noise: pass it on
            sys.stderr.write(text)
        self.caught = _H5_ERRORS[self._n:]
        del _H5_ERRORS[self._n:]
        return False


def _detach(f):
    """Point the HDF5 file ``f``'s descriptor at /dev/null, so that closing it after a failed write
    (whose dirty cache HDF5 would try to write again, and again fail, and keep the file open
    into the interpreter's exit, where it crashed) writes nowhere: the file on disk stays as the
    last successful flush left it, with ``/progress`` at its last complete rows."""
    try:
        fd = f if isinstance(f, int) else f.id.get_vfd_handle()
        devnull = os.open(os.devnull, os.O_RDWR)
        os.dup2(devnull, fd)
        os.close(devnull)
    except (OSError, RuntimeError, ValueError, TypeError):
        pass


def _copy(src, dst_group, name):
    """Copy the dataset or group ``src`` into ``dst_group`` as ``name`` through memory (HDF5's
    own object copy, shared between the two files, left the source file unclosable when the
    destination's writes failed)."""
    h5py = _h5py()
    if isinstance(src, h5py.Dataset):
        out = dst_group.create_dataset(name, data=src[()], dtype=src.dtype)
    else:
        out = dst_group.create_group(name)
        for key, item in src.items():
            _copy(item, out, key)
    for k, v in src.attrs.items():
        out.attrs[k] = v
    return out


def _room_for(path: Path, nbytes: int):
    """Refuse (:class:`ResultsWriteError`) to write a file of about ``nbytes`` next to ``path``
    where the file system has less space free, or the process' file-size limit is lower."""
    import resource

    free = None
    try:
        st = os.statvfs(path.parent if str(path.parent) else ".")
        free = st.f_bavail * st.f_frsize
    except OSError:
        pass
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if free is not None and free < nbytes:
        raise ResultsWriteError(f"{path}: cannot continue the run: its copy needs {nbytes / 2**20:.3g} MiB and the "
                                f"file system has {free / 2**20:.3g} MiB free (the file is unchanged)")
    if limit != resource.RLIM_INFINITY and limit < nbytes:
        raise ResultsWriteError(f"{path}: cannot continue the run: its copy needs {nbytes / 2**20:.3g} MiB and the "
                                f"file-size limit (ulimit -f) is {limit / 2**20:.3g} MiB (the file is unchanged)")


_ABANDONED: list = []  # HDF5 files given up after a failed write (see _closed_even_if_failed)


class _closed_even_if_failed:
    """``with`` for a new HDF5 file: flushed and closed at the end; if writing it failed, it is
    detached from its descriptor first (:func:`_detach`) and closed once (a second close of a
    file whose close failed crashes HDF5)."""

    def __init__(self, f):
        self.f = f
        self.fd = f.id.get_vfd_handle()

    def __enter__(self):
        return self.f

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                with _Unraisable() as u:
                    self.f.flush()
                if u.caught:
                    raise u.caught[0]
            except (OSError, RuntimeError):
                self._abandon()
                raise
            self.f.close()
            return False
        self._abandon()
        return False

    def _abandon(self):
        """Detach the file and leave it open: HDF5's close of a file whose writing failed inside
        one of its own calls (a dataset copy) crashed the interpreter; held here, it is
        released with the library at exit, writing nowhere."""
        _detach(self.fd)
        _ABANDONED.append(self.f)


def _temporary(path: Path) -> str:
    """A new empty file next to ``path`` for a results file to be built under, with the mode a
    file created by ``open`` gets (0666 less the umask; mkstemp's is 0600).  A missing
    directory is reported by its name, not the temporary file's."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{parent}: no such directory (for the results file {path.name})")
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".h5", dir=parent)
    os.close(fd)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    return tmp


def _h5py():
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - h5py is in the io extra
        raise ImportError("HDF5 results need h5py: pip install 'gebeam[io]'") from exc
    return h5py


def _fixed(text: str, n: int) -> np.bytes_:
    b = str(text).encode("utf-8")[:n]
    return np.bytes_(b)


def _text(v) -> str:
    if isinstance(v, np.ndarray):
        v = v[()]
    if isinstance(v, bytes | np.bytes_):
        return bytes(v).decode("utf-8", errors="replace")
    return str(v)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _json(obj) -> str:
    def default(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        return str(o)

    return json.dumps(obj, default=default, sort_keys=True)


def _key(name: str) -> str:  # node-set names may hold '/', which HDF5 takes as a path separator
    return name.replace("%", "%25").replace("/", "%2F")


def _unkey(key: str) -> str:
    return key.replace("%2F", "/").replace("%25", "%")


def _chunk_rows(row_shape, itemsize=8):
    row = int(np.prod(row_shape, dtype=np.int64)) * itemsize or itemsize
    return int(np.clip((1 << 17) // row, 1, 1024))


def _extendible(group, name, row_shape, dtype):
    return group.create_dataset(name, shape=(0,) + tuple(row_shape), maxshape=(None,) + tuple(row_shape),
                                chunks=(_chunk_rows(row_shape),) + tuple(row_shape), dtype=dtype)


def _state_arrays(state) -> dict:
    out = {"t": np.float64(state.t), "x": state.x, "q": state.q, "v": state.v, "a": state.a,
           "W": state.W, "A": state.A, "dynamic": np.int8(bool(state.dynamic))}
    for k, (Q, K) in enumerate(state.gauss):
        out[f"gauss_Q_{k}"] = Q
        out[f"gauss_K_{k}"] = K
    for name, arr in state.aux.items():
        out[f"aux_{name}"] = np.asarray(arr)
    return out


def _march_arrays(march) -> dict:
    if march is None:
        return {}
    return {"march_float": np.array([march["t0"], march["dt"], march["w_ext"], march["w_damp"],
                                     march.get("energy_scale", 0.0), march.get("tolerance", 0.0)]),
            "march_int": np.array([march["output_every"], march["max_cuts"], march["step0"], march["level"],
                                   march["easy"]], dtype=np.int64)}


def CRITICAL_FIELDS(n):
    """(name, row shape, dtype) of the datasets of ``/critical``: one row per critical point of a
    path (limit, bifurcation) or buckling mode, ``n`` nodes."""
    return [("kind", (), "i1"), ("load_factor", (), "f8"), ("arc_length", (), "f8"), ("step", (), "i8"),
            ("eigenvalue", (), "f8"), ("work", (), "f8"), ("multiplicity", (), "i8"),
            ("x", (n, 3), "f8"), ("q", (n, 4), "f8"), ("mode", (n, 6), "f8")]


def _critical_row(cp) -> dict:
    from ..stability import POINT_KINDS

    code = {v: k for k, v in POINT_KINDS.items()}[cp.kind]
    return {"kind": np.int8(code), "load_factor": float(np.real(cp.load_factor)), "arc_length": float(cp.arc_length),
            "step": np.int64(cp.step), "eigenvalue": float(np.real(cp.eigenvalue)), "work": float(cp.work),
            "multiplicity": np.int64(cp.multiplicity), "x": cp.state.x, "q": cp.state.q,
            "mode": np.real(cp.mode)}


def read_critical_points(f) -> list:
    """The critical points stored in the open results file ``f`` (complete ones only), as
    dicts with the keys of :meth:`gebeam.stability.CriticalPoint.as_dict`."""
    from ..stability import POINT_KINDS

    if "critical" not in f:
        return []
    g = f["critical"]
    n = int(g["count"][()])
    cols = {name: g[name][:n] for name in g if name != "count"}
    out = []
    for i in range(n):
        row = {name: v[i] for name, v in cols.items()}
        row["kind"] = POINT_KINDS[int(row["kind"])]
        for k in ("load_factor", "arc_length", "eigenvalue", "work"):
            row[k] = float(row[k])
        row["step"], row["multiplicity"] = int(row["step"]), int(row["multiplicity"])
        out.append(row)
    return out


# Stored rows a writer keeps in memory at most before it writes them (besides every flush_interval).
BUFFER_BYTES = 16 * 2**20


# ----------------------------------------------------------------------------------------------
class ResultsWriter:
    """Write a run into the HDF5 file ``path`` while it goes (an observer for :func:`gebeam.run`).

    ``model_text`` (the model file, verbatim) and ``meta`` (settings of the caller, JSON-able)
    are embedded.  Raises :class:`FileExistsError` if ``path`` exists and ``overwrite`` is false;
    nothing is created on disk before the first stored step.  ``close(status, message)`` with
    status "completed", "failed" or "interrupted" must end every run (also failed ones: the
    converged steps stay in the file with the reason).
    """

    def __init__(self, path, *, model_text: str, meta: dict, overwrite: bool = False,
                 flush_interval: float = 1.0, buffer_bytes: int = BUFFER_BYTES):
        _h5py()
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path}: results file exists (use overwrite to replace it)")
        self.model_text = str(model_text)
        self.meta = dict(meta or {})
        self.overwrite = overwrite
        self.flush_interval = float(flush_interval)
        self.f = None
        self.closed = False
        self._row0 = 0  # file rows before this run's first row (resume)
        self._step0 = 0
        self._rows = 0  # rows written to the datasets
        self._steps = 0
        self._latest = None  # (state copy, march copy, n_rows, n_steps) of the newest stored step
        self._pending = []  # rows stored and not written yet ({field: row}), from file row _pending_row0
        self._pending_row0 = 0
        self._pending_bytes = 0
        self._recorder = None
        self.buffer_bytes = int(buffer_bytes)
        self._slot = -1
        self._last_flush = _time.monotonic()
        self._n_critical = 0  # critical points written (path-following, buckling)
        self.failed = None  # why writing failed, once it has
        self._ds = {}  # datasets kept open (see _dataset)
        self._durable = (0, 0)  # (rows, steps) that /progress points at
        self._offsets = {}  # file offsets of meta/status, message, end_time (see _write_in_place)

    # ------------------------------------------------------------------ creation
    def _create(self, recorder, state):
        h5py = _h5py()
        d = recorder.system.disc
        tmp = _temporary(self.path)
        try:
            with _closed_even_if_failed(h5py.File(tmp, "w", libver="latest")) as f:
                f.attrs["format"] = FORMAT
                f.attrs["schema_version"] = SCHEMA_VERSION
                f.create_dataset("model_text", data=self.model_text, dtype=h5py.string_dtype("utf-8"))
                m = f.create_group("meta")
                from .. import __version__

                m.attrs["gebeam_version"] = __version__
                m.attrs["start_time"] = _now()
                m.attrs["meta"] = _json(self.meta)
                m.attrs["run_info"] = _json(recorder.run_info)
                m.create_dataset("status", data=_fixed("running", STATUS_LEN), dtype=f"S{STATUS_LEN}")
                m.create_dataset("message", data=_fixed("", MESSAGE_LEN), dtype=f"S{MESSAGE_LEN}")
                m.create_dataset("end_time", data=_fixed("", 32), dtype="S32")
                m.create_dataset("t_end", data=float(recorder.run_info.get("t_end", np.nan)))
                g = f.create_group("mesh")
                g.create_dataset("X", data=d.X)
                g.create_dataset("Q0", data=d.Q0)
                for k, grp in enumerate(d.groups):
                    g.create_dataset(f"conn_{k}", data=grp.conn)
                    g.create_dataset(f"elements_{k}", data=grp.elements)
                g.attrs["n_groups"] = len(d.groups)
                ns = g.create_group("node_sets")
                for name, nodes in d.node_sets.items():
                    ns.create_dataset(_key(name), data=np.asarray(nodes, dtype=np.int64))
                fl = f.create_group("fields")
                st = f.create_group("steps")
                from ..solver import STEP_FIELDS

                for name, arr in recorder.data.items():
                    if name in STEP_FIELDS:
                        _extendible(st, name, (), arr.dtype)
                    else:
                        _extendible(fl, name, arr.shape[1:], arr.dtype)
                if getattr(recorder, "critical", None) is not None:
                    n = d.X.shape[0]
                    cg = f.create_group("critical")
                    for name, shape, dtype in CRITICAL_FIELDS(n):
                        _extendible(cg, name, shape, dtype)
                    cg.create_dataset("count", data=np.int64(0))
                cp = f.create_group("checkpoint")
                arrays = {**_state_arrays(state), **_march_arrays(recorder.march)}
                for s in ("slot0", "slot1"):
                    sg = cp.create_group(s)
                    for name, arr in arrays.items():
                        sg.create_dataset(name, data=arr)
                f.create_dataset("progress", data=np.array([0, 0, -1], dtype=np.int64))
            if self.overwrite:
                os.replace(tmp, self.path)
            else:
                try:
                    os.link(tmp, self.path)
                except FileExistsError:
                    raise FileExistsError(f"{self.path}: results file exists (use overwrite to replace it)"
                                          ) from None
                os.unlink(tmp)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        self._open_swmr()

    def _create_guarded(self, recorder, state):
        """:meth:`_create`, with a failure to write (a full disk) as :class:`ResultsWriteError`;
        nothing is left on disk then."""
        try:
            with _Unraisable() as u:
                self._create(recorder, state)
            if u.caught:
                raise u.caught[0]
        except (FileExistsError, ResultsWriteError):
            raise
        except (OSError, RuntimeError) as exc:
            self.failed = f"{self.path}: writing results failed: {_why(exc)}"
            if self.f is not None:
                try:
                    self.f.close()
                except (OSError, RuntimeError):
                    pass
                self.f = None
            raise ResultsWriteError(self.failed) from None

    def _open_swmr(self):
        h5py = _h5py()
        fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
        fapl.set_libver_bounds(h5py.h5f.LIBVER_LATEST, h5py.h5f.LIBVER_LATEST)
        fid = h5py.h5f.open(os.fsencode(str(self.path)), h5py.h5f.ACC_RDWR | h5py.h5f.ACC_SWMR_WRITE,
                            fapl=fapl)
        self.f = h5py.File(fid)
        self.f["meta/status"][()] = _fixed("running", STATUS_LEN)
        self.f.flush()
        self._offsets = {k: self.f[f"meta/{k}"].id.get_offset() for k in ("status", "message", "end_time")}

    # ------------------------------------------------------------------ observer
    def store(self, recorder, k, state):
        """Append stored step ``k`` of ``recorder`` (called by the solver).  The rows are kept in
        memory until the next :meth:`flush` (every ``flush_interval`` seconds, or once
        ``buffer_bytes`` of rows are waiting) and written then in one block per field: a row
        written alone costs a resize and a write per field, which took longer than the time step
        of a small model.  A row is durable only after a flush in either case."""
        if self.closed:
            raise RuntimeError(f"{self.path}: results writer is closed")
        if self.failed is not None:
            raise ResultsWriteError(self.failed)
        if self.f is None:
            self._create_guarded(recorder, state)
        from ..solver import STEP_FIELDS

        row = self._row0 + k
        if self._pending and row != self._pending_row0 + len(self._pending):
            self._guarded(self._write_rows)  # not the next row (not expected): what waits goes first
        if not self._pending:
            self._pending_row0 = row
        slot = recorder.slot(k)
        values = {name: arr[slot].copy() for name, arr in recorder.data.items() if name not in STEP_FIELDS}
        self._pending.append(values)
        self._pending_bytes += sum(v.nbytes for v in values.values())
        self._recorder = recorder
        march = dict(recorder.march) if recorder.march is not None else None
        self._latest = (state.copy(), march, row + 1, self._step0 + recorder.n_step)
        if (self._slot < 0 or _time.monotonic() - self._last_flush >= self.flush_interval
                or self._pending_bytes >= self.buffer_bytes):
            self.flush()  # at once for the first row, then every flush_interval seconds

    def _dataset(self, name):
        """The dataset ``name``, opened once and kept open: a dataset released while the run goes
        would write its cached chunks in h5py's destructor, where a failed write is lost."""
        ds = self._ds.get(name)
        if ds is None:
            ds = self._ds[name] = self.f[name]
        return ds

    def _write_rows(self):
        """Write the rows waiting in memory, and the step statistics up to the newest step."""
        from ..solver import STEP_FIELDS

        if self._pending:
            lo, n = self._pending_row0, len(self._pending)
            for name in self._pending[0]:
                ds = self._dataset(f"fields/{name}")
                if ds.shape[0] < lo + n:
                    ds.resize(lo + n, axis=0)
                ds[lo:lo + n] = np.stack([r[name] for r in self._pending])
            self._rows = max(self._rows, lo + n)
            self._pending, self._pending_bytes = [], 0
        rec = self._recorder
        n = self._step0 + rec.n_step if rec is not None else self._steps
        if n > self._steps:
            lo = self._steps - self._step0
            for name in STEP_FIELDS:
                if name in rec.data:
                    ds = self._dataset(f"steps/{name}")
                    ds.resize(n, axis=0)
                    ds[self._steps:n] = rec.data[name][lo:rec.n_step]
            self._steps = n
        crit = getattr(rec, "critical", None) if rec is not None else None
        if crit is not None and len(crit) > self._n_critical:
            g = self.f["critical"]
            lo, hi = self._n_critical, len(crit)
            rows = [_critical_row(cp) for cp in crit[lo:hi]]
            for name in rows[0]:
                ds = g[name]
                ds.resize(hi, axis=0)
                ds[lo:hi] = np.stack([r[name] for r in rows])
            self._n_critical = hi

    def _guarded(self, work):
        """Run ``work()``; any failure to write (an exception, or one h5py could only report from
        a destructor) marks the writer failed and raises :class:`ResultsWriteError`."""
        if self.failed is not None:
            raise ResultsWriteError(self.failed)
        try:
            with _Unraisable() as u:
                work()
            if u.caught:
                raise u.caught[0]
        except (OSError, RuntimeError, ValueError, KeyError) as exc:
            if isinstance(exc, ResultsWriteError):
                raise
            self.failed = f"{self.path}: writing results failed: {_why(exc)}"
            raise ResultsWriteError(self.failed) from None

    def flush(self):
        """Write the rows waiting in memory, and make every appended row and the newest state
        durable (survives SIGKILL).  ``/progress`` moves on only once rows and state are on
        disk: a write that fails (:class:`ResultsWriteError`, e.g. a full disk) leaves it at the
        last rows written completely, which stay readable."""
        if self.f is None or self._latest is None:
            return
        state, march, rows, steps = self._latest
        slot = 1 - self._slot if self._slot >= 0 else 0

        def data():
            self._write_rows()
            sg = self.f["checkpoint"][f"slot{slot}"]
            for name, arr in {**_state_arrays(state), **_march_arrays(march)}.items():
                if name not in sg:
                    raise ValueError(f"state array {name!r} appeared during the run")
                sg[name][...] = arr
            if "critical" in self.f:  # like /progress: the count of complete critical points
                self.f["critical/count"][()] = np.int64(self._n_critical)
            self.f.flush()  # rows and the slot are on disk before /progress points at them

        def progress():
            self._dataset("progress")[...] = np.array([rows, steps, slot], dtype=np.int64)
            self.f.flush()

        self._guarded(data)
        self._guarded(progress)
        self._durable = (rows, steps)
        self._slot = slot
        self._last_flush = _time.monotonic()

    def close(self, status: str, message: str = ""):
        """Finish the file with ``status`` ("completed", "failed", "interrupted") and a message.

        The status is "completed" only if every stored row is on disk; if writing failed (now or
        during the run) the file is closed as "failed" with the reason, as far as the disk lets
        it be written, and :class:`ResultsWriteError` is raised."""
        if status not in ("completed", "failed", "interrupted"):
            raise ValueError(f"status must be completed, failed or interrupted, not {status!r}")
        if self.closed:
            return
        self.closed = True
        if self.f is None:
            return
        try:
            self.flush()
        except ResultsWriteError:
            pass
        if self.failed is None and status == "completed" and self._latest is not None:
            complete = self._durable == self._latest[2:] and not self._pending
            if not complete:  # not expected: every stored row must be in the file
                self.failed = f"{self.path}: {self._latest[2] - self._durable[0]} stored rows were not written"
        if self.failed is not None:
            if status == "completed" or not message:
                message = self.failed
            elif self.failed not in message:
                message = f"{message}; {self.failed}"
            status = "failed"

        def finish():
            m = self.f["meta"]
            m["message"][()] = _fixed(message, MESSAGE_LEN)
            m["end_time"][()] = _fixed(_now(), 32)
            self.f.flush()
            m["status"][()] = _fixed(status, STATUS_LEN)
            self.f.flush()

        if self.failed is None:
            try:
                self._guarded(finish)
            except ResultsWriteError:
                pass
        failed = self.failed
        if failed is not None:  # what HDF5 still holds cannot be written: let it go to /dev/null
            self._detach()
        with _Unraisable():
            self._ds.clear()
            try:
                self.f.close()
            except (OSError, RuntimeError):
                pass
            self.f = None
            import gc

            gc.collect()  # objects of a failed file released here, under the hook
        if failed is not None:
            self._write_in_place(status, message)
            raise ResultsWriteError(failed)

    def _detach(self):
        _detach(self.f)

    def _write_in_place(self, status, message):
        """Status, message and end time written straight into their datasets' bytes (contiguous,
        their space allocated when the file was made, so a full disk takes them)."""
        try:
            with open(self.path, "r+b") as fh:
                for name, text, n in (("message", message, MESSAGE_LEN), ("end_time", _now(), 32),
                                      ("status", status, STATUS_LEN)):
                    offset = self._offsets.get(name)
                    if offset is not None:
                        os.pwrite(fh.fileno(), bytes(_fixed(text, n)).ljust(n, b"\0"), offset)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if not self.closed:
            if exc_type is None:
                self.close("completed")
            elif issubclass(exc_type, KeyboardInterrupt):
                self.close("interrupted", "interrupted by the user")
            else:
                self.close("failed", f"{exc_type.__name__}: {exc}".splitlines()[0] if exc else "failed")
        return False

    # ------------------------------------------------------------------ resume
    @classmethod
    def _append(cls, path, t_end):
        """A writer that continues the file at ``path``: its valid part is copied into a fresh file
        (which also clears the marks a killed writer leaves), renamed over the old one atomically,
        and reopened for appending."""
        h5py = _h5py()
        path = Path(path)
        src = _open(path)
        try:
            rows, steps, slot = (int(v) for v in src["progress"][()])
            _room_for(path, int(1.1 * path.stat().st_size))  # the copy is at most the file, chunk for chunk
            tmp = _temporary(path)
            os.chmod(tmp, path.stat().st_mode & 0o777)  # the file keeps its mode
            try:
                with _Unraisable() as u, _closed_even_if_failed(h5py.File(tmp, "w", libver="latest")) as f:
                    for k, v in src.attrs.items():
                        f.attrs[k] = v
                    for name in ("model_text", "meta", "mesh"):
                        _copy(src[name], f, name)
                    f["meta"].attrs["resumed"] = _json(list(json.loads(f["meta"].attrs.get("resumed", "[]")))
                                                       + [_now()])
                    f["meta/t_end"][()] = float(t_end)
                    for grp, n in (("fields", rows), ("steps", steps)):
                        g = f.create_group(grp)
                        for name, ds in src[grp].items():
                            new = _extendible(g, name, ds.shape[1:], ds.dtype)
                            new.resize(n, axis=0)
                            if n:
                                new[...] = ds[:n]
                    cp = f.create_group("checkpoint")
                    for s in ("slot0", "slot1"):
                        _copy(src["checkpoint"][f"slot{slot}"], cp, s)
                        mf = cp[s].get("march_float")
                        if mf is not None and mf.shape[0] < 6:  # a file from before the step check
                            padded = np.concatenate([mf[()], np.zeros(6 - mf.shape[0])])
                            del cp[s]["march_float"]
                            cp[s].create_dataset("march_float", data=padded)
                    f.create_dataset("progress", data=np.array([rows, steps, 0], dtype=np.int64))
                if u.caught:
                    raise u.caught[0]
                src.close()
                os.replace(tmp, path)
            except (OSError, RuntimeError) as exc:
                # the source too stays open: closing it after the copy's failure crashed HDF5
                _ABANDONED.append(src)
                src = None
                raise ResultsWriteError(f"{path}: cannot continue the run: writing its copy failed: {_why(exc)} "
                                        "(resuming needs free space for a copy of the file; the file is "
                                        "unchanged)") from None
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        finally:
            if src is not None and src.id.valid:
                src.close()
        w = cls.__new__(cls)
        w.path, w.model_text, w.meta, w.overwrite = path, None, {}, True
        w.flush_interval, w.closed = 1.0, False
        w._row0 = w._rows = rows
        w._step0 = w._steps = steps
        w._latest, w._slot, w._last_flush = None, 0, _time.monotonic()
        w._pending, w._pending_row0, w._pending_bytes, w._recorder = [], rows, 0, None
        w._n_critical = 0
        w.buffer_bytes = BUFFER_BYTES
        w.failed, w._ds, w._durable, w._offsets = None, {}, (rows, steps), {}
        w._guarded(w._open_swmr)
        return w


# ----------------------------------------------------------------------------------------------
def _open(path):
    """Open a results file for reading, with a clear error for anything unusable."""
    h5py = _h5py()
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such results file")
    with open(path, "rb") as fh:
        head = fh.read(64)
    if head[:8] != _HDF5_SIGNATURE:
        raise ResultsFileError(f"{path}: not an HDF5 file (no HDF5 signature)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        first = str(exc)
        if "truncated" in first:
            f = _failed_write(path)
            if f is not None:
                return _checked(f, path)
            raise ResultsFileError(f"{path}: truncated results file (it was cut short: {first})") from None
        if "already open for write" not in first:
            raise ResultsFileError(f"{path}: damaged HDF5 file that cannot be opened ({first})") from None
        # still being written, or the writer was killed: the SWMR reader opens it, but skips
        # HDF5's own end-of-file check, so compare the size with the superblock's end address
        if head[8] in (2, 3) and len(head) >= 12 + 3 * head[9]:
            o = head[9]
            eof = int.from_bytes(head[12 + 2 * o:12 + 3 * o], "little")
            if eof > path.stat().st_size:
                f = _failed_write(path)
                if f is not None:
                    return _checked(f, path)
                size = path.stat().st_size
                raise ResultsFileError(f"{path}: truncated results file (it was cut short: {size} bytes, "
                                       f"the file says {eof})") from None
        try:
            f = h5py.File(path, "r", swmr=True)
        except OSError as exc2:
            raise ResultsFileError(f"{path}: damaged HDF5 file that cannot be opened ({first}; {exc2})"
                                   ) from None
    return _checked(f, path)


def _failed_write(path):
    """The file, opened for reading, if it is one whose writer stopped at a failed write (its
    status written in place as "failed: writing results failed"): HDF5 had allocated space the
    disk refused, so the superblock's end of file lies past the file's end, but every row that
    ``/progress`` counts was written before.  None for anything else (a file cut short)."""
    h5py = _h5py()
    try:
        f = h5py.File(path, "r", swmr=True)
    except OSError:
        return None
    try:
        if (_text(f["meta/status"][()]) == "failed" and "writing results failed" in _text(f["meta/message"][()])):
            return f
    except Exception:  # noqa: BLE001 - not the file we are looking for
        pass
    f.close()
    return None


def _checked(f, path):
    try:
        fmt = _text(f.attrs.get("format", ""))
        if fmt != FORMAT:
            raise ResultsFileError(f"{path}: HDF5 file but not a gebeam results file "
                                   f"(attribute format={fmt!r})")
        ver = int(f.attrs.get("schema_version", -1))
        if ver != SCHEMA_VERSION:
            raise ResultsFileError(f"{path}: results schema version {ver}; this gebeam reads version "
                                   f"{SCHEMA_VERSION}")
        for name in ("progress", "fields", "steps", "mesh", "meta", "checkpoint"):
            if name not in f:
                raise ResultsFileError(f"{path}: damaged results file: {name!r} is missing")
        f["progress"][()]
    except ResultsFileError:
        f.close()
        raise
    except Exception as exc:
        f.close()
        raise ResultsFileError(f"{path}: damaged results file ({type(exc).__name__}: {exc})") from None
    return f


class _LazyData(Mapping):
    """The result fields, read from the file on first access (only the complete rows)."""

    def __init__(self, f, rows, steps):
        self._f, self._rows, self._steps = f, rows, steps
        self._names = {**{k: "fields" for k in f["fields"]}, **{k: "steps" for k in f["steps"]}}
        self._cache = {}

    def __getitem__(self, name):
        if name not in self._cache:
            grp = self._names[name]  # KeyError for unknown names, as a dict
            self._cache[name] = self._f[grp][name][: self._rows if grp == "fields" else self._steps]
        return self._cache[name]

    def __contains__(self, name):  # Mapping's own would read the dataset to find out
        return name in self._names

    def loaded(self, name):
        return name in self._cache

    def read(self, name, nodes):
        """Rows of field ``name`` at the (sorted, unique) ``nodes`` only."""
        if name in self._cache:
            return self._cache[name][:, nodes]
        return self._f["fields"][name][: self._rows, nodes]

    def __iter__(self):
        return iter(self._names)

    def __len__(self):
        return len(self._names)


def _import_result():
    from ..results import Result

    return Result


class StoredResult(_import_result()):
    """A :class:`~gebeam.results.Result` backed by a results file: the arrays are read when used,
    and node-set histories read only the columns of their nodes.  ``status``, ``message``,
    ``meta``, ``model_text`` and ``run_info`` describe the run; ``close()`` releases the file."""

    def _field(self, kind, nodes):
        src = {"u": "x", "rotvec": "q", "angle_z": "q"}.get(kind, kind)
        data = self.__dict__["data"]
        per_node = ("x", "q", "v", "a", "omega", "alpha")
        if isinstance(data, _LazyData) and src in per_node and not data.loaded(src):
            uniq, inv = np.unique(np.asarray(nodes), return_inverse=True)
            block = data.read(src, uniq)
            Result = _import_result()
            sub = Result(self.X[uniq], self.Q0[uniq], [], {}, {src: block})
            return sub._field(kind, np.arange(uniq.size))[:, inv.reshape(-1)]
        return super()._field(kind, nodes)

    def close(self):
        f = self.__dict__.get("_file")
        if f is not None and f.id.valid:
            f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _read_state(group, n_groups):
    from ..system import State

    g = {k: group[k][()] for k in group}
    gauss = [(g[f"gauss_Q_{k}"], g[f"gauss_K_{k}"]) for k in range(n_groups)]
    aux = {k[4:]: v for k, v in g.items() if k.startswith("aux_")}
    state = State(float(g["t"]), g["x"], g["q"], g["v"], g["a"], g["W"], g["A"], gauss,
                  dynamic=bool(g["dynamic"]), aux=aux)
    march = None
    if "march_float" in g:
        mf, mi = g["march_float"], g["march_int"]
        march = {"t0": float(mf[0]), "dt": float(mf[1]), "w_ext": float(mf[2]), "w_damp": float(mf[3]),
                 "output_every": int(mi[0]), "max_cuts": int(mi[1]), "step0": int(mi[2]),
                 "level": int(mi[3]), "easy": int(mi[4]),
                 # files from before the step check hold 4 floats, before error control 5
                 "energy_scale": float(mf[4]) if mf.size > 4 else 0.0,
                 "tolerance": float(mf[5]) if mf.size > 5 else 0.0}
    return state, march


def load_results(path) -> StoredResult:
    """Open the results file ``path`` (also one still being written, or left by a killed run)
    as a :class:`StoredResult`, with the same queries by node set as a fresh result.

    Raises :class:`ResultsFileError` for a file that is not HDF5, truncated or damaged, not a
    gebeam results file or from another schema version.
    """
    f = _open(path)
    try:
        rows, steps, slot = (int(v) for v in f["progress"][()])
        if rows < 1:
            raise ResultsFileError(f"{path}: results file holds no complete step yet")
        mesh = f["mesh"]
        n_groups = int(mesh.attrs["n_groups"])
        conn = [mesh[f"conn_{k}"][()] for k in range(n_groups)]
        node_sets = {_unkey(k): v[()] for k, v in mesh["node_sets"].items()}
        meta = f["meta"]
        run_info = json.loads(_text(meta.attrs.get("run_info", "{}")))
        info = dict(run_info)
        info["group_elements"] = [mesh[f"elements_{k}"][()] for k in range(n_groups)]
        if "critical" in f:
            info["critical_points"] = read_critical_points(f)
        state, march = _read_state(f["checkpoint"][f"slot{slot}"], n_groups) if slot >= 0 else (None, None)
        data = _LazyData(f, rows, steps)
        res = StoredResult(mesh["X"][()], mesh["Q0"][()], conn, node_sets, data, info, state)
    except ResultsFileError:
        f.close()
        raise
    except Exception as exc:
        f.close()
        raise ResultsFileError(f"{path}: damaged results file ({type(exc).__name__}: {exc})") from None
    extra = dict(
        path=Path(path), status=_text(meta["status"][()]), message=_text(meta["message"][()]),
        meta=json.loads(_text(meta.attrs.get("meta", "{}"))), run_info=run_info, march=march,
        model_text=_text(f["model_text"][()]), gebeam_version=_text(meta.attrs.get("gebeam_version", "")),
        start_time=_text(meta.attrs.get("start_time", "")), end_time=_text(meta["end_time"][()]),
        t_end=float(meta["t_end"][()]))
    res.info.update(extra)
    res.__dict__.update(extra, _file=f)
    return res


def _close_quietly(writer, status, message):
    """Close ``writer`` after another error, which is the one to report."""
    try:
        writer.close(status, message)
    except ResultsWriteError:
        pass


def resume(path, t_end=None, progress=None, *, model=None) -> StoredResult:
    """Continue the dynamic run stored in ``path`` from its last stored state, appending to the
    file, to ``t_end`` (default: the run's own end time; a later one extends a finished run).

    The model comes from the embedded model file (through :func:`gebeam.io.model_file.loads_model`)
    unless ``model`` is given.  The step times, step-size control and state are restored exactly,
    so the steps are those of a run that was never stopped.  Returns the whole result, loaded from
    the file; a run that fails again raises :class:`~gebeam.solver.ConvergenceError` with the file
    closed as "failed".
    """
    from ..integrators import INTEGRATORS
    from ..newton import NewtonSettings
    from ..solver import continue_dynamic

    started = _started_only(path)
    if started is not None:  # killed after the file was made, before its first step: start again
        return _start_over(path, *started, t_end=t_end, progress=progress)
    old = load_results(path)
    try:
        state, march, info = old.final_state, old.march, old.run_info
        if march is None or info.get("analysis") != "dynamic":
            raise ResultsFileError(f"{path}: only dynamic runs can be resumed")
        if model is None:
            from .model_file import loads_model

            model = loads_model(old.model_text)[0]
        t_end = float(old.t_end if t_end is None else t_end)
    finally:
        old.close()
    if not (np.isfinite(t_end) and t_end >= state.t):
        raise ValueError(f"t_end ({t_end}) is before the last stored time ({state.t}) of {path}")
    writer = ResultsWriter._append(path, t_end)
    if t_end - state.t > 1e-9 * march["dt"]:
        integrator = INTEGRATORS[info["integrator"]](**info.get("integrator_settings", {}))
        system = None
        if "rotating_frame" in state.aux:  # a run in a rotating frame goes on in it
            from ..rotating import frame_of_state

            system = frame_of_state(model, state)
        _closed_with_outcome(writer, lambda: continue_dynamic(
            model, state, march, t_end, integrator, NewtonSettings(**info["newton"]),
            sections=info.get("sections", True), progress=progress, observer=writer, keep_history=False,
            system=system))
    writer.close("completed")
    return load_results(path)


def _closed_with_outcome(writer, march):
    """``march()``, whose results go to ``writer``; a failure closes the file with its status and
    message (failed, interrupted) before it propagates."""
    from ..solver import ConvergenceError

    try:
        march()
    except (ResultsWriteError, ConvergenceError) as exc:
        _close_quietly(writer, "failed", str(exc))  # a write error here: the convergence one first
        raise
    except KeyboardInterrupt:
        _close_quietly(writer, "interrupted", "interrupted by the user")
        raise
    except BaseException as exc:
        _close_quietly(writer, "failed", f"{type(exc).__name__}: {exc}")
        raise


def _started_only(path):
    """(model text, meta) of a results file that holds no complete step yet (a run killed between
    making its file and storing its first step), or None for any other file (which
    :func:`load_results` then opens or refuses with its reason)."""
    try:
        f = _open(path)
    except (OSError, ResultsFileError):
        return None
    try:
        if int(f["progress"][0]) >= 1:
            return None
        return _text(f["model_text"][()]), json.loads(_text(f["meta"].attrs.get("meta", "{}")))
    except (KeyError, ValueError, OSError):
        return None
    finally:
        f.close()


def _start_over(path, model_text, meta, *, t_end=None, progress=None) -> StoredResult:
    """:func:`resume` of a file without a complete step: the run of its stored model file from the
    start, in place of that file (the same steps as a run never stopped: there was nothing to keep)."""
    from ..analysis import run
    from .model_file import ModelFileError, loads_model

    try:
        model, analysis = loads_model(model_text, f"{path} (stored model)")
    except ModelFileError as exc:
        raise ResultsFileError(f"{path}: results file holds no complete step yet, and its stored model "
                               f"cannot be run again ({exc}); run the model again") from None
    if analysis.kind != "dynamic":
        raise ResultsFileError(f"{path}: only dynamic runs can be resumed")
    if t_end is not None:
        analysis.t_end = float(t_end)
    writer = ResultsWriter(path, model_text=model_text, meta=meta, overwrite=True)
    _closed_with_outcome(writer, lambda: run(model, analysis, observer=writer, progress=progress, keep_history=False))
    writer.close("completed")
    return load_results(path)
