"""What a sweep case costs besides its time steps, this code against the code before, and the parallel
efficiency at 2 workers: ``python -m benchmarks.sweep_overhead [--quick]``.

Per-case overhead: the seed's P4 (5 quadratic elements, h = 0.1) through ``gb.sweep(..., workers=0)``
(study, zarr store, batches, each case's model, System, run and outputs) at t_end = 0.1 (1 step) and
t_end = 1.0 (10 steps); with T(k) the wall time per case of k steps, one step costs (T(10) - T(1)) / 9
and the overhead is T(1) minus one step, in wall time and in this process' CPU time (less sensitive
to the machine's other jobs): what the case costs that is not stepping (T per case from the
difference of sweeps of n and n / 3 cases, which removes the sweep's own fixed costs: study, store).  Measured in fresh
processes for this tree and for the code before (a worktree given by ``--before``), alternated, best
of ``--rounds``.

Splits: each part of a one-step case (SPLITS: the case's model, System.update_model, the initial
accelerations, the recorder, the step check, the compiled loop's set-up and the loop, the outputs),
wall time by perf_counter around the function that does it, exclusive of the other parts, in each
tree (a part a tree lacks is 0); and a cProfile of this tree's cases (``profile_after``).

Rates and parallel efficiency (issue 19's definition, as benchmarks/sweeps.py): N full P4 cases
(t_end = 15, 150 steps; ``--cases``, 300) through LocalClusters of 1 and 2 worker processes, each
the one ``gebeam sweep`` starts in that tree, started and warmed up before the clock starts:
efficiency = rate(2) / (2 rate(1)); with the CPU time per case of the sweep's own process and of the
workers.  Fresh processes per tree, alternated, best of ``--rounds``.  The machine is shared: the load
average is reported.
Nothing here asserts a time; the numbers go to ``benchmarks/results-sweep-overhead.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

STUDY = """
model = "{model}"
set = ["analysis.t_end={t_end!r}"]
[design]
type = "grid"
[[parameters]]
name = "EI"
key = ["sections.spaghetti.EI1", "sections.spaghetti.EI2"]
range = {{start = 250.0, stop = 1000.0, num = {n}}}
[[outputs]]
name = "x_end"
quantity = "x"
node = "beam.end"
stat = "final"
[[outputs]]
name = "energy"
quantity = "total_energy"
stat = "final"
"""


def _study(directory: Path, n: int, t_end: float) -> Path:
    from gebeam.examples import EXAMPLES

    p = directory / f"p4_{n}_{t_end:g}.toml"
    p.write_text(STUDY.format(model=EXAMPLES["p4_flying_beam"].cases[0].model_file.as_posix(), t_end=t_end, n=n))
    return p


def child(n: int) -> dict:
    """In this process: wall and CPU time per case of the sweep at 1 and 10 steps (best of 3), the
    sweep's own fixed costs (study, store creation) removed by differencing n and n // 3 cases."""
    import gebeam as gb

    m = max(2, n // 3)
    out = {}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        gb.sweep(_study(d, 4, 1.0), d / "warm.zarr", workers=0)  # kernels compiled or loaded
        for t_end in (0.1, 1.0):
            for clock in ("wall", "cpu"):
                out[clock, t_end, m], out[clock, t_end, n] = float("inf"), float("inf")
            for k in (m, n):
                s = _study(d, k, t_end)
                for _ in range(3):
                    w0, c0 = time.perf_counter(), time.process_time()
                    gb.sweep(s, d / "s.zarr", workers=0, overwrite=True)
                    out["wall", t_end, k] = min(out["wall", t_end, k], time.perf_counter() - w0)
                    out["cpu", t_end, k] = min(out["cpu", t_end, k], time.process_time() - c0)
    r = {}
    for clock in ("wall", "cpu"):
        one, ten = ((out[clock, t, n] - out[clock, t, m]) / (n - m) for t in (0.1, 1.0))
        step = (ten - one) / 9
        r[clock] = {"per_case_1_step_ms": 1e3 * one, "per_case_10_steps_ms": 1e3 * ten, "per_step_ms": 1e3 * step,
                    "overhead_ms": 1e3 * (one - step),
                    "sweep_fixed_ms": 1e3 * (out[clock, 0.1, m] - m * one)}
    return r


def parts(reps: int = 200) -> dict:
    """In this process: the CPU time per call (best of 5 repetitions of ``reps`` calls) of each part
    of a P4 case besides its steps, on consecutive cases of an EI study (the way a worker runs them):
    the case's model (``ModelTemplate.variant``), ``System.update_model``, the initial accelerations,
    and the whole case (``study.run_case``, 1 step) less its compiled loop."""
    from gebeam import study as S
    from gebeam.compiled import kernels_step
    from gebeam.integrators import Newmark
    from gebeam.io.model_file import ModelTemplate
    from gebeam.solver import _apply_initial
    from gebeam.system import System

    base = _study(Path(tempfile.mkdtemp()), reps, 0.1)
    st = S.load_study(base)
    ovs = [st.case_overrides(c) for c in range(reps)]
    text, source = st.model_text, st.model_source
    template = ModelTemplate(text, source, list(st.fixed))
    models = [template.variant(ov)[0] for ov in ovs]
    system = System(models[0].discretize())

    def best(f):
        f(0)
        b = float("inf")
        for _ in range(5):
            c0 = time.process_time()
            for i in range(reps):
                f(i)
            b = min(b, (time.process_time() - c0) / reps)
        return 1e3 * b

    def accelerations(i):
        system.update_model(models[i])
        state = system.initial_state()
        _apply_initial(system, state, models[i])
        Newmark().initial_accelerations(system, state)

    out = {"variant_ms": best(lambda i: template.variant(ovs[i])),
           "update_model_ms": best(lambda i: system.update_model(models[i]))}
    out["initial_accelerations_ms"] = best(accelerations) - out["update_model_ms"]
    loop = [0.0]
    real = kernels_step.newmark_march

    def timed(*a):
        c0 = time.process_time()
        r = real(*a)
        loop[0] += time.process_time() - c0
        return r

    kernels_step.newmark_march = timed
    try:
        parts_ = st.parts
        case = best(lambda i: S.run_case(parts_, ovs[i]))
        loop[0] = 0.0
        for i in range(reps):
            S.run_case(parts_, ovs[i])
        out["case_1_step_ms"], out["loop_1_step_ms"] = case, 1e3 * loop[0] / reps
    finally:
        kernels_step.newmark_march = real
    out["case_besides_loop_ms"] = out["case_1_step_ms"] - out["loop_1_step_ms"]
    out["rest_ms"] = out["case_besides_loop_ms"] - out["variant_ms"] - out["update_model_ms"] - \
        out["initial_accelerations_ms"]
    return out


# the parts of a case that splits() times, each by the function that does it (module, attribute path),
# exclusive of the other parts it calls; a tree without one of them has nothing under its name
SPLITS = [
    ("variant", "the case's model (ModelTemplate.variant)", "gebeam.io.model_file", "ModelTemplate.variant"),
    ("update_model", "System.update_model", "gebeam.system", "System.update_model"),
    ("initial_accelerations", "initial accelerations", "gebeam.integrators", "initial_accelerations"),
    ("recorder", "recorder (made, initial step stored, result)", "gebeam.solver", "Recorder.__init__"),
    ("recorder", None, "gebeam.solver", "Recorder.store"),
    ("recorder", None, "gebeam.solver", "Recorder.result"),
    ("step_check", "step check's set-up (initial energy)", "gebeam.solver", "StepCheck.__init__"),
    ("compiled_setup", "compiled loop's set-up and Python (fast_march, another part's)", "gebeam.solver",
     "compiled_march"),
    ("compiled_setup", None, "gebeam.fast_march", "CompiledNewmark.run"),
    ("loop", "the compiled loop, 1 step (kernels_step.newmark_march)", "gebeam.compiled", "kernels_step.newmark_march"),
    ("outputs", "the outputs (Output.evaluate)", "gebeam.study", "Output.evaluate"),
]


def splits(reps: int = 300) -> dict:
    """In this process: wall time per P4 case (1 step) of each part of ``study.run_case`` (SPLITS:
    perf_counter around each function, exclusive of the other parts it calls), and ``rest``: the
    case less its parts (run_case's, analysis.run's and solve_dynamic's own work, the state, the
    grid).  Best of 5 repetitions of ``reps`` consecutive cases of the EI study, as a worker runs them."""
    from gebeam import study as S

    st = S.load_study(_study(Path(tempfile.mkdtemp()), reps, 0.1))
    parts_, ovs = st.parts, [st.case_overrides(c) for c in range(reps)]
    acc, stack = {}, []
    undo = _wrap_parts(SPLITS, acc, stack)
    try:
        for i in range(min(20, reps)):
            S.run_case(parts_, ovs[i])
        best = None
        for _ in range(5):
            acc.clear()
            t0 = time.perf_counter()
            for ov in ovs:
                S.run_case(parts_, ov)
            total = time.perf_counter() - t0
            if best is None or total < best[0]:
                best = (total, dict(acc))
    finally:
        for owner, name, f in reversed(undo):
            setattr(owner, name, f)
    total, a = best
    out = {k: 1e3 * v / reps for k, v in a.items()}
    out["case_ms"] = 1e3 * total / reps
    out["rest"] = out["case_ms"] - sum(v for k, v in out.items() if k != "case_ms")
    return out


# the sweep layer's own parts around the cases (PHASES = these and SPLITS), each by the function that does it
SWEEP_SPLITS = [
    ("study", "the study file (load_study: parse, check, design)", "gebeam.parameter_sweep", "load_study"),
    ("store_create", "the store's creation (xarray to_zarr of the empty dataset)", "gebeam.parameter_sweep",
     "_create_store"),
    ("overrides", "the cases' --set strings (Study.case_overrides)", "gebeam.study", "Study.case_overrides"),
    ("batch", "run_batch's own work (the cases' rows stacked)", "gebeam.parameter_sweep", "run_batch"),
    ("run_case", "run_case, analysis.run, solve_dynamic and _march: their own work", "gebeam.parameter_sweep",
     "run_case"),
    ("store_write", "the store's writes (_Writer.flush: open, write)", "gebeam.parameter_sweep", "_Writer.flush"),
    ("record", "the driver's bookkeeping per batch (record: writer.add, counts, progress)", "gebeam.parameter_sweep",
     "_Writer.add"),
]
PHASES = SWEEP_SPLITS + SPLITS


def _wrap_parts(entries, acc, stack):
    """perf_counter around each function of ``entries`` (exclusive of the others it calls), into ``acc``."""
    import importlib

    def wrap(owner, name, key):
        f = getattr(owner, name)

        def timed(*a, **k):
            stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                dt = time.perf_counter() - t0
                inner = stack.pop()
                acc[key] = acc.get(key, 0.0) + dt - inner
                if stack:
                    stack[-1] += dt
        setattr(owner, name, timed)
        return owner, name, f

    undo = []
    for key, _, module, path in entries:
        try:
            owner = importlib.import_module(module)
            *chain, name = path.split(".")
            for c in chain:
                owner = getattr(owner, c)
            getattr(owner, name)
        except (ImportError, AttributeError):
            continue
        undo.append(wrap(owner, name, key))
    return undo


def phases(n: int = 300, t_end: float = 15.0) -> dict:
    """In this process: wall ms per case of each phase of ``gb.sweep(study, store, workers=0)`` over
    ``n`` P4 cases to ``t_end`` (150 steps at 15), warm (a sweep before), best of 3 sweeps: the
    sweep layer's parts (SWEEP_SPLITS) and a case's (SPLITS), each exclusive of the others, and
    ``rest``: the sweep less its parts (the driver's loop)."""
    import gebeam as gb

    d = Path(tempfile.mkdtemp())
    study = _study(d, n, t_end)
    gb.sweep(_study(d, 4, 1.0), d / "warm.zarr", workers=0)
    acc, stack = {}, []
    undo = _wrap_parts(PHASES, acc, stack)
    best = None
    try:
        for _ in range(3):
            acc.clear()
            t0 = time.perf_counter()
            gb.sweep(study, d / "s.zarr", workers=0, overwrite=True)
            total = time.perf_counter() - t0
            if best is None or total < best[0]:
                best = (total, dict(acc))
    finally:
        for owner, name, f in reversed(undo):
            setattr(owner, name, f)
    total, a = best
    out = {k: 1e3 * v / n for k, v in a.items()}
    out["sweep_ms"] = 1e3 * total / n
    out["rest"] = out["sweep_ms"] - sum(v for k, v in out.items() if k != "sweep_ms")
    out["t_end"], out["cases"] = t_end, n
    return out


def phases_table(runs: dict) -> None:
    keys = list(dict.fromkeys(k for k, label, _, _ in PHASES if label))
    labels = {k: label for k, label, _, _ in PHASES if label}
    labels.update(rest="the rest (the driver's loop)", sweep_ms="**the sweep, per case**",
                  loop="the compiled loop (kernels_step.newmark_march)")
    print("\nWall ms per P4 case (150 steps) of gb.sweep(..., workers=0) by phase, perf_counter around each "
          "function (exclusive), the sweep of the rounds that took least\n")
    names = list(runs)
    print("| phase | " + " | ".join(names) + " |\n|---|" + "---|" * len(names))
    for key in keys + ["rest", "sweep_ms"]:
        label = labels[key]
        print(f"| {label} | " + " | ".join(f"{runs[t].get(key, 0.0):.3f}" for t in names) + " |")


def profile(reps: int = 300, top: int = 25) -> list:
    """cProfile of ``reps`` consecutive P4 cases (1 step) in this process: the ``top`` functions by
    their own time, (calls, own ms per case, cumulative ms per case, function)."""
    import cProfile
    import pstats

    from gebeam import study as S

    st = S.load_study(_study(Path(tempfile.mkdtemp()), reps, 0.1))
    parts_, ovs = st.parts, [st.case_overrides(c) for c in range(reps)]
    for i in range(min(20, reps)):
        S.run_case(parts_, ovs[i])
    pr = cProfile.Profile()
    pr.enable()
    for ov in ovs:
        S.run_case(parts_, ov)
    pr.disable()
    stats = pstats.Stats(pr).stats
    rows = sorted(((v[1], 1e3 * v[2] / reps, 1e3 * v[3] / reps, f"{Path(k[0]).name}:{k[1]}({k[2]})")
                   for k, v in stats.items()), key=lambda r: -r[1])
    return rows[:top]


def _cluster(k: int):
    """The LocalCluster ``gebeam sweep`` starts in the tree being measured
    (``parameter_sweep.local_cluster``), or, in a tree without one, the one it started there."""
    import logging

    from gebeam import parameter_sweep

    if hasattr(parameter_sweep, "local_cluster"):
        return parameter_sweep.local_cluster(k)
    from distributed import LocalCluster

    return LocalCluster(n_workers=k, threads_per_worker=1, processes=True, dashboard_address=":0",
                        silence_logs=logging.ERROR, env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                                                         "MKL_NUM_THREADS": "1"})


