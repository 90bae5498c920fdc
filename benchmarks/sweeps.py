"""Small models fast: what a parameter study's case costs, ``python -m benchmarks.sweeps [--quick]``.

Measured in one run, one process (and its workers):

  serial loop   the seed's P4 (5 quadratic elements, h = 0.1, 150 steps: t_end = 15) over N values of
                EI, as a user's loop would do it: load_model(file, --set values) and gebeam.run per case
  sweep serial  the same N cases through gebeam's sweep layer in this process (``workers=0``):
                study file, zarr store, batches
  sweep k       the same cases on a LocalCluster of k = 1 and 2 worker processes, started (and warmed
                up by a sweep of its own) before the clock starts; the cluster's start-up is reported apart.
                Parallel efficiency at 2 workers = rate(2) / (2 rate(1)).
  small cases   P4 to t = 1 (10 steps) through one worker against the serial loop: batching at work
  P3 step       the 10-element P3 cantilever (benchmarks.cases.gebeam_p3, orders 1 and 2): time per step

Targets (issue 19): >= 200 P4 cases/s through the sweep on 2 cores, parallel efficiency >= 90% at 2
workers, the 10-element P3 step 5 times faster than before.  Nothing here asserts a time.

Every sweep row is warm: the in-process sweep after a small sweep of its own in the same process (the
first sweep of a process imports xarray and zarr, about 1 s: 3.3 ms a case over 300 cases, which the
row measured before), the clusters after theirs.  Each row gives the CPU time per case of this
process (client, scheduler, nannies, the store's writes: on 2 cores, with 2 workers, taken from a
worker) and of the workers, steadier than wall time on a shared machine: with C = the cases' own
CPU in a worker alone, the CPU bound of the efficiency at 2 workers is C / (workers' + this
process' CPU per case).

``--base TREE`` (a source tree of gebeam, e.g. a worktree of the code before) runs this script in
fresh processes of both trees (``PYTHONPATH=TREE/src``, ``GEBEAM_JIT=1`` in both: the same
kernels), alternated ``--rounds`` times, and prints the best of each row side by side.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import gebeam as gb  # noqa: E402
from benchmarks.sweep_overhead import _study  # noqa: E402  (the P4 study over EI, one text for both)
from gebeam.examples import EXAMPLES  # noqa: E402
from gebeam.io.model_file import load_model  # noqa: E402

P4 = EXAMPLES["p4_flying_beam"].cases[0].model_file


def serial_loop(n: int, t_end: float) -> dict:
    eis = [float(x) for x in np.linspace(250.0, 1000.0, n)]
    t0, c0 = time.perf_counter(), time.process_time()
    for ei in eis:
        model, analysis = load_model(P4, [f"analysis.t_end={t_end!r}", f"sections.spaghetti.EI1={ei!r}",
                                          f"sections.spaghetti.EI2={ei!r}"])
        gb.run(model, analysis)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"cases": n, "wall": wall, "rate": n / wall, "per_case_ms": 1e3 * wall / n, "cpu_per_case_ms": 1e3 * cpu / n}


def _cpu(p) -> float:
    t = p.cpu_times()
    return t.user + t.system


def sweep_rate(study: Path, store: Path, client=None, **kw) -> dict:
    import psutil

    me = psutil.Process()
    kids = []
    if client is not None:
        pids = set(client.run(os.getpid).values())
        kids = [p for p in me.children(recursive=True) if p.pid in pids]
    m0, k0 = _cpu(me), [_cpu(p) for p in kids]
    t0 = time.perf_counter()
    rep = gb.sweep(study, store, overwrite=True, client=client, **kw)
    wall = time.perf_counter() - t0
    main_cpu, worker_cpu = _cpu(me) - m0, sum(_cpu(p) - a for p, a in zip(kids, k0))
    assert rep.completed == rep.n_cases, rep.summary()
    sec = rep.dataset["seconds"].values
    # the workers' time in cases (each case's own wall time, measured where it ran) over what they had:
    # 1 - busy is what scheduling, transfers and the store's writes cost
    n_workers = max(rep.workers, 1)
    n = rep.n_cases
    out = {"cases": n, "wall": wall, "rate": n / wall, "per_case_ms": 1e3 * wall / n,
           "tasks": rep.tasks, "case_seconds_median_ms": 1e3 * float(np.median(sec)),
           "case_seconds_mean_ms": 1e3 * float(np.mean(sec)),
           "busy": float(np.sum(sec)) / (n_workers * wall), "main_cpu_per_case_ms": 1e3 * main_cpu / n,
           "main_cpu_share": main_cpu / wall}
    if kids:
        out["worker_cpu_per_case_ms"] = 1e3 * worker_cpu / n
    return out


def _cluster(k: int):
    """The LocalCluster ``gebeam sweep`` starts (parameter_sweep.local_cluster), or, in a tree
    without one, the one it started there."""
    from gebeam import parameter_sweep

    if hasattr(parameter_sweep, "local_cluster"):
        return parameter_sweep.local_cluster(k)
    from distributed import LocalCluster

    return LocalCluster(n_workers=k, threads_per_worker=1, processes=True, dashboard_address=":0",
                        silence_logs=logging.ERROR, env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})


def on_cluster(k: int, study: Path, warm: Path, store: Path) -> dict:
    from distributed import Client

    t0 = time.perf_counter()
    with _cluster(k) as c, Client(c) as client:
        startup = time.perf_counter() - t0
        t1 = time.perf_counter()
        gb.sweep(warm, store.with_name("warm.zarr"), client=client, overwrite=True)  # imports, kernels loaded
        warmup = time.perf_counter() - t1
        r = sweep_rate(study, store, client=client)
    r.update(workers=k, startup=startup, warmup=warmup)
    return r


def p3_steps(quick: bool) -> dict:
    from benchmarks import cases

    out = {}
    for order in (1, 2):
        cases.gebeam_p3(10, order, n_steps=20)  # warm
        best = min((cases.gebeam_p3(10, order, n_steps=50 if quick else 300) for _ in range(3)),
                   key=lambda r: r["per_step"])
        out[f"order{order}"] = {"per_step_ms": 1e3 * best["per_step"],
                                "iterations_per_step": best["newton_iterations"] / best["n_steps"]}
    return out


ROWS = (("serial_loop", "serial loop (load_model + run)"), ("sweep_serial", "gebeam sweep --workers 0"),
        ("sweep_1", "gebeam sweep, 1 worker"), ("sweep_2", "gebeam sweep, 2 workers"),
        ("small_sweep_1", "small cases (t = 1), 1 worker"))


def measure(n: int, quick: bool) -> dict:
    t_end = 1.0 if quick else 15.0
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        study, warm = _study(d, n, t_end), _study(d, 4, 1.0)
        serial_loop(2, 1.0)  # kernels loaded
        r = {"quick": quick, "cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
             "model": f"P4, 5 quadratic elements, h = 0.1, t_end = {t_end:g}", "serial_loop": serial_loop(n, t_end)}
        gb.sweep(warm, d / "warm.zarr", workers=0)  # xarray and zarr imported, as the clusters' rows are warm
        r["sweep_serial"] = sweep_rate(study, d / "s.zarr", workers=0)
        # small cases (P4 to t = 1: 10 steps), where batching matters: the loop against one worker
        n_small = 12 if quick else 300
        small = _study(d, n_small, 1.0)
        r["n_small"] = n_small
        r["small_serial_loop"] = serial_loop(n_small, 1.0)
        r["small_sweep_1"] = on_cluster(1, small, warm, d / "small.zarr")
        r["small_overhead"] = 1.0 - r["small_sweep_1"]["rate"] / r["small_serial_loop"]["rate"]
        r["sweep_1"] = on_cluster(1, study, warm, d / "c1.zarr")
        r["sweep_2"] = on_cluster(2, study, warm, d / "c2.zarr")
        r["parallel_efficiency_2"] = r["sweep_2"]["rate"] / (2 * r["sweep_1"]["rate"])
        # the CPU bound of the efficiency: the cases' CPU in one worker over what a case costs in all at 2
        r["cpu_efficiency_2"] = r["sweep_1"]["worker_cpu_per_case_ms"] / (
            r["sweep_2"]["worker_cpu_per_case_ms"] + r["sweep_2"]["main_cpu_per_case_ms"])
        r["p3_10_elements"] = p3_steps(quick)
        r["load_average_end"] = os.getloadavg()
    return r


def report(r: dict, n: int) -> None:
    print(f"P4 cases ({r['model']}), {n} per row; load average {r['load_average'][0]:.1f} at the start, "
          f"{r['load_average_end'][0]:.1f} at the end on {r['cpu_count']} cores\n")
    print("| how | cases/s | ms per case | tasks | time in cases | this process' CPU ms per case | workers' CPU ms "
          "per case |\n|---|---|---|---|---|---|---|")
    for key, label in ROWS:
        x = r[key]
        busy = f"{100 * x['busy']:.0f}%" if "busy" in x else "-"
        main = f"{x['main_cpu_per_case_ms']:.2f}" if "main_cpu_per_case_ms" in x else f"{x['cpu_per_case_ms']:.2f}"
        work = f"{x['worker_cpu_per_case_ms']:.2f}" if "worker_cpu_per_case_ms" in x else "-"
        print(f"| {label} | {x['rate']:.1f} | {x['per_case_ms']:.2f} | {x.get('tasks', '-')} | {busy} | {main} | "
              f"{work} |")
    sm = r["small_sweep_1"]
    print(f"\nsmall cases (P4 to t = 1, {r['n_small']} of them): serial loop "
          f"{r['small_serial_loop']['per_case_ms']:.1f} ms a case, 1 worker {sm['per_case_ms']:.1f} ms a case in "
          f"{sm['tasks']} tasks; the worker spent "
          f"{100 * sm['busy']:.0f}% of the sweep's time in cases")
    print(f"parallel efficiency at 2 workers: {100 * r['parallel_efficiency_2']:.0f}% (rates), "
          f"{100 * r['cpu_efficiency_2']:.0f}% (CPU bound: a case's CPU in 1 worker over its CPU at 2, "
          f"workers' and this process'); cluster start-up {r['sweep_2']['startup']:.1f} s, warm-up "
          f"{r['sweep_2']['warmup']:.1f} s (not in the rates)")
    for k, v in r["p3_10_elements"].items():
        print(f"P3, 10 elements, {k}: {v['per_step_ms']:.3f} ms per step ({v['iterations_per_step']:.2f} Newton "
              "iterations per step)")


def side_by_side(base: str, n: int, quick: bool, rounds: int, path: str) -> dict:
    """This script in fresh processes of ``base`` and this tree, alternated; the best of each row."""
    runs = {"base": [], "new": []}
    trees = {"base": Path(base), "new": HERE.parent}
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as d:
        for _ in range(rounds):
            for k, tree in trees.items():
                out = Path(d) / f"{k}.json"
                env = dict(os.environ, GEBEAM_JIT="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
                           PYTHONPATH=os.pathsep.join([str(tree / "src"), str(HERE.parent)]))
                cmd = [sys.executable, "-m", "benchmarks.sweeps", "--cases", str(n), "--json", str(out)]
                p = subprocess.run(cmd + (["--quick"] if quick else []), cwd=HERE.parent, env=env,
                                   capture_output=True, text=True)
                if p.returncode:
                    raise RuntimeError(f"{tree}: {p.stderr[-3000:]}")
                runs[k].append(json.loads(out.read_text()))
    best = {}
    for k, v in runs.items():
        best[k] = {key: max((r[key] for r in v), key=lambda x: x["rate"]) for key, _ in ROWS}
        best[k]["cpu_efficiency_2"] = [r["cpu_efficiency_2"] for r in v]
        best[k]["parallel_efficiency_2"] = [r["parallel_efficiency_2"] for r in v]
    res = {"base": trees["base"].name, "rounds": rounds, "cases": n, "load_average_start": load0,
           "load_average_end": os.getloadavg(), "best": best, "runs": runs}
    print(f"{n} P4 cases per row, best of {rounds} alternated rounds (fresh processes, GEBEAM_JIT=1 in both); "
          f"load average {load0[0]:.1f} at the start, {res['load_average_end'][0]:.1f} at the end\n")
    print("| how | cases/s, base | cases/s, this tree | ratio | this process' CPU ms per case, base / this | "
          "workers' CPU ms per case, base / this | time in cases, base / this |\n|---|---|---|---|---|---|---|")
    for key, label in ROWS:
        b, a = best["base"][key], best["new"][key]

        def two(f, x=b, y=a):
            return f"{f(x)} / {f(y)}"
        main = two(lambda x: f"{x.get('main_cpu_per_case_ms', x.get('cpu_per_case_ms')):.2f}")
        work = two(lambda x: f"{x['worker_cpu_per_case_ms']:.2f}" if "worker_cpu_per_case_ms" in x else "-")
        busy = two(lambda x: f"{100 * x['busy']:.0f}%" if "busy" in x else "-")
        print(f"| {label} | {b['rate']:.1f} | {a['rate']:.1f} | {a['rate'] / b['rate']:.2f} | {main} | {work} | "
              f"{busy} |")
    for k in ("base", "new"):
        pe = ", ".join(f"{100 * e:.0f}%" for e in best[k]["parallel_efficiency_2"])
        ce = ", ".join(f"{100 * e:.0f}%" for e in best[k]["cpu_efficiency_2"])
        print(f"{k}: parallel efficiency at 2 workers per round {pe}; CPU bound per round {ce}")
    Path(path).write_text(json.dumps(res, indent=1, default=float))
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sweeps", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (checks that it runs, not how fast)")
    ap.add_argument("--cases", type=int, default=None, help="cases per measurement (default 60; quick 4)")
    ap.add_argument("--json", default=None, help="where to write the numbers (default benchmarks/results-sweeps.json, "
                                                 "with --base results-sweeps-side-by-side.json)")
    ap.add_argument("--base", help="a source tree of gebeam to measure side by side with this one")
    ap.add_argument("--rounds", type=int, default=2, help="with --base: alternated rounds (default 2)")
    args = ap.parse_args(argv)
    n = args.cases or (4 if args.quick else 60)
    if args.base:
        side_by_side(args.base, n, args.quick, args.rounds, args.json or str(HERE / "results-sweeps-side-by-side.json"))
        return 0
    r = measure(n, args.quick)
    report(r, n)
    Path(args.json or str(HERE / "results-sweeps.json")).write_text(json.dumps(r, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
