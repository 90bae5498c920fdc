"""What a sweep case costs besides its time steps, this code against the code before, and the parallel
efficiency at 2 workers: ``python -m benchmarks.sweep_overhead [--quick]``.

Per-case overhead: the seed's P4 (5 quadratic elements, h = 0.1) through ``gb.sweep(..., workers=0)``
(study, zarr store, batches, each case's model, System, run and outputs) at t_end = 0.1 (1 step) and
t_end = 1.0 (10 steps); with T(k) the wall time per case of k steps, one step costs (T(10) - T(1)) / 9
and the overhead is T(1) minus one step, in wall time and in this process' CPU time (less sensitive
to the machine's other jobs): what the case costs that is not stepping (T per case from the
difference of sweeps of n and n / 3 cases, which removes the sweep's own fixed costs: study, store).  Measured in fresh
processes for this tree and for the code before this work (commit 1300db2, a worktree given by
``--before``), alternated, best of ``--rounds``.

Parallel efficiency: N full P4 cases (t_end = 15, 150 steps) serially in one process (workers=0)
against a LocalCluster of 2 worker processes (started and warmed up before the clock starts):
efficiency = T_serial / (2 T_2).  The machine is shared: the load average is reported.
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


def _run_child(src: Path, n: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "benchmarks.sweep_overhead", "--child", str(n)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=1800)
    if p.returncode:
        raise RuntimeError(p.stderr[-2000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def efficiency(n: int) -> dict:
    """N full P4 cases serially in this process against a warmed 2-worker LocalCluster."""
    import logging

    from distributed import Client, LocalCluster

    import gebeam as gb

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        warm, s = _study(d, 4, 1.0), _study(d, n, 15.0)
        gb.sweep(warm, d / "w0.zarr", workers=0)
        r = {"cases": n, "load_average_start": os.getloadavg()}
        t0 = time.perf_counter()
        gb.sweep(s, d / "serial.zarr", workers=0)
        r["serial_s"] = time.perf_counter() - t0
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=logging.ERROR, env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}) as c, \
                Client(c) as client:
            gb.sweep(warm, d / "w2.zarr", client=client)
            t0 = time.perf_counter()
            gb.sweep(s, d / "two.zarr", client=client)
            r["two_workers_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        gb.sweep(s, d / "serial2.zarr", workers=0)  # again after: the machine's load moves
        r["serial_after_s"] = time.perf_counter() - t0
        r["load_average_end"] = os.getloadavg()
    serial = min(r["serial_s"], r["serial_after_s"])
    r.update(serial_rate=n / serial, two_workers_rate=n / r["two_workers_s"],
             efficiency=serial / (2 * r["two_workers_s"]))
    return r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sweep_overhead", description=__doc__.split("\n")[0])
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="small sizes (checks that it runs)")
    ap.add_argument("--before", default="/tmp/wt-before", help="a worktree of the code before (commit 1300db2)")
    ap.add_argument("--rounds", type=int, default=2, help="alternated rounds of before / after")
    ap.add_argument("--json", default=str(HERE / "results-sweep-overhead.json"))
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child)))
        return 0
    n = 8 if args.quick else 60
    trees = {"before": Path(args.before) / "src", "after": ROOT / "src"}
    runs = {k: [] for k in trees}
    load0 = os.getloadavg()
    for _ in range(1 if args.quick else args.rounds):
        for k, src in trees.items():
            runs[k].append(_run_child(src, n))
    best = {k: {c: min((r[c] for r in v), key=lambda x: x["overhead_ms"]) for c in ("cpu", "wall")}
            for k, v in runs.items()}
    sys.path.insert(0, str(ROOT / "src"))
    eff = efficiency(8 if args.quick else 40)
    r = {"quick": args.quick, "cpu_count": os.cpu_count(), "load_average_start": load0, "cases": n,
         "overhead": best, "all_rounds": runs, "efficiency": eff}
    Path(args.json).write_text(json.dumps(r, indent=1, default=float))
    print(f"P4 through gb.sweep(workers=0), {n} cases; load average {load0[0]:.1f} at the start\n")
    print("| code | clock | ms per case, 1 step | ms per case, 10 steps | ms per step | overhead ms per case |")
    print("|---|---|---|---|---|---|")
    for k, b in best.items():
        for c, x in b.items():
            print(f"| {k} | {c} | {x['per_case_1_step_ms']:.2f} | {x['per_case_10_steps_ms']:.2f} | "
                  f"{x['per_step_ms']:.2f} | {x['overhead_ms']:.2f} |")
    print(f"\nparallel efficiency, {eff['cases']} P4 cases of 150 steps: serial {eff['serial_rate']:.1f} cases/s, "
          f"2 workers {eff['two_workers_rate']:.1f} cases/s: {100 * eff['efficiency']:.0f}%; load average "
          f"{eff['load_average_start'][0]:.1f} -> {eff['load_average_end'][0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
