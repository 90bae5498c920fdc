"""benchmarks/stability.py runs at tiny sizes and reports what it measures (no time is asserted)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_stability_benchmark_runs(tmp_path):
    out = tmp_path / "stability.json"
    p = subprocess.run([sys.executable, "-m", "benchmarks.stability", "--quick", "--json", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    r = json.loads(out.read_text())
    (row,) = r["path"]
    assert row["path_steps"] >= 1 and abs(row["final_load_factor"] - 1.0) < 1e-12 and row["ratio_per_step"] > 0
    assert len(r["buckling"]["factors"]) == 10 and r["buckling"]["ratio_to_10_iterations"] > 0
