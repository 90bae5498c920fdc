"""Load time of model files: ``python -m benchmarks.model_file_load``.

Times :func:`gebeam.io.model_file.load_model` on every shipped example (warm: best of ``--repeat``
loads in this process, after a first one) and the import of the module in a fresh process (cold,
best of 3), so a change of the schema machinery shows what it costs a ``gebeam run``.  Not a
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


def cold_import(module: str) -> float:
    code = f"import time; t0 = time.perf_counter(); import {module}; print(time.perf_counter() - t0)"
    return min(float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout) for _ in range(3))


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
        print(f"import {module} in a fresh process (cold, best of 3): {1e3 * cold_import(module):.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
