"""Parameter studies on Dask: every case of a :class:`~gebeam.study.Study` run on a cluster and
written, as it completes, into one resumable xarray/zarr store (needs the ``sweep`` extra).

* Execution: an embedded ``dask.distributed.LocalCluster`` of worker processes (one per core, one
  thread each) by default; an existing cluster by its scheduler address (``scheduler=`` or
  ``DASK_SCHEDULER_ADDRESS``); ``workers=0`` runs the cases serially in this process, with the
  same results.  Cases are batched per task so that a task lasts about :data:`TASK_SECONDS`
  (scheduling costs a few ms per task): the first tasks hold one case each, later ones as many as
  the cases measured so far say fit.
* The store: the design's dimensions (the grid's parameters, or ``case`` with the parameters as
  coordinates), one variable per output, ``status`` (CF flags: pending, completed, failed,
  invalid), ``message``, ``seconds`` and ``newton_iterations`` per case; attributes: the study
  file, the base model, gebeam's version.  Only this process writes it (the workers return their
  cases; completed cases are written together every :data:`FLUSH_SECONDS`), the outputs before
  the status, so a case marked completed is in the store whole;
  a case is written once (a batch a lost worker had started is run again by Dask, and a result
  for a case already written is dropped); ``resume=True`` runs the cases still pending.

>>> # report = gb.sweep("study.toml")          # -> study.zarr, on this machine's cores
>>> # report.dataset["x_final"].sel(EI=500.0)
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .study import STATUS, Study, load_study, run_case

__all__ = ["sweep", "SweepReport", "SweepProgress", "StoreError", "open_study_store", "run_batch",
           "local_cluster", "TASK_SECONDS"]

# aimed length of a task: a task costs this process (the scheduler, the client) about 8 ms of CPU
# and its worker about 3 ms (benchmarks/sweep_overhead.py), under 1.5% of a task this long; near the
# end tasks shrink so that every worker stays busy, down to TAIL_SECONDS
TASK_SECONDS = 1.0
TAIL_SECONDS = 0.1
MESSAGE_LENGTH = 2000  # a failed case's message is kept up to this many characters
FLUSH_SECONDS = 1.0  # completed cases reach the store within this time (or at the end, or on an interrupt) ...
FLUSH_SHARE = 0.01  # ... or, when a write takes longer, within 1 / FLUSH_SHARE times its duration
#: the embedded LocalCluster's Dask settings (:func:`local_cluster`): its periodic work, which runs
#: whether tasks do or not, made rare.  On 2 cores every millisecond the scheduler, the nannies
#: (both in this process) or a worker's own threads spend is taken from a worker's cases: with
#: Dask's defaults an idle 2-worker cluster keeps 4.6% of a core busy in this process and 3.5% in
#: each worker (the workers' statistical profiler every 10 ms, the nannies' memory monitors every
#: 100 ms, the event loops' ticks every 20 ms, the system monitors every 500 ms), 1.0% and 0.4 to
#: 0.6% with these.  None of them serves a sweep: no dashboard is shown, and a worker's memory is
#: still watched, every second.  Work stealing stays on (0.2% of a core): at the end it moves the
#: task waiting on a worker slowed by the machine's other jobs to an idle one.
CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.tick.interval": "1s",
}


class StoreError(ValueError):
    """The results store cannot be written or resumed (exists, belongs to another study, ...)."""


def _require_modules():
    """Fail now, naming the extra, if xarray or zarr is missing; without importing them (about 1 s,
    which a sweep on a cluster spends in the store's thread while the cluster starts)."""
    from importlib.util import find_spec

    for name in ("xarray", "zarr"):
        if find_spec(name) is None:
            raise ModuleNotFoundError(f"gebeam sweep needs {name}: pip install 'gebeam[sweep]'", name=name)


def _modules():
    try:
        import xarray as xr
        import zarr
    except ModuleNotFoundError as e:
        raise ModuleNotFoundError(f"gebeam sweep needs {e.name}: pip install 'gebeam[sweep]'", name=e.name) from None
    return xr, zarr


# ----------------------------------------------------------------------------------------------
# what a worker runs
# ----------------------------------------------------------------------------------------------
def run_batch(parts, cases: list[int], overrides: list[list[str]]) -> dict:
    """Run the cases ``cases`` (flat indices; their own ``--set`` strings in ``overrides``,
    :meth:`Study.case_overrides`) of the study whose :attr:`Study.parts` are ``parts`` one after
    the other; returns their results stacked: ``case``, ``status`` (codes of :data:`STATUS`),
    ``message``, ``seconds``, ``newton_iterations`` and ``outputs`` (name -> array)."""
    outputs = parts[2]
    rows = [run_case(parts, ov) for ov in overrides]
    return {
        "case": np.asarray(cases, dtype=np.int64),
        "status": np.array([STATUS[r["status"]] for r in rows], dtype=np.int8),
        "message": [r["message"][:MESSAGE_LENGTH] for r in rows],
        "seconds": np.array([r["seconds"] for r in rows]),
        "newton_iterations": np.array([r["newton_iterations"] for r in rows], dtype=np.int64),
        "outputs": {o.name: np.array([r["outputs"][o.name] for r in rows], dtype=float) for o in outputs},
    }


# ----------------------------------------------------------------------------------------------
# the store
# ----------------------------------------------------------------------------------------------
def _chunks(shape, extra=()):
    """Chunks of about 2**16 values: the trailing design dimensions whole, the leading ones cut."""
    budget = max(1, 65536 // max(1, int(np.prod(extra, dtype=np.int64))))
    out = []
    for n in reversed(shape):
        c = max(1, min(n, budget))
        out.append(c)
        budget = max(1, budget // c)
    return tuple(reversed(out)) + tuple(extra)


def _empty_dataset(study: Study):
    xr, _ = _modules()
    from . import __version__

    dims, shape = study.dims, study.shape
    data_vars = {}
    for o in study.outputs:
        if o.stat == "history":
            data_vars[o.name] = (dims + ("time",), np.full(shape + (len(study.time_grid),), np.nan),
                                 {"quantity": o.quantity, "stat": o.stat, "node": o.node or ""})
        elif o.spectral:
            units = o.unit if o.quantity == "frequency" else "1"
            data_vars[o.name] = (dims, np.full(shape, np.nan), {"quantity": o.quantity, "mode": o.mode, "units": units,
                                                                "long_name": f"{o.quantity} of mode {o.mode}"})
        else:
            attrs = {"quantity": o.quantity, "stat": o.stat, "node": o.node or ""}
            if o.stat == "at":
                attrs["time"] = o.time
            data_vars[o.name] = (dims, np.full(shape, np.nan), attrs)
    data_vars["status"] = (dims, np.zeros(shape, dtype=np.int8), {
        "flag_values": np.array(list(STATUS.values()), dtype=np.int8), "flag_meanings": " ".join(STATUS)})
    data_vars["message"] = (dims, np.full(shape, "", dtype=object), {"long_name": "why a case failed"})
    data_vars["seconds"] = (dims, np.full(shape, np.nan), {"long_name": "wall time of the case", "units": "s"})
    data_vars["newton_iterations"] = (dims, np.zeros(shape, dtype=np.int64),
                                      {"long_name": "Newton iterations of the case"})
    data_vars["settings"] = (dims, np.zeros(shape, dtype=np.int16), {
        "long_name": "the --set values the case ran with: 0 the store's set attribute, k >= 1 the k-th entry "
                     "of its retry_sets attribute (gebeam sweep --retry-failed)"})
    coords = {}
    for p in study.parameters:
        attrs = {"key": ", ".join(p.keys), "design": p.describe()}
        col = study.columns[p.name]
        vals = col if isinstance(col, np.ndarray) else np.asarray(col, dtype=object)
        coords[p.name] = ((p.name,) if study.design == "grid" else ("case",), vals, attrs)
    if study.design != "grid":
        coords["case"] = ("case", np.arange(study.n_cases))
    if any(o.stat == "history" for o in study.outputs):
        coords["time"] = ("time", study.time_grid)
    ds = xr.Dataset(data_vars, coords=coords)
    ds.attrs.update({
        "title": study.title or f"gebeam sweep of {study.model_label}", "study_file": study.source,
        "study": study.text, "model_file": study.model_label, "model": study.model_text,
        "set": list(study.fixed) or "", "design": study.design, "n_cases": study.n_cases,
        "parameters": [p.name for p in study.parameters], "outputs": [o.name for o in study.outputs],
        "gebeam_version": __version__, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "retry_sets": [], "Conventions": "CF-1.8"})
    if study.seed is not None:
        ds.attrs["seed"] = study.seed
    return ds


def _create_store(path: Path, study: Study, overwrite: bool):
    xr, _ = _modules()
    ds = _empty_dataset(study)
    encoding = {}
    for name, var in ds.data_vars.items():
        extra = var.shape[len(study.dims):]
        encoding[name] = {"chunks": _chunks(study.shape, extra)}
    tmp = path.with_name(path.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    ds.to_zarr(tmp, mode="w-", encoding=encoding, consolidated=False)
    if path.exists():
        if not overwrite:  # checked before; another process made it meanwhile
            shutil.rmtree(tmp)
            raise StoreError(f"{path}: exists; use --resume to complete it or --overwrite to replace it")
        shutil.rmtree(path)
    tmp.rename(path)  # the store appears whole, or not at all


def open_study_store(path):
    """The store of a sweep as an xarray Dataset (lazily read)."""
    xr, _ = _modules()
    return xr.open_zarr(path, consolidated=False)


def _check_resumable(path: Path, study: Study, retry: bool = False) -> np.ndarray:
    """The status of every case in the store at ``path``, after checking it is ``study``'s (with
    ``retry``, other ``--set`` values are allowed: the retried cases run with them)."""
    try:
        ds = open_study_store(path)
    except Exception as e:  # noqa: BLE001 - not a zarr store, or a damaged one
        raise StoreError(f"{path}: not a gebeam sweep store ({type(e).__name__}: {e})") from None
    with ds:
        if "study" not in ds.attrs or "status" not in ds:
            raise StoreError(f"{path}: not a gebeam sweep store")
        for key, what in (("study", "study file"), ("model", "base model")):
            if ds.attrs[key] != getattr(study, "text" if key == "study" else "model_text"):
                raise StoreError(f"{path}: was made by another {what}; --resume continues the same study (use "
                                 "--overwrite or another -o for a new one)")
        if "settings" not in ds:
            raise StoreError(f"{path}: made by an older gebeam (no settings variable); sweep it again with --overwrite")
        if not retry and list(ds.attrs.get("set") or []) != list(study.fixed):
            raise StoreError(f"{path}: was made with other --set values ({ds.attrs.get('set') or 'none'}); "
                             "--retry-failed runs the failed cases again with new ones")
        return ds["status"].values.reshape(-1)


class _Writer:
    """Writes completed cases into the store (zarr coordinate selection; the outputs, then the
    status).  Batches are collected and written together at most every :data:`FLUSH_SECONDS`
    (and at the end, and when the sweep is interrupted): a write costs a few milliseconds per
    variable, whatever the number of cases in it."""

    def __init__(self, path: Path, study: Study, settings: int = 0, retry: bool = False, create=None):
        self.path, self.arrays, self.broken = path, None, False
        self.settings, self.retry = settings, retry  # the index of the --set values the cases run with
        self._making = None
        if create is not None:  # a new store, made in a thread while the first cases run (joined before a write)
            box = {}

            def make():
                try:
                    create()
                except BaseException as e:  # noqa: BLE001 - raised in this process' thread, at the join
                    box["error"] = e

            thread = threading.Thread(target=make, name="gebeam-sweep-store", daemon=True)
            thread.start()
            self._making = (thread, box)
        self.study = study
        self.written = np.zeros(study.n_cases, dtype=np.int64)
        self.buffer = []
        self.last = time.perf_counter()
        self.interval = FLUSH_SECONDS

    def add(self, batch: dict) -> np.ndarray:
        """Take a batch's cases (those not taken before: a case is written once); returns them."""
        new = self.written[batch["case"]] == 0
        if not new.all():
            batch = _select(batch, new)
        if batch["case"].size:
            self.written[batch["case"]] += 1
            self.buffer.append(batch)
        if time.perf_counter() - self.last >= self.interval:
            self.flush()
        return batch["case"]

    def _open(self):
        if self._making is not None:
            thread, box = self._making
            thread.join()
            self._making = None
            if "error" in box:  # raised once; the store is not there to write
                self.broken = True
                raise box["error"]
        if self.arrays is None and not self.broken:
            _, zarr = _modules()
            group = zarr.open_group(str(self.path), mode="r+")
            names = [o.name for o in self.study.outputs] + ["seconds", "newton_iterations", "message", "settings",
                                                             "status"]
            self.arrays = {n: group[n] for n in names}

    def flush(self):
        t0 = self.last = time.perf_counter()
        self._open()  # the store is there when a sweep returns, written or not
        if self.broken or not self.buffer:
            return
        self._write()
        # the next write after FLUSH_SECONDS, or later when a write is slow (a large store): the
        # writes then take FLUSH_SHARE of this process' time (with 2 workers on 2 cores, of theirs)
        self.interval = max(FLUSH_SECONDS, (time.perf_counter() - t0) / FLUSH_SHARE)

    def _write(self):
        batch = _concat(self.buffer)
        self.buffer = []
        cases = batch["case"]
        idx = np.unravel_index(cases, self.study.shape)
        a = self.arrays
        for o in self.study.outputs:
            vals = batch["outputs"][o.name]
            if o.stat == "history":
                nt = vals.shape[1]
                full = tuple(np.repeat(i, nt) for i in idx) + (np.tile(np.arange(nt), cases.size),)
                a[o.name].vindex[full] = vals.reshape(-1)
            else:
                a[o.name].vindex[idx] = vals
        a["seconds"].vindex[idx] = batch["seconds"]
        a["newton_iterations"].vindex[idx] = batch["newton_iterations"]
        failed = batch["status"] != STATUS["completed"]
        if self.retry:  # retried cases: the old messages go, the settings index says which --set values ran
            a["message"].vindex[idx] = np.array(batch["message"], dtype=object)
            a["settings"].vindex[idx] = np.full(cases.size, self.settings, dtype=np.int16)
        elif failed.any():
            sub = tuple(i[failed] for i in idx)
            a["message"].vindex[sub] = np.array([m for m, f in zip(batch["message"], failed) if f], dtype=object)
        a["status"].vindex[idx] = batch["status"]  # last: a completed status means the case is all there


def _concat(batches):
    return {"case": np.concatenate([b["case"] for b in batches]),
            "status": np.concatenate([b["status"] for b in batches]),
            "message": [m for b in batches for m in b["message"]],
            "seconds": np.concatenate([b["seconds"] for b in batches]),
            "newton_iterations": np.concatenate([b["newton_iterations"] for b in batches]),
            "outputs": {k: np.concatenate([b["outputs"][k] for b in batches]) for k in batches[0]["outputs"]}}


def _select(batch, mask):
    return {"case": batch["case"][mask], "status": batch["status"][mask],
            "message": [m for m, k in zip(batch["message"], mask) if k], "seconds": batch["seconds"][mask],
            "newton_iterations": batch["newton_iterations"][mask],
            "outputs": {k: v[mask] for k, v in batch["outputs"].items()}}


# ----------------------------------------------------------------------------------------------
# progress and report
# ----------------------------------------------------------------------------------------------
class SweepProgress:
    """The sweep's progress bar (:func:`gebeam.progress.bar`, tqdm's: on stderr when it is a
    terminal, after a second): cases done of the total, the rate and the ETA, and how many failed."""

    def __init__(self, stream=None, enabled=True, delay=None):
        self.stream, self.enabled, self.delay = stream, enabled, delay
        self.bar = None
        self.failed = 0

    def __call__(self, done, failed, total):
        from .progress import bar

        if self.bar is None:
            self.bar = bar(total, "cases", unit="case", enabled=self.enabled, stream=self.stream, delay=self.delay)
        if failed != self.failed:
            self.failed = failed
            self.bar.set_postfix_str(f"{failed} failed", refresh=False)
        self.bar.update(done - self.bar.n)

    def clear(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None


@dataclass
class SweepReport:
    """What a sweep did: the store, the cases run in this call (``ran``), how they ended, the time."""

    store: Path
    n_cases: int
    ran: int
    completed: int
    failed: int
    invalid: int
    wall_time: float
    workers: int
    where: str
    tasks: int
    written: np.ndarray = field(repr=False)
    failures: list = field(default_factory=list, repr=False)  # (case, values, message), the first ones

    @property
    def dataset(self):
        """The whole store, as an xarray Dataset."""
        return open_study_store(self.store)

    def summary(self) -> str:
        rate = self.ran / self.wall_time if self.wall_time > 0 else math.nan
        lines = [f"sweep: {self.ran} cases run ({self.completed} completed, {self.failed} failed, {self.invalid} "
                 f"rejected by the model) of {self.n_cases} in {self.wall_time:.2f} s, {rate:.3g} cases/s on "
                 f"{self.where} ({self.tasks} tasks)"]
        for case, values, msg in self.failures[:5]:
            vals = ", ".join(f"{k} = {v!r}" for k, v in values.items())
            lines.append(f"  case {case} ({vals}): {' '.join(msg.split())[:300]}")
        if len(self.failures) > 5:
            lines.append(f"  ... and {len(self.failures) - 5} more (the store's message variable has them all)")
        lines.append(f"store: {self.store}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# the driver
# ----------------------------------------------------------------------------------------------
def sweep(study, store=None, *, workers: int | None = None, scheduler: str | None = None, client=None,
          resume: bool = False, retry_failed: bool = False, overwrite: bool = False, batch_size: int | None = None,
          progress=None, extra_set=None) -> SweepReport:
    """Run every case of ``study`` (a study file's path, or a :class:`~gebeam.study.Study`) and
    write the outputs into the zarr store ``store`` (default: the study file with ``.zarr``).

    ``workers``: worker processes of the embedded LocalCluster (default: one per core); 0 runs the
    cases serially in this process.  ``scheduler`` (or the environment's
    ``DASK_SCHEDULER_ADDRESS``) or ``client`` (a ``distributed.Client``): use that cluster.
    ``resume``: the store exists; run only its pending cases.  ``retry_failed``: the store exists;
    run its pending cases and those that failed or were rejected again, with the study's current
    ``--set`` values (``extra_set``), which may differ from the store's: they are recorded in its
    ``retry_sets`` attribute and each retried case's ``settings`` index.  ``batch_size``: cases per task
    (default: adaptive, tasks of about :data:`TASK_SECONDS`).  ``progress(done, failed, total)``
    is called as cases complete.  Raises :class:`StoreError` (nothing written) for a store that
    exists without ``resume``/``overwrite``, or that belongs to another study.
    """
    _require_modules()
    if not isinstance(study, Study):
        study = load_study(study, extra_set)
    elif extra_set:
        raise ValueError("extra_set goes with a study file's path")
    if store is None:
        if study.source.startswith("<"):
            raise ValueError("give the store's path for a study that is not read from a file")
        store = Path(study.source).with_suffix(".zarr")
    store = Path(store)
    if (resume or retry_failed) and overwrite:
        raise StoreError(f"{'--resume' if resume else '--retry-failed'} continues a store, --overwrite replaces it: "
                         "give one of them")
    settings = 0
    if resume or retry_failed:
        if not store.exists():
            raise StoreError(f"{store}: no such store to {'resume' if resume else 'retry'}")
        status = _check_resumable(store, study, retry=retry_failed)
        if retry_failed:
            if study.time_grid is not None:  # histories stay on the store's grid (another dt may have moved it)
                with open_study_store(store) as ds:
                    if "time" in ds.coords:
                        study = dataclasses.replace(study, time_grid=ds["time"].values)
            todo = np.flatnonzero(status != STATUS["completed"])
            settings = _retry_settings(store, study) if todo.size else 0
        else:
            todo = np.flatnonzero(status == STATUS["pending"])
    else:
        if store.exists() and not overwrite:
            raise StoreError(f"{store}: exists; use --resume to complete it or --overwrite to replace it")
        if not store.parent.exists():
            raise StoreError(f"{store.parent}: no such directory")
        todo = np.arange(study.n_cases)
    if batch_size is not None and int(batch_size) < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    writer = None

    def open_store(background=True):
        """The writer of the store, and a new sweep's store: on a cluster made in a thread, while the
        cluster starts and the first tasks go out and run (the cases reach it at the first write, a
        second later, which waits for it; so does the end of the sweep, also when interrupted)."""
        nonlocal writer
        create = None
        if not (resume or retry_failed):
            def create():
                _create_store(store, study, overwrite)

            if not background:
                create()
                create = None
        writer = _Writer(store, study, settings, retry_failed, create=create)

    parts = study.parts
    counts = {"completed": 0, "failed": 0, "invalid": 0, "tasks": 0}
    failures = []

    def record(batch):
        cases = writer.add(batch)
        keep = np.isin(batch["case"], cases)
        for c, s, m in zip(batch["case"][keep], batch["status"][keep],
                           [m for m, k in zip(batch["message"], keep) if k]):
            name = next(k for k, v in STATUS.items() if v == s)
            counts[name] += 1
            if name != "completed":
                failures.append((int(c), study.case_values(int(c)), m))
        if progress is not None:
            done = counts["completed"] + counts["failed"] + counts["invalid"]
            progress(done, counts["failed"] + counts["invalid"], todo.size)

    t0 = time.perf_counter()
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    try:
        if client is None and not address and workers == 0:
            where, n_workers = "this process (serial)", 0
            open_store(background=False)
            for chunk in _batches_serial(todo, batch_size):
                counts["tasks"] += 1
                record(run_batch(parts, chunk.tolist(), [study.case_overrides(int(c)) for c in chunk]))
        else:
            # a cluster to start: the store is made in a thread meanwhile; an existing one: after the
            # first tasks are out, while the workers run them (idle, they would wait for it)
            own = client is None and not address
            if own:
                open_store(background=True)
            where, n_workers = _run_distributed(study, parts, todo, record, counts, workers, address, client,
                                                batch_size, started=None if own else open_store)
    finally:  # what completed is in the store, also when interrupted
        if writer is not None:  # None: stopped before the first task went out (no cluster): no store made
            writer.flush()
    wall = time.perf_counter() - t0
    return SweepReport(store, study.n_cases, int(todo.size), counts["completed"], counts["failed"],
                       counts["invalid"], wall, n_workers, where, counts["tasks"], writer.written, failures)


def _retry_settings(store: Path, study: Study) -> int:
    """The index of the study's --set values among the store's: 0 (its ``set``) or k >= 1 (the k-th
    of ``retry_sets``, appended if new)."""
    _, zarr = _modules()
    group = zarr.open_group(str(store), mode="r+")
    fixed = list(study.fixed)
    if list(group.attrs.get("set") or []) == fixed:
        return 0
    sets = [list(x) for x in group.attrs.get("retry_sets") or []]
    if fixed not in sets:
        sets.append(fixed)
        group.update_attributes({"retry_sets": sets})
    return sets.index(fixed) + 1


def _batches_serial(todo, batch_size):
    n = int(batch_size or 1)
    for i in range(0, todo.size, n):
        yield todo[i:i + n]


def _run_distributed(study, parts, todo, record, counts, workers, address, client, batch_size, started=None):
    """Run the cases ``todo`` on the cluster (``started()`` is called once the first tasks are out)."""
    try:
        from distributed import Client, as_completed
    except ModuleNotFoundError as e:
        raise ModuleNotFoundError(f"gebeam sweep needs {e.name}: pip install 'gebeam[sweep]'", name=e.name) from None
    own_cluster = own_client = None
    try:
        if client is None:
            if address:
                own_client = client = Client(address)
            else:
                own_cluster = local_cluster(int(workers) if workers else None)
                own_client = client = Client(own_cluster)
        n_workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]) if _takes_n_workers(client)
                        else len(client.scheduler_info()["workers"]))
        where = (f"{n_workers} local worker processes" if own_cluster is not None
                 else f"the cluster at {client.scheduler.address} ({n_workers} workers)")
        # the study's parts (a few kB: the model's text, the outputs) go with each task: nothing a
        # killed worker could take with it, and no round trip to place them before the first task
        queue = deque(int(c) for c in todo)
        seconds = []  # per completed case, for the batch size
        pending = as_completed()
        in_flight = {}

        def submit():
            if not queue:
                return False
            if batch_size:
                n = int(batch_size)
            elif not seconds:
                n = 1
            else:
                per_case = float(np.median(seconds[-200:]))
                n = max(1, int(TASK_SECONDS / max(per_case, 1e-6)))
                tail = max(1, int(TAIL_SECONDS / max(per_case, 1e-6)), math.ceil(len(queue) / (2 * n_workers)))
                n = min(n, tail)  # the last tasks spread over all workers
            chunk = [queue.popleft() for _ in range(min(n, len(queue)))]
            fut = client.submit(run_batch, parts, chunk, [study.case_overrides(c) for c in chunk], pure=False,
                                retries=2)
            in_flight[fut.key] = chunk
            pending.add(fut)
            counts["tasks"] += 1
            return True

        for _ in range(2 * n_workers):
            if not submit():
                break
        if started is not None:
            started()
        for fut in pending:
            chunk = in_flight.pop(fut.key)
            try:
                batch = fut.result()
            except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: the batch's cases fail, the sweep goes on
                batch = _lost_batch(study, chunk, f"{type(e).__name__}: {e}")
            fut.release()
            seconds.extend(batch["seconds"].tolist())
            record(batch)
            submit()
        return where, n_workers
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()


def local_cluster(n_workers: int | None = None):
    """The LocalCluster :func:`sweep` starts by default: ``n_workers`` worker processes (default
    one per core), one thread each (and one BLAS thread), no dashboard shown, Dask's periodic
    work made rare (:data:`CLUSTER_CONFIG`).  ``with local_cluster(2) as c, Client(c) as client:
    sweep(study, client=client)`` keeps one cluster for several sweeps."""
    import logging

    import dask

    try:
        from distributed import LocalCluster
    except ModuleNotFoundError as e:
        raise ModuleNotFoundError(f"gebeam sweep needs {e.name}: pip install 'gebeam[sweep]'", name=e.name) from None
    n = int(n_workers) if n_workers else (os.cpu_count() or 1)
    with dask.config.set(CLUSTER_CONFIG):  # read by the scheduler and the nannies as they start (sent to workers)
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                            silence_logs=logging.ERROR,
                            env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})


def _takes_n_workers(client):
    import inspect

    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):  # pragma: no cover
        return False


def _lost_batch(study, chunk, message):
    n = len(chunk)
    return {"case": np.asarray(chunk, dtype=np.int64), "status": np.full(n, STATUS["failed"], dtype=np.int8),
            "message": [message[:MESSAGE_LENGTH]] * n, "seconds": np.full(n, np.nan),
            "newton_iterations": np.zeros(n, dtype=np.int64),
            "outputs": {o.name: (np.full((n, len(study.time_grid)), np.nan) if o.stat == "history"
                                 else np.full(n, np.nan)) for o in study.outputs}}
