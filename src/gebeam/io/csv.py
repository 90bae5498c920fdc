"""CSV export of a node set's histories, for spreadsheets and other codes.

One row per stored step: ``t`` then one column per quantity (and per node for a set of several
nodes: ``ux[12]`` is ux at node 12).  Quantities are those of
:meth:`gebeam.results.Result.history`; numbers are written with 17 significant digits (exact).

>>> import gebeam as gb, tempfile, os
>>> from gebeam.io.csv import export_csv
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
>>> res = gb.solve_dynamic(model, t_end=0.2, dt=0.1)
>>> path = export_csv(res, "b.end", os.path.join(tempfile.mkdtemp(), "tip.csv"), ["ux", "uy"])
>>> open(path).readline().strip()
't,ux,uy'
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from ..results import QUANTITIES

__all__ = ["export_csv", "DEFAULT_QUANTITIES"]

DEFAULT_QUANTITIES = ("x", "y", "z", "ux", "uy", "uz", "vx", "vy", "vz", "ax", "ay", "az",
                      "wx", "wy", "wz", "rx", "ry", "rz")


def export_csv(result, node, path, quantities=None, overwrite: bool = False) -> Path:
    """Write the histories of ``quantities`` (default: positions, displacements, velocities,
    accelerations, angular velocities and rotation vectors) at the node set ``node`` to ``path``;
    returns the path.  Raises :class:`FileExistsError` if ``path`` exists and ``overwrite`` is
    false, :class:`KeyError` for an unknown node set or quantity.  Written under a temporary name
    and renamed, so a failed export leaves no half file."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists (use overwrite to replace it)")
    quantities = list(DEFAULT_QUANTITIES if quantities is None else quantities)
    for q in quantities:
        if q not in QUANTITIES:
            raise KeyError(f"unknown quantity {q!r}; choose from {', '.join(QUANTITIES)}")
    nodes = result.nodes(node)
    header, columns = ["t"], [np.asarray(result.t)]
    for q in quantities:
        h = np.asarray(result.history(node, q))
        if nodes.size == 1:
            header.append(q)
            columns.append(h)
        else:
            header += [f"{q}[{int(n)}]" for n in nodes]
            columns += list(h.T)
    table = np.column_stack(columns)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows([[repr(float(v)) for v in row] for row in table])
    os.replace(tmp, path)
    return path
