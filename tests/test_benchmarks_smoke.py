"""The benchmark suite runs (CI's smoke run at tiny sizes, so that it never rots).

Nothing here asserts a time: speed is measured by ``python -m benchmarks`` (docs/performance.md),
not by tests.  What is asserted is that every part ran and reported what it measures.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_benchmark_suite_runs_and_reports_every_part(tmp_path):
    out = tmp_path / "bench.json"
    p = subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "--no-peers", "--json", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "| elements |" in p.stdout and "peak resident memory" in p.stdout
    r = json.loads(out.read_text())
    assert r["quick"] is True and r["peers"] == []
    for row in r["scaling"]:
        for order in (1, 2):
            g = row[f"gebeam_p{order}"]
            assert g["n_steps"] == row["n_steps"] and g["newton_iterations"] >= g["n_steps"]
            assert math.isfinite(g["per_element_iteration"]) and g["per_element_iteration"] > 0
            # assembly and solves are a part of the time stepping's time
            assert 0 < g["assembly_solve_per_element_iteration"] <= g["per_element_iteration"]
    assert [e["example"] for e in r["examples"]] == ["p4_flying_beam"] and r["examples"][0]["cold"] > 0
    m = r["memory"]
    assert m["stored_steps"] == m["n_steps"] // m["output_every"] + 1  # the initial state and every 10th
    assert 0 < m["peak_rss_mib"] < 4096
    acc = r["accuracy"]["gebeam"]
    assert acc["error"] <= 0.01  # the accuracy the fastest run was chosen for
    ex = r["export"]
    assert ex["n_steps"] == 20 and ex["run"] > 0
    for fmt in ("xdmf", "vtu", "ascii"):
        assert ex[fmt] > 0 and ex[f"{fmt}_share"] == ex[fmt] / ex["run"] and ex[f"{fmt}_mib"] > 0


def test_modal_benchmark_runs(tmp_path):
    out = tmp_path / "modal.json"
    p = subprocess.run([sys.executable, "-m", "benchmarks.modal", "--quick", "--json", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    r = json.loads(out.read_text())
    assert [m["order"] for m in r["modes"]] == [2, 1]
    assert all(m["modal_time"] > 0 and m["newton_iteration_time"] > 0 for m in r["modes"])
    assert r["campbell"]["points"] == 5 and r["campbell"]["wall"] > 0
