"""gebeam's benchmark suite: ``python -m benchmarks [scaling|solvers|examples|memory|accuracy|export|all]``.

Prints markdown tables and writes every number to a JSON file (``--json``, default
``benchmarks/results.json``).  Peers (Exudyn, PyElastica) run in the same process when the ``bench``
extra is installed (``pip install -e ".[bench]"``), so the ratios are measured side by side;
``--no-peers`` skips them.  ``--quick`` runs tiny sizes only (CI's smoke run: it checks that the
suite runs, not how fast).  Not timed tests: nothing here asserts a time.

  scaling   P3 cantilever (dead load, Newmark h = 0.01) in 3D: time per step and per element and
            Newton iteration against the number of elements, orders 1 and 2; Exudyn alongside
  solvers   the linear solve of the tangent: gebeam's (condensation, block band LU) against LAPACK's gbsv and SuperLU
  examples  wall time of every built-in example, warm (in-process, best of 3 after a first run) and cold (a fresh
            process with an empty numba cache: imports included, and with GEBEAM_JIT=1 the JIT compilation)
  memory    peak memory of a 100,000-step run of a 1,000-element beam (P3, generalised-alpha)
            storing every 10th step to an HDF5 file, as ``gebeam run`` does (a child process, its
            peak resident set size)
  accuracy  P3 dead load to t = 10, tip deflection within 0.01 of a converged reference: the
            fastest gebeam run against PyElastica's fastest run of equal accuracy
  export    ParaView export of 1,000 stored steps of a 10,000-element P3 run against the run that
            made them (measured in the same process, written to HDF5 as ``gebeam run`` does):
            XDMF (all steps), binary .vtu and ASCII .vtu (the first steps, per step)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # run from a checkout: `python -m benchmarks`

from benchmarks import cases  # noqa: E402


def _peers(enabled: bool):
    if not enabled:
        return None
    try:
        from benchmarks import peers
    except ImportError:
        return None
    return peers if any(peers.available().values()) else None


def _has(peers, name):
    return peers is not None and bool(peers.available().get(name))


def _fmt(x, unit=""):
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    if x >= 100:
        return f"{x:.0f}{unit}"
    if x >= 10:
        return f"{x:.1f}{unit}"
    return f"{x:.3g}{unit}"


def _steps_for(n, quick):
    if quick:
        return 5
    return 100 if n <= 1000 else (20 if n <= 10000 else 5)


# ------------------------------------------------------------------------------------------ scaling
def _best(reps: int, run, *args, **kwargs) -> dict:
    """The fastest of ``reps`` runs of ``run(*args, **kwargs)`` (by wall time of the time stepping):
    the machine's noise only ever adds time."""
    return min((run(*args, **kwargs) for _ in range(reps)), key=lambda r: r["wall"])


