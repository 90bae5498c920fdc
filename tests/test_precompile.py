"""``gebeam compile --jit`` fills numba's cache with every kernel (for runs with GEBEAM_JIT=1, or
without the ahead-of-time build): afterwards the built-in examples, run with the JIT in a fresh
process on the same cache, load every kernel they call and compile none (numba's own counts of
cache hits and misses per kernel, not timings)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

_RUN_EXAMPLES = """
import json, numba
from gebeam.examples import EXAMPLES, load_case
from gebeam import analysis, blockband, kernels, kernels_damping, kernels_em, kernels_frame, kernels_step, so3
for ex in EXAMPLES.values():
    for case in ex.cases:
        model, a = load_case(case, ["analysis.t_end=0.2"])
        analysis.run(model, a)
hits, misses = 0, []
for mod in (kernels, kernels_em, kernels_damping, kernels_frame, kernels_step, blockband, so3):
    for name, f in vars(mod).items():
        if isinstance(f, numba.core.registry.CPUDispatcher):
            hits += sum(f.stats.cache_hits.values())
            misses += [f"{mod.__name__}.{name}"] if f.stats.cache_misses else []
print(json.dumps({"hits": hits, "misses": misses}))
"""


def test_compile_fills_the_cache_for_every_example(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"), GEBEAM_JIT="1")
    done = subprocess.run([sys.executable, "-m", "gebeam", "compile", "--jit"], env=env, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert "compiled into numba's cache" in done.stdout
    run = subprocess.run([sys.executable, "-c", _RUN_EXAMPLES], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    counts = json.loads(run.stdout.strip().splitlines()[-1])
    assert counts["misses"] == []
    assert counts["hits"] >= 8  # the kernels of a Newmark run: element sweep, block LU, updates, ...
    # with GEBEAM_JIT=1 the plain command fills (here: loads) the same cache and builds nothing
    again = subprocess.run([sys.executable, "-m", "gebeam", "compile"], env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert "compiled into numba's cache" in again.stdout and "building" not in again.stdout
