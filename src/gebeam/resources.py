"""Memory a run needs, estimated before it is spent, and the memory it may have.

:func:`estimate` counts from the model alone (no mesh is built): the mesh and the solver's
working arrays, the block-band tangent and the stored results kept in memory.  The constants are
measured (``tracemalloc`` peaks of :func:`gebeam.solve_dynamic` on a 20,000-element cantilever of
order 1 and 2, ``python -m gebeam.resources``): peak = 864 B per node of tangent (the block band,
3 blocks of 6 x 6 per node row), 3300 B per node of mesh, states, residual and Newton work, and
per stored step 176 B per node plus 144 B per Gauss point (x, q, v, a, omega, alpha; strains and
stress resultants), within 2 % of the measured 5175 and 10167 B per element.  :func:`limit` is
what the process may still allocate: the smaller of the machine's available memory
(``MemAvailable``) and the address-space limit (``RLIMIT_AS``) less what the process maps.
:func:`check` refuses, with both figures, a run whose estimate exceeds it.

>>> import gebeam as gb
>>> sec = gb.Section(EA=1, GA1=1, GA2=1, EI1=1, EI2=1, GJ=1, rhoA=1, rhoI=1)
>>> m = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=10**7, section=sec)])
>>> round(estimate(m, stored_steps=1)["total"] / 2**30, 1)  # GiB
41.8
"""

from __future__ import annotations

import math
import os
import resource
import time

__all__ = ["ResourceError", "estimate", "limit", "check", "n_elements"]

TANGENT_PER_NODE = 3 * 36 * 8  # the block band: 3 blocks of 6 x 6 per node row (measured band)
WORK_PER_NODE = 3300  # mesh, states, residual, Newton work (measured, see the module docstring)
ROW_PER_NODE = 22 * 8  # x, v, a, omega, alpha (3 each), q (4), strain energy etc. shared
ROW_PER_GAUSS = 18 * 8  # strain, stress, spatial stress (6 each)
GAUSS_POINTS = {1: 1, 2: 2, 3: 3}  # reduced integration: order p, p Gauss points


class ResourceError(MemoryError):
    """A run that would need more memory than the process may have (found before building it)."""


def _beam_sizes(model):
    """(elements, order) per beam, from the beam definitions alone."""
    out = []
    for b in model.beams:
        ne = getattr(b, "n_elements", 1)
        try:
            n = int(sum(int(x) for x in ne)) if hasattr(ne, "__iter__") else int(ne)
        except (TypeError, ValueError):
            n = 1
        out.append((n, int(getattr(b, "order", 1))))
    return out


def n_elements(model) -> int:
    """The number of elements the model's mesh will have."""
    return sum(n for n, _ in _beam_sizes(model))


def estimate(model, stored_steps: int = 1) -> dict:
    """Bytes the run needs at its peak: ``mesh`` (mesh, states and solver work), ``tangent``,
    ``results`` (``stored_steps`` stored steps held in memory) and their ``total``."""
    nodes = gauss = 0
    for n, p in _beam_sizes(model):
        nodes += n * p + 1
        gauss += n * GAUSS_POINTS.get(p, p)
    mesh = WORK_PER_NODE * nodes
    tangent = TANGENT_PER_NODE * nodes
    results = max(int(stored_steps), 1) * (ROW_PER_NODE * nodes + ROW_PER_GAUSS * gauss)
    return {"mesh": mesh, "tangent": tangent, "results": results, "total": mesh + tangent + results,
            "nodes": nodes, "elements": n_elements(model)}


_MEMINFO = [-math.inf, None]  # (monotonic time of the last reading, MemAvailable then)


def _meminfo_available(max_age: float = 1.0):
    """The machine's available memory (``MemAvailable``), read at most once every ``max_age``
    seconds: a parameter study checks a model per case (reading /proc/meminfo was 50 us of a
    1.5 ms case), and the available memory of a second ago is as good an estimate of the next."""
    now = time.monotonic()
    if now - _MEMINFO[0] >= max_age:
        _MEMINFO[:] = now, _read_meminfo()
    return _MEMINFO[1]


def _read_meminfo():
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _mapped():
    """Bytes of address space the process maps now (VmSize)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def limit() -> tuple[float, str]:
    """(bytes the process may still allocate, how that was found)."""
    parts = []
    avail = _meminfo_available()
    best = math.inf
    if avail is not None:
        best = avail
        parts.append(f"{_gib(avail)} available on the machine")
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft != resource.RLIM_INFINITY:
        left = max(soft - _mapped(), 0)
        parts.append(f"{_gib(left)} left under the address-space limit RLIMIT_AS = {_gib(soft)}")
        best = min(best, left)
    override = os.environ.get("GEBEAM_MEMORY_LIMIT")  # bytes, for tests and batch systems
    if override:
        try:
            v = float(override)
            parts.append(f"{_gib(v)} by GEBEAM_MEMORY_LIMIT")
            best = min(best, v)
        except ValueError:
            pass
    return best, "; ".join(parts) or "no limit known"


def _gib(b) -> str:
    return f"{b / 2**30:.3g} GiB" if b >= 2**28 else f"{b / 2**20:.3g} MiB"


def check(model, stored_steps: int = 1, what: str = "the run"):
    """Raise :class:`ResourceError` if the estimate exceeds :func:`limit`; return the estimate."""
    est = estimate(model, stored_steps)
    cap, how = limit()
    if est["total"] > cap:
        raise ResourceError(
            f"{what} needs about {_gib(est['total'])} of memory ({est['elements']:,} elements, "
            f"{est['nodes']:,} nodes: mesh and solver work {_gib(est['mesh'])}, tangent {_gib(est['tangent'])}, "
            f"{stored_steps:,} stored step{'s' if stored_steps != 1 else ''} in memory {_gib(est['results'])}), "
            f"more than the "
            f"{_gib(cap)} it may have ({how}); use fewer elements"
            + (" or store fewer steps (output.every)" if stored_steps > 1 else ""))
    return est


if __name__ == "__main__":  # the measurement behind the constants
    import tracemalloc

    import gebeam as gb

    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1, EI2=1, GJ=1, rhoA=1, rhoI=1)
    N = 20000
    for order in (1, 2):
        m = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=N, order=order, section=sec)],
                     supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, 1e-3, 0))])
        gb.solve_dynamic(m, t_end=0.002, dt=0.001)  # compile first
        tracemalloc.start()
        gb.solve_dynamic(m, t_end=0.002, dt=0.001)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"order {order}: measured peak {peak / N:.0f} B per element, estimated "
              f"{estimate(m, stored_steps=3)['total'] / N:.0f}")