def scaling(quick: bool, peers) -> list[dict]:
    sizes = [10, 40] if quick else [10, 100, 1000, 10000, 100000]
    cases.gebeam_p3(4, 2, n_steps=2)  # compile (or load) the kernels first
    rows = []
    print("\n## P3 cantilever, dead load, 3D, Newmark h = 0.01: time per step\n")
    print("us/(elem iter): the time stepping's whole time, and the part in assembly and solves, per element and "
          "Newton iteration\n")
    print("| elements | steps | gebeam p=1 ms/step | us/(elem iter) | assembly + solve | gebeam p=2 ms/step "
          "| us/(elem iter) | assembly + solve | Exudyn ms/step | Exudyn / gebeam p=1 | Exudyn / gebeam p=2 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in sizes:
        steps = _steps_for(n, quick)
        row = {"n_elements": n, "n_steps": steps}
        # the best of 3 (timeit's rule), peers the same; of 2 at 100,000 elements (a run there is
        # 5 steps, and this machine's speed drifts by tens of per cent over minutes)
        reps = 1 if quick else 2 if n > 10000 else 3
        for order in (1, 2):
            r = _best(reps, cases.gebeam_p3, n, order, n_steps=steps)
            row[f"gebeam_p{order}"] = {k: r[k] for k in ("wall", "setup", "per_step", "newton_iterations",
                                                          "per_element_iteration",
                                                          "assembly_solve_per_element_iteration", "timings",
                                                          "n_steps")}
        ex = None
        if _has(peers, "exudyn") and n <= (40 if quick else 10000):
            try:
                ex = _best(reps, peers.exudyn_p3, n, dt=0.01, n_steps=steps)
                row["exudyn"] = {k: ex[k] for k in ("wall", "per_step") if k in ex}
                for k in ("setup", "newton_iterations"):
                    if k in ex:
                        row["exudyn"][k] = ex[k]
            except Exception as exc:  # a peer's failure is reported, not fatal
                row["exudyn"] = {"error": f"{type(exc).__name__}: {exc}"}
        g1, g2 = row["gebeam_p1"], row["gebeam_p2"]
        e_ms = row.get("exudyn", {}).get("per_step")
        print(f"| {n} | {steps} | {_fmt(g1['per_step'] * 1e3)} | {_fmt(g1['per_element_iteration'] * 1e6)} | "
              f"{_fmt(g1['assembly_solve_per_element_iteration'] * 1e6)} | "
              f"{_fmt(g2['per_step'] * 1e3)} | {_fmt(g2['per_element_iteration'] * 1e6)} | "
              f"{_fmt(g2['assembly_solve_per_element_iteration'] * 1e6)} | "
              f"{_fmt(e_ms * 1e3) if e_ms else '-'} | "
              f"{_fmt(e_ms / g1['per_step']) if e_ms else '-'} | {_fmt(e_ms / g2['per_step']) if e_ms else '-'} |",
              flush=True)
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------------------ solvers
def _timed(f, reps: int, n: int) -> float:
    """Microseconds per element of one call of ``f`` (after a first, untimed call)."""
    f()
    t0 = time.perf_counter()
    for _ in range(reps):
        f()
    return (time.perf_counter() - t0) / reps / n * 1e6


def _solve_times(n: int, order: int, rng) -> dict:
    from scipy.linalg import lapack
    from scipy.sparse.linalg import splu

    from gebeam import blockband
    from gebeam.system import System

    system = System(cases.p3_model(n, order).discretize())
    state = system.initial_state()
    dx = np.zeros((system.n_nodes, 6))
    dx[:, 1] = 0.01 * rng.standard_normal(system.n_nodes)
    dx[:, 5] = 0.01 * rng.standard_normal(system.n_nodes)
    system.update(state, dx)
    D = np.tile(np.eye(3), (system.n_nodes, 1, 1))
    system.begin()
    system.internal_inertia(state, D, 1e4, 2e2)
    system.finish()
    A = system.tangent_matrix().tocsc()  # the whole tangent, node order
    A.eliminate_zeros()
    r = system.residual_by_node().reshape(-1)
    saved = [system.K.copy()] + [b.copy() for c in system.couplings for b in c]

    def restore():  # the solve consumes the assembled tangent
        system.K[:] = saved[0]
        for dst, src in zip([b for c in system.couplings for b in c], saved[1:]):
            dst[:] = src

    reps = max(1, min(20, 20000 // n))
    t_band = _timed(lambda: (restore(), system.solve()), reps, n)
    t_copy = _timed(restore, reps, n)
    # the two band factorisations alone, on the same matrix: the end nodes' system as the block LU
    # gets it (after the condensation; the block LU leaves it as it is) and in LAPACK's storage
    restore()
    system.solve()
    bw, nn = system.block_bandwidth, system.n_band // 6
    b = rng.standard_normal(system.n_band)
    t_blu = _timed(lambda: blockband.solve(system.K, bw, b, system._W, system._piv, system._band_x), reps, n)
    ab, kl, ku = blockband.to_lapack(system.K, bw, nn)
    t_abcopy = _timed(lambda: ab.copy(order="F"), reps, n)
    t_gbsv = _timed(lambda: lapack.dgbsv(kl, ku, ab.copy(order="F"), b[:, None], overwrite_ab=True), reps, n)
    t_nat = _timed(lambda: splu(A, permc_spec="NATURAL").solve(-r), reps, n)
    t_col = _timed(lambda: splu(A, permc_spec="COLAMD").solve(-r), reps, n)
    return {"n_elements": n, "order": order, "banded": t_band - t_copy, "block_lu": t_blu,
            "gbsv": t_gbsv - t_abcopy, "pivoted_solves": system.pivoted_solves, "superlu_natural": t_nat,
            "superlu_colamd": t_col}


def solvers(quick: bool) -> list[dict]:
    """The linear solve of one Newton iteration on the P3 tangent (dynamic, deformed state):
    gebeam's (the interior nodes of quadratic elements condensed element by element, then the
    block band LU of :mod:`gebeam.blockband`); the block band LU and LAPACK's pivoted band LU gbsv
    alone on the same end-node system; and SuperLU (scipy.sparse.linalg.splu) with the natural and the COLAMD column
    orderings on the whole tangent."""
    sizes = [10, 40] if quick else [10, 100, 1000, 10000, 100000]
    rows = []
    print("\n## Linear solve of the tangent: banded LU against sparse LU (us per element)\n")
    print("| elements | order | gebeam solve (condensed + block band LU) | block band LU alone "
          "| LAPACK gbsv alone | SuperLU natural | SuperLU COLAMD |")
    print("|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    for order in (1, 2):
        for n in sizes:
            row = _solve_times(n, order, rng)
            rows.append(row)
            print(f"| {n} | {order} | {row['banded']:.2f} | {row['block_lu']:.2f} | {row['gbsv']:.2f} | "
                  f"{row['superlu_natural']:.2f} | "
                  f"{row['superlu_colamd']:.2f} |", flush=True)
    return rows


# ------------------------------------------------------------------------------------------ examples
_COLD = """
import json, sys, time
t0 = time.perf_counter()
from gebeam.examples import EXAMPLES, load_case
from gebeam import analysis
out = {}
for case in EXAMPLES[sys.argv[1]].cases:
    model, a = load_case(case, sys.argv[2:])
    analysis.run(model, a)
out["in_process"] = time.perf_counter() - t0
print(json.dumps(out))
"""


def examples(quick: bool) -> list[dict]:
    from gebeam import analysis
    from gebeam.examples import EXAMPLES, load_case

    names = ["p4_flying_beam"] if quick else list(EXAMPLES)
    overrides = ["analysis.t_end=0.5"] if quick else []
    rows = []
    print("\n## Built-in examples: wall time of the analysis (all cases of the example)\n")
    from gebeam.compiled import AOT_STATUS

    print(f"cold: a fresh process with an empty numba cache, as installed (the ahead-of-time kernels: "
          f"{AOT_STATUS}); JIT cold: the same with GEBEAM_JIT=1 (numba compiles every kernel the run "
          f"needs); JIT cached: a fresh process again, which loads the kernels the JIT cold one compiled\n")
    print("| example | steps | warm s | cold s | cold - warm s | JIT cold s | JIT cold - warm s | "
          "JIT cached - warm s |")
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        ex = EXAMPLES[name]
        runs = [load_case(c, overrides) for c in ex.cases]
        for m, a in runs:  # first run: compiled kernels loaded, caches warmed
            analysis.run(m, a)
        warm = np.inf
        for _ in range(1 if quick else 3):  # the best of 3, as in the scaling table
            t0 = time.perf_counter()
            steps = 0
            for m, a in runs:
                r = analysis.run(m, a)
                steps += int(r.data["newton_iterations"].size)
            warm = min(warm, time.perf_counter() - t0)
        times, inside = {}, {}
        with tempfile.TemporaryDirectory() as cache:
            # an empty numba cache: as installed nothing is compiled; with GEBEAM_JIT=1 the JIT compiles
            # every kernel the run needs into it, and the next process loads them
            for mode, extra in (("cold", {}), ("jit_cold", {"GEBEAM_JIT": "1"}), ("jit_cached", {"GEBEAM_JIT": "1"})):
                if quick and mode != "cold":
                    continue
                env = dict(os.environ, **extra)
                if not quick:
                    env["NUMBA_CACHE_DIR"] = cache
                t0 = time.perf_counter()
                p = subprocess.run([sys.executable, "-c", _COLD, name, *overrides], env=env, capture_output=True,
                                   text=True, check=True)
                times[mode] = time.perf_counter() - t0
                inside[mode] = json.loads(p.stdout.strip().splitlines()[-1])["in_process"]
        nan = float("nan")
        cold, jit_cold, jit_cached = times["cold"], times.get("jit_cold", nan), times.get("jit_cached", nan)
        rows.append({"example": name, "steps": steps, "warm": warm, "cold": cold, "jit_cold": jit_cold,
                     "jit_cached": jit_cached, "in_process": inside, "aot": AOT_STATUS,
                     "empty_cache": not quick})
        print(f"| {name} | {steps} | {warm:.2f} | {cold:.2f} | {cold - warm:.2f} | {jit_cold:.1f} | "
              f"{jit_cold - warm:.1f} | {jit_cached - warm:.2f} |", flush=True)
    return rows


# ------------------------------------------------------------------------------------------ memory
_MEMORY = """
import json, resource, sys, time
from benchmarks import cases
from gebeam import analysis
from gebeam.io.hdf5 import ResultsWriter, load_results
n, steps, every, path = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
model = cases.p3_model(n, 1)
# generalised-alpha: on this 1000-element stiff bar the trapezoidal rule's unresolved modes ring and
# Newmark's Newton iterations grow (docs/integrators.md); memory does not depend on the integrator
a = analysis.Analysis(t_end=0.01 * steps, dt=0.01, output_every=every, integrator="generalized_alpha")
writer = ResultsWriter(path, model_text="", meta={})
t0 = time.perf_counter()
analysis.run(model, a, observer=writer, keep_history=False)
writer.close("completed")
wall = time.perf_counter() - t0
with load_results(path) as r:
    stored = r.n_steps
print(json.dumps({"wall": wall, "stored_steps": stored,
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def memory(quick: bool) -> dict:
    n, steps, every = (100, 1000, 10) if quick else (1000, 100000, 10)
    print(f"\n## Peak memory: {steps} steps of a {n}-element beam (order 1), every {every}th step stored\n")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "memory.h5")
        p = subprocess.run([sys.executable, "-c", _MEMORY, str(n), str(steps), str(every), path],
                           cwd=str(HERE.parent), capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"the memory run failed:\n{p.stderr[-3000:]}")
        out = json.loads(p.stdout.strip().splitlines()[-1])
        out["file_mib"] = os.path.getsize(path) / 2**20
    out.update(n_elements=n, n_steps=steps, output_every=every)
    print(f"peak resident memory {out['peak_rss_mib']:.0f} MiB; results file {out['file_mib']:.0f} MiB, "
          f"{out['stored_steps']} stored steps; wall time {out['wall']:.0f} s", flush=True)
    return out


# ------------------------------------------------------------------------------------------ accuracy
def accuracy(quick: bool, peers) -> dict:
    t_end = 1.0 if quick else 10.0
    print(f"\n## P3 dead load to t = {t_end:g}: tip deflection within 0.01 of a converged reference\n")
    ref_t, ref_uy, ref_err = cases.p3_reference(t_end)
    print(f"reference: 40 quadratic elements, Richardson of h = 0.0025 and 0.00125 (the h = 0.00125 run "
          f"differs from it by {ref_err:.1e})")
    g = cases.gebeam_fastest_equal_accuracy(ref_t, ref_uy, t_end=t_end)
    reps = 1 if quick else 3  # each code's chosen run, timed as the best of 3 (as table 1)
    g["wall"] = min([g["wall"]] + [cases.gebeam_p3(g["n_elements"], g["order"], dt=g["dt"], t_end=t_end)["wall"]
                                   for _ in range(reps - 1)])
    out = {"t_end": t_end, "reference_fine_step_difference": ref_err,
           "gebeam": {k: g[k] for k in ("n_elements", "order", "dt", "wall", "error", "tried")}}
    print(f"gebeam: {g['n_elements']} elements of order {g['order']}, h = {g['dt']}: {g['wall']:.3f} s, "
          f"error {g['error']:.2e}")
    if _has(peers, "pyelastica"):
        try:
            pe = peers.pyelastica_fastest_equal_accuracy(ref_t, ref_uy, tol=0.01, t_end=t_end)
            if pe.get("met_tol", True) and "n_elements" in pe:
                pe["wall"] = min([pe["wall"]] + [peers.pyelastica_p3(pe["n_elements"], t_end=t_end, dt=pe["dt"])["wall"]
                                                 for _ in range(reps - 1)])
            out["pyelastica"] = {k: pe[k] for k in ("n_elements", "dt", "wall") if k in pe}
            out["pyelastica"]["error"] = cases.tip_error(pe, ref_t, ref_uy)
            out["pyelastica"]["tried"] = pe.get("tried", [])
            out["ratio"] = pe["wall"] / g["wall"]
            print(f"PyElastica: {pe['n_elements']} elements, h = {pe['dt']:.3g}: {pe['wall']:.1f} s, error "
                  f"{out['pyelastica']['error']:.2e}; PyElastica / gebeam = {out['ratio']:.0f}")
        except Exception as exc:
            out["pyelastica"] = {"error": f"{type(exc).__name__}: {exc}"}
            print(f"PyElastica failed: {out['pyelastica']['error']}")
    return out


# ------------------------------------------------------------------------------------------ export
def export(quick: bool) -> dict:
    """The run (``gebeam.run`` with a ``ResultsWriter``, every step stored with its section
    results, as ``gebeam run`` does) and the exports of its results file, timed in one process.
    XDMF exports every step; the .vtu formats cost the same for every step, so they export the
    first ``n_vtu`` steps and are given per step and extrapolated to all of them."""
    import gebeam as gb
    from gebeam.io.hdf5 import ResultsWriter, load_results
    from gebeam.io.vtk import export_vtk
    from gebeam.results import Result

    n, steps, n_vtu = (100, 20, 5) if quick else (10000, 1000, 20)
    print(f"\n## ParaView export: {steps} stored steps of a {n}-element beam (P3, order 1, sections)\n")
    model = cases.p3_model(n)
    gb.run(model, gb.Analysis(t_end=0.02, dt=0.01))  # compile (or load) the kernels first
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.h5"
        writer = ResultsWriter(path, model_text="# benchmark", meta={})
        t0 = time.perf_counter()
        gb.run(model, gb.Analysis(t_end=0.01 * steps, dt=0.01), observer=writer, keep_history=False)
        writer.close("completed")
        run = time.perf_counter() - t0
        out = {"n_elements": n, "n_steps": steps, "run": run, "results_mib": path.stat().st_size / 2**20}
        with load_results(path) as stored:
            assert stored.n_steps == steps + 1
            t0 = time.perf_counter()
            xmf = export_vtk(stored, Path(tmp) / "xdmf")
            out["xdmf"] = time.perf_counter() - t0
            out["xdmf_mib"] = sum(f.stat().st_size for f in xmf.parent.iterdir()) / 2**20
            first = Result(stored.X, stored.Q0, stored.conn, stored.node_sets,
                           {k: stored.data[k][:n_vtu] for k in ("t", "x", "q", "v", "omega", "strain", "stress",
                                                                 "stress_spatial")}, stored.info)
            for fmt in ("vtu", "ascii"):
                t0 = time.perf_counter()
                pvd = export_vtk(first, Path(tmp) / fmt, format=fmt)
                per_step = (time.perf_counter() - t0) / n_vtu
                out[fmt] = per_step * (steps + 1)
                written = sum(f.stat().st_size for f in pvd.parent.glob("*.vtu"))
                out[f"{fmt}_mib"] = written / n_vtu * (steps + 1) / 2**20
    print(f"the run: {run:.1f} s ({run / steps * 1e3:.1f} ms per step), results file {out['results_mib']:.0f} MiB\n")
    print("| format | export (s) | share of the run | written (MiB) |\n|---|---|---|---|")
    for fmt, how in (("xdmf", "all steps"), ("vtu", f"{n_vtu} steps, extrapolated"),
                     ("ascii", f"{n_vtu} steps, extrapolated")):
        out[f"{fmt}_share"] = out[fmt] / run
        print(f"| {fmt} ({how}) | {out[fmt]:.2f} | {100 * out[fmt] / run:.1f}% | {out[f'{fmt}_mib']:.0f} |")
    return out


# ------------------------------------------------------------------------------------------ main
def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n\n")[0])
    parser.add_argument("what", nargs="*", default="all",
                        choices=["scaling", "solvers", "examples", "memory", "accuracy", "export", "all"])
    parser.add_argument("--quick", action="store_true", help="tiny sizes only (smoke run)")
    parser.add_argument("--no-peers", action="store_true", help="do not run Exudyn and PyElastica")
    parser.add_argument("--json", default=str(HERE / "results.json"), help="where to write the numbers")
    args = parser.parse_args(argv)
    what = ["scaling", "solvers", "examples", "memory", "accuracy", "export"] if "all" in args.what else args.what
    peers = _peers(not args.no_peers)
    import gebeam

    report = {"gebeam_version": gebeam.__version__, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
              "machine": {"platform": platform.platform(), "processor": platform.processor(),
                          "cpus": os.cpu_count(), "python": platform.python_version(),
                          "numpy": np.__version__},
              "quick": args.quick,
              "peers": [] if peers is None else [k for k, v in peers.available().items() if v]}
    print(f"gebeam {gebeam.__version__}; peers: {', '.join(report['peers']) or 'none'}")
    for w in what:
        if w == "scaling":
            report["scaling"] = scaling(args.quick, peers)
        elif w == "solvers":
            report["solvers"] = solvers(args.quick)
        elif w == "examples":
            report["examples"] = examples(args.quick)
        elif w == "memory":
            report["memory"] = memory(args.quick)
        elif w == "accuracy":
            report["accuracy"] = accuracy(args.quick, peers)
        elif w == "export":
            report["export"] = export(args.quick)
        Path(args.json).write_text(json.dumps(_jsonable(report), indent=1))  # after each part
    print(f"\nnumbers written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
