"""Load time of model files: ``python -m benchmarks.model_file_load``.

Times :func:`gebeam.io.model_file.load_model` on every shipped example (warm: best of ``--repeat``
loads in this process, after a first one) and the import of the module in a fresh process (cold,
best of 5), so a change of the schema machinery shows what it costs a ``gebeam run``.  Not a
timed test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time


def warm_loads(repeat: int) -> dict[str, float]:
    from gebeam.examples import MODEL_DIR
    from gebeam.io.model_file import load_model

    out = {}
    for path in sorted(MODEL_DIR.glob("*.toml")):
        load_model(path)
        best = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            load_model(path)
            best = min(best, time.perf_counter() - t0)
        out[path.stem] = best
    return out


def cold_import(module: str, after: str = "") -> float:
    """Seconds to import ``module`` in a fresh process (``after``: imported first, not counted)."""
    code = (f"import time; {after + '; ' if after else ''}t0 = time.perf_counter(); import {module}; "
            "print(time.perf_counter() - t0)")
    return min(float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout) for _ in range(5))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
    loads = warm_loads(args.repeat)
    print(f"| model file | load (ms, warm, best of {args.repeat}) |")
    print("|---|---|")
    for stem, s in loads.items():
        print(f"| {stem} | {1e3 * s:.2f} |")
    print()
    for module in ("gebeam", "gebeam.io.model_file"):
        print(f"import {module} in a fresh process (cold, best of 5): {1e3 * cold_import(module):.0f} ms")
    # what reading a model file adds to a process that has gebeam's solver (as gebeam run has): the
    # import of the module (and its libraries) and a first load; CPU time too (the machine may be shared)
    first = ("import time; import gebeam, gebeam.solver, gebeam.mesh, scipy.spatial; from gebeam.examples "
             "import MODEL_DIR; t0, c0 = time.perf_counter(), time.process_time(); "
             "from gebeam.io.model_file import load_model; load_model(MODEL_DIR / 'p2_robot_arm.toml'); "
             "print(time.perf_counter() - t0, time.process_time() - c0)")
    runs = [tuple(map(float, subprocess.run([sys.executable, "-c", first], capture_output=True, text=True,
                                            check=True).stdout.split())) for _ in range(9)]
    wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
    print(f"import gebeam.io.model_file and a first load, after gebeam's solver (cold, best of 9): "
          f"{1e3 * wall:.0f} ms wall, {1e3 * cpu:.0f} ms CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
