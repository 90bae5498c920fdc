"""Resources checked before they are spent (issue 21, part 4): the memory estimate of
gebeam.resources against measured peaks, huge meshes refused before their mesh is built (exit 2,
the estimate and the limit in the message), the address-space limit honoured, and the cost of
``gebeam snapshots --every`` bounded by the stored steps."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import tracemalloc

import numpy as np
import pytest

import gebeam as gb
from gebeam.cli import main
from gebeam.plot import _steps_every
from gebeam.resources import ResourceError, estimate

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1, EI2=1, GJ=1, rhoA=1, rhoI=1)

MODEL = """schema_version = 1
[sections.s]
EA = 1e4
GA1 = 1e4
GA2 = 1e4
EI1 = 1.0
EI2 = 1.0
GJ = 1.0
rhoA = 1.0
rhoI = 1.0
[[beams]]
name = "b"
type = "line"
start = [0.0, 0.0, 0.0]
end = [1.0, 0.0, 0.0]
n_elements = {n}
order = {p}
section = "s"
[[supports]]
nodes = "b.start"
dofs = "all"
"""


def _cantilever(n, p):
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=n, order=p, section=SEC)],
                    supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, 1e-3, 0))])


@pytest.mark.parametrize("p", [1, 2])
def test_the_estimate_is_the_measured_peak(p):
    # tracemalloc counts NumPy's allocations; the estimate is calibrated on 20,000 elements
    # (2 % there); at 5,000 measured within 1.1 % (order 1) and 0.8 % (order 2); bound 15 %, for
    # the allocations of NumPy and SciPy versions that differ from the measured ones
    m = _cantilever(5000, p)
    gb.solve_dynamic(m, t_end=0.002, dt=0.001)  # compile first
    tracemalloc.start()
    gb.solve_dynamic(m, t_end=0.002, dt=0.001)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    est = estimate(m, stored_steps=3)["total"]
    assert abs(est / peak - 1.0) < 0.15, (est, peak)


def test_ten_million_elements_are_refused_before_the_mesh_is_built(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    path.write_text(MODEL.format(n=10_000_000, p=1))
    tracemalloc.start()
    code = main(["run", str(path), "-o", str(tmp_path / "huge.h5")])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "10,000,000 elements" in err and "GiB of memory" in err and "it may have" in err
    assert peak < 50 * 2**20  # nothing of the 42 GiB was allocated (the mesh alone is 11 GiB)
    assert not (tmp_path / "huge.h5").exists()


def test_the_address_space_limit_is_honoured(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(MODEL.format(n=1_000_000, p=1))  # about 4.2 GiB
    code = textwrap.dedent("""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, 3 * 2**30))
        from gebeam.cli import main
        sys.exit(main(sys.argv[1:]))
    """)
    proc = subprocess.run([sys.executable, "-c", code, "run", str(path), "-o", str(tmp_path / "b.h5")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "RLIMIT_AS = 3 GiB" in proc.stderr and "MemoryError" not in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_history_kept_in_memory_is_counted(monkeypatch):
    monkeypatch.setenv("GEBEAM_MEMORY_LIMIT", str(2**30))
    m = _cantilever(100, 2)  # 201 nodes: 64 kB per stored step
    with pytest.raises(ResourceError, match="stored steps in memory") as err:
        gb.solve_dynamic(m, t_end=1e3, dt=1e-4)  # 1e7 steps, all stored: 640 GB
    assert "output.every" in str(err.value) and "GEBEAM_MEMORY_LIMIT" in str(err.value)
    gb.solve_dynamic(m, t_end=2e-4, dt=1e-4)  # a short run is not refused


def _steps_every_by_targets(t, every):  # the definition: the stored step nearest each time
    targets = np.arange(t[0], t[-1] + 1e-9 * max(1.0, abs(t[-1])), every)
    return np.unique([int(np.argmin(np.abs(t - s))) for s in targets])


class _Times:
    def __init__(self, t):
        self.t = t


def test_snapshot_steps_are_the_nearest_stored_steps():
    rng = np.random.default_rng(0)
    for trial in range(200):
        n = int(rng.integers(2, 60))
        t = np.sort(rng.uniform(0, 10, n)) if trial % 2 else np.linspace(0, 10, n)
        every = float(rng.choice([0.01, 0.05, 0.1, 0.37, 1.0, 3.0]))  # more and fewer times than steps
        assert np.array_equal(_steps_every(_Times(t), every), _steps_every_by_targets(t, every))


def test_snapshot_cost_is_bounded_by_the_stored_steps():
    t = np.linspace(0.0, 300.0, 30001)
    tracemalloc.start()
    idx = _steps_every(_Times(t), 1e-9)  # 3e11 times asked for (2.4 TB as an array of them)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert np.array_equal(idx, np.arange(t.size)) and peak < 10 * t.nbytes