def rates(n: int) -> dict:
    """In this process: N full P4 cases (150 steps) through LocalClusters of 1 and 2 worker
    processes (each started and warmed up by a sweep of its own before the clock starts), the rate,
    the parallel efficiency rate(2) / (2 rate(1)), and the CPU time per case of this process (the
    client, the scheduler, the nannies, the store's writes: with 2 workers on 2 cores, taken from a
    worker) and of each worker process."""
    import psutil
    from distributed import Client

    import gebeam as gb

    def cpu(p):
        t = p.cpu_times()
        return t.user + t.system

    me = psutil.Process()
    out = {"cases": n}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        warm, s = _study(d, 4, 1.0), _study(d, n, 15.0)
        for k in (1, 2):
            with _cluster(k) as c, Client(c) as client:
                gb.sweep(warm, d / "warm.zarr", client=client, overwrite=True)  # imports, kernels loaded
                kids = [p for p in me.children(recursive=True) if p.pid in set(client.run(os.getpid).values())]
                k0, m0, load0 = [cpu(p) for p in kids], cpu(me), os.getloadavg()[0]
                t0 = time.perf_counter()
                rep = gb.sweep(s, d / f"s{k}.zarr", client=client, overwrite=True)
                wall = time.perf_counter() - t0
                main_cpu, worker_cpu = cpu(me) - m0, [cpu(p) - a for p, a in zip(kids, k0)]
                sec = rep.dataset["seconds"].values
            out[k] = {"wall": wall, "rate": n / wall, "tasks": rep.tasks, "completed": rep.completed,
                      "main_cpu_per_case_ms": 1e3 * main_cpu / n, "main_cpu_share": main_cpu / wall,
                      "worker_cpu_per_case_ms": 1e3 * sum(worker_cpu) / n,
                      "busy": float(sec.sum()) / (k * wall), "load_average": [load0, os.getloadavg()[0]]}
    out["efficiency"] = out[2]["rate"] / (2 * out[1]["rate"])
    return out


