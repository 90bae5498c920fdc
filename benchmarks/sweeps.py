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
"""

from __future__ import annotations

import argparse
import json
import logging
import os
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


def sweep_rate(study: Path, store: Path, **kw) -> dict:
    t0 = time.perf_counter()
    rep = gb.sweep(study, store, overwrite=True, **kw)
    wall = time.perf_counter() - t0
    assert rep.completed == rep.n_cases, rep.summary()
    sec = rep.dataset["seconds"].values
    # the workers' time in cases (each case's own wall time, measured where it ran) over what they had:
    # 1 - busy is what scheduling, transfers and the store's writes cost
    n_workers = max(rep.workers, 1)
    return {"cases": rep.n_cases, "wall": wall, "rate": rep.n_cases / wall, "per_case_ms": 1e3 * wall / rep.n_cases,
            "tasks": rep.tasks, "case_seconds_median_ms": 1e3 * float(np.median(sec)),
            "busy": float(np.sum(sec)) / (n_workers * wall)}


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sweeps", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (checks that it runs, not how fast)")
    ap.add_argument("--cases", type=int, default=None, help="cases per measurement (default 60; quick 4)")
    ap.add_argument("--json", default=str(HERE / "results-sweeps.json"), help="where to write the numbers")
    args = ap.parse_args(argv)
    n = args.cases or (4 if args.quick else 60)
    t_end = 1.0 if args.quick else 15.0
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        study, warm = _study(d, n, t_end), _study(d, 4, 1.0)
        serial_loop(2, 1.0)  # kernels loaded
        r = {"quick": args.quick, "cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
             "model": f"P4, 5 quadratic elements, h = 0.1, t_end = {t_end:g}",
             "serial_loop": serial_loop(n, t_end), "sweep_serial": sweep_rate(study, d / "s.zarr", workers=0)}
        # small cases (P4 to t = 1: 10 steps), where batching matters: the loop against one worker
        n_small = 12 if args.quick else 300
        small = _study(d, n_small, 1.0)
        r["small_serial_loop"] = serial_loop(n_small, 1.0)
        r["small_sweep_1"] = on_cluster(1, small, warm, d / "small.zarr")
        r["small_overhead"] = 1.0 - r["small_sweep_1"]["rate"] / r["small_serial_loop"]["rate"]
        r["sweep_1"] = on_cluster(1, study, warm, d / "c1.zarr")
        r["sweep_2"] = on_cluster(2, study, warm, d / "c2.zarr")
        r["parallel_efficiency_2"] = r["sweep_2"]["rate"] / (2 * r["sweep_1"]["rate"])
        r["p3_10_elements"] = p3_steps(args.quick)
        r["load_average_end"] = os.getloadavg()
    print(f"P4 cases ({r['model']}), {n} per row; load average {r['load_average'][0]:.1f} at the start, "
          f"{r['load_average_end'][0]:.1f} at the end on {r['cpu_count']} cores\n")
    print("| how | cases/s | ms per case | tasks | time in cases |\n|---|---|---|---|---|")
    for key, label in (("serial_loop", "serial loop (load_model + run)"), ("sweep_serial", "gebeam sweep --workers 0"),
                       ("sweep_1", "gebeam sweep, 1 worker"), ("sweep_2", "gebeam sweep, 2 workers")):
        x = r[key]
        busy = f"{100 * x['busy']:.0f}%" if "busy" in x else "-"
        print(f"| {label} | {x['rate']:.1f} | {x['per_case_ms']:.1f} | {x.get('tasks', '-')} | {busy} |")
    print(f"\nserial loop: {r['serial_loop']['cpu_per_case_ms']:.1f} ms of CPU time per case (this process)")
    sm = r["small_sweep_1"]
    print(f"small cases (P4 to t = 1, {n_small} of them): serial loop {r['small_serial_loop']['per_case_ms']:.1f} ms a "
          f"case, 1 worker {sm['per_case_ms']:.1f} ms a case in {sm['tasks']} tasks: the sweep's overhead "
          f"{100 * r['small_overhead']:.1f}%; the worker spent {100 * sm['busy']:.0f}% of the sweep's time in cases")
    print(f"parallel efficiency at 2 workers: {100 * r['parallel_efficiency_2']:.0f}%; cluster start-up "
          f"{r['sweep_2']['startup']:.1f} s, warm-up {r['sweep_2']['warmup']:.1f} s (not in the rates)")
    for k, v in r["p3_10_elements"].items():
        print(f"P3, 10 elements, {k}: {v['per_step_ms']:.3f} ms per step ({v['iterations_per_step']:.2f} Newton "
              "iterations per step)")
    Path(args.json).write_text(json.dumps(r, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
