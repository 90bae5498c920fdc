"""Interactive 3D viewer in the browser: one self-contained HTML file (needs the ``view`` extra).

:func:`write_view` (``gebeam view RESULTS.h5``) writes a page that works offline: plotly's
JavaScript bundle, taken from the ``plotly`` package, is embedded, and so are the results it
shows.  The page draws the beam's motion in 3D with its section frames (triads: t1 red, t2 green,
t3 blue, t3 the section normal), with a time slider, play and pause, a playback speed, the
colour of the beam by a chosen quantity, and the chosen node's history of that quantity beside
it, with a marker at the time shown.

Why plotly and not three.js: plotly's offline bundle ships inside a well-kept PyPI package (no
vendored copy to keep up to date), and it brings what a results viewer needs beyond drawing
lines: 3D axes with ticks, a colour bar, hover values, camera controls, and the 2D plot of the
history, all in one library.  three.js would draw faster, but every axis, label, colour bar and
plot would be hand-written JavaScript.

Colour quantities: ``speed`` ``|v|``, ``angular_speed`` ``|omega|``, ``displacement`` ``|x - X|``, and with
section results the material resultants ``N1 N2`` (shear forces), ``N3`` (axial force), ``M1
M2`` (bending moments), ``M3`` (torque) and strains ``Gamma1 Gamma2`` (shear), ``Gamma3``
(axial), ``K1 K2`` (curvature change), ``K3`` (twist); section quantities are each element's
Gauss-point mean, averaged at the nodes.

Size: a page holds at most ``max_frames`` stored steps (evenly spaced, the first and last
included) and ``max_nodes`` nodes (evenly spaced along each chain of elements, its ends
included); histories at most ``max_history`` samples.  The page says what it left out.  The
defaults keep a page of any run under about 20 MB.

>>> import gebeam as gb, tempfile, os
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=4, section=sec)],
...                  supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
>>> res = gb.run(model, gb.Analysis(t_end=0.2, dt=0.05))
>>> page = write_view(res, os.path.join(tempfile.mkdtemp(), "view.html"))
>>> page.name, page.stat().st_size > 4_000_000  # plotly's bundle is inside
('view.html', True)
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from pathlib import Path

import numpy as np

from . import so3

__all__ = ["write_view", "view_data", "COLOR_QUANTITIES"]

# name: (label, source, component); source "v", "omega", "u" (norms) or a section array
COLOR_QUANTITIES = {
    "speed": ("speed |v|", "v", None),
    "angular_speed": ("angular speed |omega|", "omega", None),
    "displacement": ("displacement |u|", "u", None),
    "N1": ("shear force N1", "stress", 0), "N2": ("shear force N2", "stress", 1),
    "N3": ("axial force N3", "stress", 2), "M1": ("bending moment M1", "stress", 3),
    "M2": ("bending moment M2", "stress", 4), "M3": ("torque M3", "stress", 5),
    "Gamma1": ("shear strain Gamma1", "strain", 0), "Gamma2": ("shear strain Gamma2", "strain", 1),
    "Gamma3": ("axial strain Gamma3", "strain", 2), "K1": ("curvature K1", "strain", 3),
    "K2": ("curvature K2", "strain", 4), "K3": ("twist K3", "strain", 5),
}
MAX_FRAMES, MAX_NODES, MAX_TRIADS, MAX_HISTORY, MAX_HISTORY_NODES = 200, 400, 24, 4000, 16


def _b64(a) -> str:
    """Little-endian float32 bytes of ``a``, base64 (the page decodes it into a Float32Array)."""
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def _file(result):
    f = result.__dict__.get("_file")
    return f if f is not None and f.id.valid else None


def _rows(result, name, rows):
    """Field ``name`` at the stored steps ``rows`` (sorted, unique), read from the results file
    when the result has one (only those rows), else from memory."""
    f = _file(result)
    if f is not None and name in f["fields"]:
        return f["fields"][name][rows]
    return np.asarray(result.data[name])[rows]


def _columns(result, name, cols, rows=None):
    """Field ``name`` at the nodes or elements ``cols`` (sorted, unique), every stored step, or
    ``rows`` (a slice)."""
    rows = slice(0, result.n_steps) if rows is None else rows
    f = _file(result)
    if f is not None and name in f["fields"]:
        return f["fields"][name][rows, cols]
    return np.asarray(result.data[name])[rows][:, cols]


def _element_table(result):
    """Element connectivity in global element order as a list of (elements, conn) per group."""
    elements = result.info.get("group_elements")
    if elements is None:
        elements, start = [], 0
        for c in result.conn:
            elements.append(np.arange(start, start + c.shape[0]))
            start += c.shape[0]
    return [(np.asarray(e), np.asarray(c)) for e, c in zip(elements, result.conn)]


def chains(result) -> list[np.ndarray]:
    """The node sequences to draw: the elements in global order, nodes along each, consecutive
    elements joined where the next starts at the node the last ended (one chain per beam of a
    frame, or per branch)."""
    table = _element_table(result)
    ne = sum(e.size for e, _ in table)
    first, last = np.empty(ne, dtype=np.int64), np.empty(ne, dtype=np.int64)
    for e, c in table:
        first[e], last[e] = c[:, 0], c[:, -1]
    ends = np.r_[first[1:] != last[:-1], True]  # a chain ends after element e
    # entries (node, element, position along it): each element's nodes but its last, and the
    # last where a chain ends
    node, elem, pos = [], [], []
    for e, c in table:
        p = c.shape[1] - 1
        node.append(c[:, :-1].reshape(-1))
        elem.append(np.repeat(e, p))
        pos.append(np.tile(np.arange(p), e.size))
    node.append(last[ends])
    elem.append(np.flatnonzero(ends))
    pos.append(np.full(int(ends.sum()), 1 << 20))
    node, elem, pos = (np.concatenate(a) for a in (node, elem, pos))
    order = np.lexsort((pos, elem))
    node, elem = node[order], elem[order]
    chain = np.concatenate([[0], np.cumsum(ends)[:-1]])[elem]
    return np.split(node, np.flatnonzero(np.diff(chain)) + 1)


def _subsample(n: int, m: int) -> np.ndarray:
    """At most m of the indices 0..n-1, evenly spaced, the first and last included."""
    if n <= m:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max(m, 2)).round().astype(np.int64))


def _nodal_section(result, rows_data, n_nodes, elems=None):
    """Element Gauss-point means of a section array (F, k, nq, 6) of the elements ``elems``
    (sorted; default all), averaged at the nodes over those elements: (F, n, 6).  The average is
    one sparse product: A[node, e] = 1 / (number of the elements at the node) for e at the node."""
    from scipy import sparse

    used = ~np.isnan(rows_data[..., 0])
    means = np.where(used[..., None], rows_data, 0.0).sum(axis=2) / np.maximum(used.sum(axis=2), 1)[..., None]
    node, col = [], []
    for e, c in _element_table(result):
        keep = np.ones(e.size, bool) if elems is None else np.isin(e, elems)
        local = e[keep] if elems is None else np.searchsorted(elems, e[keep])
        node.append(c[keep].reshape(-1))
        col.append(np.repeat(local, c.shape[1]))
    node, col = np.concatenate(node), np.concatenate(col)
    count = np.bincount(node, minlength=n_nodes)
    A = sparse.csr_matrix((1.0 / count[node], (node, col)), shape=(n_nodes, means.shape[1]))
    F = means.shape[0]
    out = A @ means.transpose(1, 0, 2).reshape(means.shape[1], F * 6)  # (n, F * 6)
    return out.reshape(n_nodes, F, 6).transpose(1, 0, 2)


def _quantities(result):
    sections = all(k in result.data for k in ("strain", "stress"))
    return [q for q, (_, src, _) in COLOR_QUANTITIES.items() if sections or src in ("v", "omega", "u")]


def _values(result, kind, comp, x, v, omega, X, sec):
    if kind == "u":
        return np.linalg.norm(x - X, axis=-1)
    if kind == "v":
        return np.linalg.norm(v, axis=-1)
    if kind == "omega":
        return np.linalg.norm(omega, axis=-1)
    return sec[kind][..., comp]


def view_data(result, *, node=None, color="speed", max_frames=MAX_FRAMES, max_nodes=MAX_NODES,
              max_triads=MAX_TRIADS, max_history=MAX_HISTORY, title=None) -> dict:
    """What the page shows, as a JSON-able dict (arrays as base64 float32); see :func:`write_view`."""
    quantities = _quantities(result)
    if color not in quantities:
        why = "" if color in COLOR_QUANTITIES else "unknown quantity; "
        raise ValueError(f"colour quantity {color!r}: {why}choose from {', '.join(quantities)}")
    nt = result.n_steps
    t_all = np.asarray(result.data["t"][:nt], dtype=np.float64)
    X = np.asarray(result.X, dtype=np.float64)
    n = X.shape[0]
    frames = _subsample(nt, max_frames)
    paths = chains(result)
    total = sum(p.size for p in paths)
    paths = [p[_subsample(p.size, max(2, round(p.size * max_nodes / total)))] if total > max_nodes else p
             for p in paths]
    drawn = np.concatenate(paths)
    breaks = np.cumsum([p.size for p in paths])[:-1]
    # the frames: positions and colour values of the drawn nodes, triads at some of them
    x = _rows(result, "x", frames)[:, drawn]
    v = _rows(result, "v", frames)[:, drawn]
    omega = _rows(result, "omega", frames)[:, drawn]
    sec = {}
    if "N1" in quantities:  # the run kept section results
        for key in ("stress", "strain"):
            sec[key] = _nodal_section(result, _rows(result, key, frames), n)[:, drawn]
    values = {q: _values(result, COLOR_QUANTITIES[q][1], COLOR_QUANTITIES[q][2], x, v, omega, X[drawn], sec)
              for q in quantities}
    unique_drawn = np.unique(drawn)
    triad_nodes = unique_drawn[_subsample(unique_drawn.size, max_triads)]
    R = so3.quat_to_matrix(_rows(result, "q", frames)[:, triad_nodes])  # (F, T, 3, 3), columns t_i
    lo = np.nanmin(x.reshape(-1, 3), axis=0)
    hi = np.nanmax(x.reshape(-1, 3), axis=0)
    # the beam's own box, frame by frame (a view that follows a flying beam), and its largest size
    frame_lo, frame_hi = np.nanmin(x, axis=1), np.nanmax(x, axis=1)  # (F, 3)
    extent = np.max(frame_hi - frame_lo, axis=0)  # per axis, over the frames
    size = float(np.max(extent)) or float(np.max(hi - lo)) or 1.0
    # triads: half the spacing between triad nodes along the beam, at most a tenth of its size
    length = sum(float(np.linalg.norm(np.diff(X[p], axis=0), axis=1).sum()) for p in paths)
    triad_length = min(0.5 * length / max(triad_nodes.size - 1, 1), 0.1 * size) or 0.05 * size
    # histories of every quantity at the single-node sets (and the chosen node)
    singles = {name: int(nodes[0]) for name, nodes in sorted(result.node_sets.items()) if np.size(nodes) == 1}
    if node is not None:
        try:
            nodes = result.nodes(node)
        except KeyError as e:
            raise ValueError(str(e).strip('"')) from None
        singles = {str(node): int(nodes[0]), **{k: v for k, v in singles.items() if k != node}}
    if not singles:
        singles = {f"node {n - 1}": n - 1}
    names = list(singles)[:MAX_HISTORY_NODES]
    hnodes = np.array([singles[k] for k in names])
    if node is None:  # the single-node set nearest the node that moves most
        far = drawn[int(np.argmax(np.max(np.linalg.norm(x - X[drawn], axis=-1), axis=0)))]
        node_index = int(np.argmin(np.linalg.norm(X[hnodes] - X[far], axis=-1)))
    else:
        node_index = 0
    hsteps = _subsample(nt, max_history)
    un, inv = np.unique(hnodes, return_inverse=True)
    hx = _columns(result, "x", un)[hsteps][:, inv]
    hv = _columns(result, "v", un)[hsteps][:, inv]
    hw = _columns(result, "omega", un)[hsteps][:, inv]
    hsec = {}
    if sec:  # only the elements at the history nodes are read
        elems = np.unique(np.concatenate([e[np.any(np.isin(c, un), axis=1)] for e, c in _element_table(result)]))
        for key in ("stress", "strain"):
            block = _columns(result, key, elems)[hsteps]  # (H, k, nq, 6)
            hsec[key] = _nodal_section(result, block, n, elems)[:, hnodes]
    history = {q: [_b64(col) for col in _values(result, COLOR_QUANTITIES[q][1], COLOR_QUANTITIES[q][2], hx, hv, hw,
                                                   X[hnodes], hsec).T] for q in quantities}
    ranges = {q: [float(np.nanmin(a)), float(np.nanmax(a))] if np.isfinite(a).any() else [0.0, 1.0]
              for q, a in values.items()}
    notes = []
    if frames.size < nt:
        notes.append(f"{frames.size} of {nt} stored steps shown (evenly spaced)")
    if drawn.size < total:
        notes.append(f"{unique_drawn.size} of {n} nodes drawn (evenly spaced along the beams)")
    if hsteps.size < nt:
        notes.append(f"histories sampled at {hsteps.size} of {nt} stored steps")
    notes.append(f"triads at {triad_nodes.size} nodes")
    if sec:
        notes.append("section quantities: element Gauss-point means, averaged at the nodes")
    return {
        "title": title or "gebeam results", "n_frames": int(frames.size), "n_drawn": int(drawn.size),
        "breaks": breaks.tolist(), "t": t_all[frames].tolist(), "x": _b64(x), "lo": lo.tolist(), "hi": hi.tolist(),
        "quantities": [{"name": q, "label": COLOR_QUANTITIES[q][0], "range": ranges[q], "data": _b64(values[q])}
                       for q in quantities],
        "color": color, "n_triads": int(triad_nodes.size),
        "triad_nodes": [int(np.flatnonzero(drawn == k)[0]) for k in triad_nodes],  # positions in x
        "triads": _b64(R.transpose(0, 1, 3, 2)), "triad_length": triad_length,
        "frame_lo": _b64(frame_lo), "frame_hi": _b64(frame_hi), "extent": extent.tolist(),
        "follow": bool(np.max(hi - lo) > 2.5 * size),
        "history": {"nodes": names, "node": node_index, "t": _b64(t_all[hsteps]), "values": history},
        "notes": notes,
    }


def write_view(result, path, *, node=None, color="speed", max_frames=MAX_FRAMES, max_nodes=MAX_NODES,
               max_triads=MAX_TRIADS, max_history=MAX_HISTORY, title=None, overwrite=True) -> Path:
    """Write the viewer page of ``result`` to ``path`` (HTML) and return its path.

    ``node``: the node set whose history is shown first (default: the single-node set nearest
    the node that moves most); ``color``: the colour quantity shown first (a key of
    :data:`COLOR_QUANTITIES`; the page switches between all of them).  Raises ``ValueError``
    for an unknown node set or quantity.
    """
    import plotly.offline

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists")
    data = view_data(result, node=node, color=color, max_frames=max_frames, max_nodes=max_nodes,
                     max_triads=max_triads, max_history=max_history, title=title)
    template = resources.files("gebeam").joinpath("view.html").read_text(encoding="utf-8")
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    page = (template.replace("{{TITLE}}", html.escape(data["title"]))
            .replace("{{PLOTLY}}", plotly.offline.get_plotlyjs().replace("</script", "<\\/script"))
            .replace("{{DATA}}", payload))
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(path)
    return path