def _timed_batch(*args):
    """run_batch with the worker's process id and the batch's start and end on the machine's clock
    (perf_counter is CLOCK_MONOTONIC: the same in every process of the machine)."""
    import os
    import time

    from gebeam.parameter_sweep import run_batch

    t0 = time.perf_counter()
    out = run_batch(*args)
    out["_clock"] = (os.getpid(), t0, time.perf_counter())
    return out


def timeline(n: int, k: int = 2, reps: int = 4) -> dict:
    """In this process: ``reps`` sweeps of ``n`` full P4 cases on a warm LocalCluster of ``k``
    workers, with each batch's start and end where it ran: how long after the sweep starts each
    worker's first case starts, how long before the sweep ends its last one ends, the tasks and the
    rate.  The median over the workers and the sweeps."""
    import numpy as np
    from distributed import Client

    import gebeam as gb
    from gebeam import parameter_sweep as P

    d = Path(tempfile.mkdtemp())
    study = _study(d, n, 15.0)
    real, add = P.run_batch, P._Writer.add
    seen = []

    def logged(self, batch):
        seen.append(batch["_clock"])
        return add(self, batch)

    P.run_batch, P._Writer.add = _timed_batch, logged
    starts, ends, rates, tasks = [], [], [], []
    try:
        with _cluster(k) as c, Client(c) as client:
            gb.sweep(_study(d, 4, 1.0), d / "warm.zarr", client=client)
            for _ in range(reps):
                seen.clear()
                t0 = time.perf_counter()
                rep = gb.sweep(study, d / "s.zarr", client=client, overwrite=True)
                t1 = time.perf_counter()
                by = {}
                for pid, a, b in seen:
                    by.setdefault(pid, []).append((a, b))
                starts += [min(a for a, _ in v) - t0 for v in by.values()]
                ends += [t1 - max(b for _, b in v) for v in by.values()]
                rates.append(n / (t1 - t0))
                tasks.append(rep.tasks)
    finally:
        P.run_batch, P._Writer.add = real, add
    return {"first_case_ms": 1e3 * float(np.median(starts)), "idle_at_end_ms": 1e3 * float(np.median(ends)),
            "rates": rates, "tasks": tasks, "workers": k, "cases": n}


def _run(src: Path, *args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "benchmarks.sweep_overhead", *args], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=1800)
    if p.returncode:
        raise RuntimeError(p.stderr[-2000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sweep_overhead", description=__doc__.split("\n")[0])
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--rates-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--parts-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--splits-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--phases-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--timeline-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--timeline", action="store_true", help="only when the workers' first and last cases run in "
                                                             "sweeps of --cases full P4 cases at 2 workers, both trees")
    ap.add_argument("--phases", action="store_true", help="only the per-phase wall time of in-process sweeps of "
                                                           "--cases full P4 cases, both trees, best of --rounds")
    ap.add_argument("--profile-child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--no-rates", action="store_true", help="leave out the LocalCluster rates (a quick split)")
    ap.add_argument("--quick", action="store_true", help="small sizes (checks that it runs)")
    ap.add_argument("--before", help="a worktree of the code before (its src is put on PYTHONPATH); required")
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds of before / after")
    ap.add_argument("--cases", type=int, default=300, help="full P4 cases per rate measurement")
    ap.add_argument("--rates-only", action="store_true", help="only the rates at 1 and 2 workers (a quiet window)")
    ap.add_argument("--json", default=str(HERE / "results-sweep-overhead.json"))
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child)))
        return 0
    if args.parts_child:
        print(json.dumps(parts(args.parts_child)))
        return 0
    if args.splits_child:
        print(json.dumps(splits(args.splits_child)))
        return 0
    if args.phases_child:
        print(json.dumps(phases(args.phases_child)))
        return 0
    if args.timeline_child:
        print(json.dumps(timeline(args.timeline_child)))
        return 0
    if args.profile_child:
        print(json.dumps(profile(args.profile_child)))
        return 0
    if args.rates_child:
        print(json.dumps(rates(args.rates_child), default=float))
        return 0
    if not args.before:
        ap.error("--before PATH (a worktree of the code to compare with) is required")
    n, nr = (8, 8) if args.quick else (60, args.cases)
    trees = {"before": Path(args.before) / "src", "after": ROOT / "src"}
    if args.timeline:
        load0 = os.getloadavg()
        runs = {k: [] for k in trees}
        for _ in range(1 if args.quick else args.rounds):
            for k, src in trees.items():
                runs[k].append(_run(src, "--timeline-child", str(nr)))
        Path(args.json).write_text(json.dumps({"load_average_start": load0, "load_average_end": os.getloadavg(),
                                               "timeline": runs}, indent=1))
        print(f"load average {load0[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; {nr} P4 cases, "
              "2 workers, 4 sweeps per round\n")
        print("| code | first case starts, ms after the sweep (median per round) | idle at the end, ms | tasks | "
              "cases/s |\n|---|---|---|---|---|")
        for k, v in runs.items():
            first = ", ".join(f"{r['first_case_ms']:.0f}" for r in v)
            idle = ", ".join(f"{r['idle_at_end_ms']:.0f}" for r in v)
            tasks = ", ".join(str(sorted(r["tasks"])[len(r["tasks"]) // 2]) for r in v)
            best = ", ".join(f"{max(r['rates']):.0f}" for r in v)
            print(f"| {k} | {first} | {idle} | {tasks} | {best} |")
        return 0
    if args.phases:
        load0 = os.getloadavg()
        runs = {k: [] for k in trees}
        for _ in range(1 if args.quick else args.rounds):
            for k, src in trees.items():
                runs[k].append(_run(src, "--phases-child", str(nr)))
        best = {k: min(v, key=lambda x: x["sweep_ms"]) for k, v in runs.items()}
        Path(args.json).write_text(json.dumps({"load_average_start": load0, "load_average_end": os.getloadavg(),
                                               "phases": best, "all_phase_rounds": runs}, indent=1))
        print(f"load average {load0[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
        phases_table(best)
        return 0
    runs = {k: [] for k in trees}
    rate_runs = {k: [] for k in trees}
    part_runs = {k: [] for k in trees}
    split_runs = {k: [] for k in trees}
    load0 = os.getloadavg()
    for _ in range(1 if args.quick else args.rounds):
        for k, src in trees.items():  # alternated: the machine's load moves
            if not args.rates_only:
                runs[k].append(_run(src, "--child", str(n)))
                part_runs[k].append(_run(src, "--parts-child", str(40 if args.quick else 200)))
                split_runs[k].append(_run(src, "--splits-child", str(40 if args.quick else 300)))
            if not args.no_rates:
                rate_runs[k].append(_run(src, "--rates-child", str(nr)))
    top = [] if args.rates_only else _run(trees["after"], "--profile-child", str(40 if args.quick else 300))
    best = {k: {c: min((r[c] for r in v), key=lambda x: x["overhead_ms"]) for c in ("cpu", "wall")}
            for k, v in runs.items() if v}
    # the best rate of each tree and worker count over the rounds (the machine's other jobs only slow a run)
    best_rates = {}
    for k, v in rate_runs.items():
        if not v:
            continue
        b = {w: max((r[w] for r in v), key=lambda x: x["rate"]) for w in ("1", "2")}
        b["efficiency"] = b["2"]["rate"] / (2 * b["1"]["rate"])
        b["efficiency_per_round"] = [r["efficiency"] for r in v]
        best_rates[k] = b
    r = {"quick": args.quick, "cpu_count": os.cpu_count(), "load_average_start": load0,
         "load_average_end": os.getloadavg(), "cases": n, "rate_cases": nr, "overhead": best, "all_rounds": runs,
         "rates": best_rates, "all_rate_rounds": rate_runs,
         # the round whose case cost least besides its loop (its parts add up)
         "parts": {k: min(v, key=lambda x: x["case_besides_loop_ms"]) for k, v in part_runs.items() if v},
         "all_part_rounds": part_runs,
         # the round whose case took least (its parts add up to it)
         "splits": {k: min(v, key=lambda x: x["case_ms"]) for k, v in split_runs.items() if v},
         "all_split_rounds": split_runs,
         "profile_after": [dict(zip(("calls", "own_ms_per_case", "cumulative_ms_per_case", "function"), r))
                           for r in top]}
    Path(args.json).write_text(json.dumps(r, indent=1, default=float))
    if args.rates_only:
        print(f"load average {load0[0]:.1f} at the start, {r['load_average_end'][0]:.1f} at the end")
        best_rates_table(best_rates, rate_runs, nr)
        return 0
    print(f"P4 through gb.sweep(workers=0), {n} cases; load average {load0[0]:.1f} at the start, "
          f"{r['load_average_end'][0]:.1f} at the end\n")
    print("| code | clock | ms per case, 1 step | ms per case, 10 steps | ms per step | overhead ms per case |")
    print("|---|---|---|---|---|---|")
    for k, b in best.items():
        for c, x in b.items():
            print(f"| {k} | {c} | {x['per_case_1_step_ms']:.2f} | {x['per_case_10_steps_ms']:.2f} | "
                  f"{x['per_step_ms']:.2f} | {x['overhead_ms']:.2f} |")
    print("\nCPU ms per P4 case (1 step) besides its compiled loop, by part (the round of the cheapest case)\n")
    names = [("variant_ms", "the case's model (ModelTemplate.variant)"), ("update_model_ms", "System.update_model"),
             ("initial_accelerations_ms", "initial accelerations"), ("rest_ms", "the rest (run set-up, recorder, "
                                                                    "outputs, result)"),
             ("case_besides_loop_ms", "the case besides its loop"), ("loop_1_step_ms", "the compiled loop, 1 step")]
    print("| part | before | after |\n|---|---|---|")
    for key, label in names:
        print(f"| {label} | {r['parts']['before'][key]:.3f} | {r['parts']['after'][key]:.3f} |")
    splits_table(r["splits"])
    print("\ncProfile of this tree, 300 P4 cases of 1 step: the functions with the most own time\n")
    print("| calls per case | own ms per case | cumulative ms per case | function |\n|---|---|---|---|")
    for row in top[:20]:
        print(f"| {row[0] / 300:.0f} | {row[1]:.4f} | {row[2]:.4f} | `{row[3]}` |")
    if best_rates:
        best_rates_table(best_rates, rate_runs, nr)
    return 0


def splits_table(sp):
    print("\nWall ms per P4 case (1 step) by part, perf_counter around each function (exclusive), the round of the "
          "cheapest case\n")
    print("| part | before | after |\n|---|---|---|")
    labels = [(k, label) for k, label, _, _ in SPLITS if label] + [("rest", "the rest (run_case, run, solve_dynamic "
                                                                          "and _march's own work)"),
                                                                 ("case_ms", "**the case**")]
    for key, label in labels:
        b, a = (sp.get(t, {}).get(key, 0.0) for t in ("before", "after"))
        print(f"| {label} | {b:.3f} | {a:.3f} |")


def best_rates_table(best_rates, rate_runs, nr):
    print(f"\n{nr} P4 cases of 150 steps through LocalClusters, best of {len(rate_runs['after'])} alternated rounds\n")
    print("| code | workers | cases/s | tasks | this process' CPU ms per case (share of a core) | workers' CPU ms "
          "per case | time in cases | load average |")
    print("|---|---|---|---|---|---|---|---|")
    for k, b in best_rates.items():
        for w in ("1", "2"):
            x = b[w]
            print(f"| {k} | {w} | {x['rate']:.1f} | {x['tasks']} | {x['main_cpu_per_case_ms']:.2f} "
                  f"({100 * x['main_cpu_share']:.1f}%) | {x['worker_cpu_per_case_ms']:.2f} | {100 * x['busy']:.0f}% | "
                  f"{x['load_average'][0]:.1f} to {x['load_average'][1]:.1f} |")
        print(f"| {k} | efficiency | {100 * b['efficiency']:.0f}% (rounds: "
              f"{', '.join(f'{100 * e:.0f}%' for e in b['efficiency_per_round'])}) | | | | | |")


if __name__ == "__main__":
    sys.exit(main())
