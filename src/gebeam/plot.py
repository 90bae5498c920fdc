"""Figures and animations of results (matplotlib, Agg backend; needs the ``plot`` extra).

matplotlib is imported only when a function here is called, so the core never needs it.

* :func:`plot_history` -- time histories of node quantities (ux, uy, angle_z, ...), several results
  overlaid (e.g. follower against dead load);
* :func:`plot_series` -- any curves over time (derived quantities such as a deflection in a rotating
  frame, energies);
* :func:`plot_energy`, :func:`plot_momentum` -- the energy balance and the momenta of a run;
* :func:`plot_snapshots` -- deformed shapes overlaid every ``every`` seconds, the beam drawn between
  its nodes with the element shape functions;
* :func:`animate` -- a GIF of the motion (2D for plane problems, 3D with the section triads);
* :func:`plot_path` -- load factor against node quantities along an equilibrium path
  (:func:`gebeam.solve_path`), limit points and bifurcations marked;
* :func:`plot_modes` -- buckling or critical modes drawn on the base state.

PNG, SVG or PDF by the extension of the path.

>>> import gebeam as gb, tempfile, os
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
>>> res = gb.run(model, gb.Analysis(t_end=0.2, dt=0.05))
>>> d = tempfile.mkdtemp()
>>> plot_history(res, "b.end", "ux,uy", os.path.join(d, "tip.png")).name
'tip.png'
>>> plane_of(res)
'xy'
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_history", "plot_series", "plot_energy", "plot_momentum", "plot_snapshots", "animate",
           "plane_of", "beam_curves", "frame_steps", "turn_between", "animation_view", "tidy",
           "legend_covers_lines", "plot_path", "plot_modes", "FIGURE_TYPES"]

FIGURE_TYPES = (".png", ".svg", ".pdf")
_UNITS_LABEL = {"x": "x", "y": "y", "z": "z", "angle_z": "rotation about z (rad)"}


# ----------------------------------------------------------------------------------------------
# matplotlib, lazily
# ----------------------------------------------------------------------------------------------
def _figure(figsize=(7.0, 4.5)):
    """A matplotlib Figure on an Agg canvas (no pyplot, no global state)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("gebeam.plot needs matplotlib: pip install 'gebeam[plot]'") from exc
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in FIGURE_TYPES:
        raise ValueError(f"{path}: unsupported figure type {path.suffix or '(none)'!r}; use "
                         + ", ".join(FIGURE_TYPES))
    tidy(fig)
    fig.savefig(path, dpi=100)
    return path


def _titles(fig):
    out = [fig._suptitle] if getattr(fig, "_suptitle", None) is not None else []
    for ax in fig.axes:
        out += [ax.title, ax._left_title, ax._right_title]
    return [t for t in out if t.get_visible() and t.get_text()]


def _lines_in(ax):
    """The data lines of ``ax`` as paths in display coordinates (NaN gaps removed)."""
    out = []
    for line in ax.lines:
        if not line.get_visible() or len(line.get_xdata()) == 0:
            continue
        path = line.get_transform().transform_path(line.get_path())
        out.append(path.cleaned(remove_nans=True))
    return out


def legend_covers_lines(ax, renderer=None) -> bool:
    """Whether the legend of ``ax`` (drawn where it is now) lies over one of its data lines."""
    leg = ax.get_legend()
    if leg is None or not leg.get_visible():
        return False
    box = leg.get_window_extent(renderer)
    return any(p.intersects_bbox(box, filled=False) for p in _lines_in(ax))


def tidy(fig):
    """Make ``fig`` readable at a glance (called on every figure before it is saved): a title wider
    than the figure is wrapped onto more lines, and a legend that lies over a data line is moved
    outside its axes, to the right (constrained layout makes room for it)."""
    import textwrap

    fig.draw_without_rendering()  # places the legends ("best") and lays out the axes
    renderer = fig.canvas.get_renderer()
    width = fig.bbox.width
    moved = False
    for text in _titles(fig):
        words = text.get_text()
        n = max(len(words), 1)
        while n > 10:
            box = text.get_window_extent(renderer)
            if box.x0 >= 0.0 and box.x1 <= width:
                break
            n = int(n * 0.9)
            text.set_text(textwrap.fill(" ".join(words.split()), n))
            moved = True
    for ax in fig.axes:
        if legend_covers_lines(ax, renderer):
            ax.get_legend().remove()
            handles, labels = ax.get_legend_handles_labels()
            ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                      fontsize="small")
            moved = True
    if moved:
        fig.draw_without_rendering()
    return fig


def _series_arguments(result, quantities, labels, styles):
    """The results (a list), the quantities (checked against ``QUANTITIES``) and the line styles of
    a plot of histories, the labels checked against the results."""
    from .results import QUANTITIES

    results = _as_list(result)
    qs = _quantities(quantities)
    for q in qs:
        if q not in QUANTITIES:
            raise KeyError(f"unknown quantity {q!r}; choose from {', '.join(QUANTITIES)}")
    if labels is not None and len(labels) != len(results):
        raise ValueError(f"{len(labels)} labels for {len(results)} results")
    return results, qs, list(styles) if styles is not None else ["-", "--", "-.", ":"]


def _as_list(results):
    if isinstance(results, (list, tuple)):
        return list(results)
    return [results]


def _quantities(quantities) -> list[str]:
    if isinstance(quantities, str):
        quantities = [q.strip() for q in quantities.split(",")]
    out = [q for q in quantities if q]
    if not out:
        raise ValueError("no quantity given (e.g. 'ux,uy')")
    return out


# ----------------------------------------------------------------------------------------------
# time histories
# ----------------------------------------------------------------------------------------------
def plot_history(result, node, quantities, path, labels: Sequence[str] | None = None, title: str | None = None,
                 styles: Sequence[str] | None = None) -> Path:
    """Time histories of ``quantities`` ("ux,uy" or a list) at the node set ``node``, one panel per
    quantity; ``result`` may be a list of results drawn over each other with ``labels``.

    A node set of several nodes draws one line per node.  Returns the path written.
    """
    results, qs, styles = _series_arguments(result, quantities, labels, styles)
    fig = _figure((7.0, 2.0 + 1.9 * len(qs)))
    axes = fig.subplots(len(qs), 1, sharex=True, squeeze=False)[:, 0]
    for ax, q in zip(axes, qs):
        for i, res in enumerate(results):
            y = np.asarray(res.history(node, q))
            nodes = res.nodes(node)
            lab = labels[i] if labels is not None else None
            if y.ndim == 1:
                ax.plot(res.t, y, styles[i % len(styles)], label=lab)
            else:
                for j in range(y.shape[1]):
                    nl = f"node {nodes[j]}" if lab is None else f"{lab}, node {nodes[j]}"
                    ax.plot(res.t, y[:, j], styles[i % len(styles)], label=nl)
        ax.set_ylabel(_UNITS_LABEL.get(q, q))
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time")
    fig.suptitle(title or f"{', '.join(qs)} at {node}")
    return _save(fig, path)


_MARKERS = {"limit": ("o", "tab:red", "limit point"), "bifurcation": ("D", "tab:green", "bifurcation")}


def plot_path(result, node, quantities, path, labels: Sequence[str] | None = None, title: str | None = None,
              styles: Sequence[str] | None = None) -> Path:
    """Equilibrium paths: the load factor against each of ``quantities`` at ``node`` (one panel
    per quantity), the located limit points and bifurcations marked; ``result`` may be a list of
    path results drawn over each other (e.g. dead against follower load).  Returns the path."""
    results, qs, styles = _series_arguments(result, quantities, labels, styles)
    fig = _figure((4.2 * len(qs) + 1.0, 4.5))
    axes = fig.subplots(1, len(qs), sharey=True, squeeze=False)[0]
    for ax, q in zip(axes, qs):
        seen = set()
        for i, res in enumerate(results):
            if "load_factor" not in res.data:
                raise ValueError("plot_path needs a path result (analysis kind 'path'); this one is "
                                 f"{res.info.get('analysis', 'unknown')!r}")
            lam = np.asarray(res.data["load_factor"])
            x = np.asarray(res.history(node, q))
            if x.ndim > 1:
                raise ValueError(f"plot_path needs a single node; {node!r} holds {x.shape[1]} nodes")
            lab = labels[i] if labels is not None else None
            ax.plot(x, lam, styles[i % len(styles)], marker=".", markersize=3, label=lab)
            kind = np.asarray(res.data["point_kind"])
            for code, name in ((1, "limit"), (2, "bifurcation")):
                k = np.nonzero(kind == code)[0]
                if k.size:
                    m, c, text = _MARKERS[name]
                    ax.plot(x[k], lam[k], m, color=c, markersize=8, markerfacecolor="none", markeredgewidth=2,
                            label=None if name in seen else text)
                    seen.add(name)
        ax.set_xlabel(f"{_UNITS_LABEL.get(q, q)} at {node}")
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize="small")
    axes[0].set_ylabel("load factor")
    fig.suptitle(title or f"equilibrium path at {node}")
    return _save(fig, path)


def plot_modes(result, path, modes: Sequence[int] | None = None, scale: float = 0.15, plane: str | None = "auto",
               title: str | None = None) -> Path:
    """The buckling modes of a buckling result, or the critical modes of a path's critical points,
    drawn on their base states: one panel per mode, the base state dashed and the base plus the
    mode scaled to ``scale`` times the model's size (largest displacement), its load factor in
    the panel's title.  ``modes``: which (1-based, default all up to six)."""
    cps = result.info.get("critical_points") or []
    cps = [cp if isinstance(cp, dict) else cp.as_dict() for cp in cps]
    if not cps:
        raise ValueError("the result has no buckling modes or critical points to draw")
    idx = list(modes) if modes is not None else list(range(1, min(len(cps), 6) + 1))
    for k in idx:
        if not 1 <= k <= len(cps):
            raise ValueError(f"mode {k} does not exist; the result has {len(cps)}")
    size = float(np.max(np.ptp(result.X, axis=0))) or 1.0
    if plane == "auto":  # the plane that holds the base states and the modes' displacements
        pts = np.concatenate([np.asarray(cp["x"]) + size * np.asarray(cp["mode"])[:, :3] for cp in cps]
                             + [np.asarray(cp["x"]) for cp in cps])
        spread = np.ptp(pts, axis=0)
        plane = next((nm for k, nm in ((2, "xy"), (1, "xz"), (0, "yz")) if spread[k] <= 1e-9 * spread.max()),
                     ("xy", "xz", "yz")[int(np.argmin(spread))])
    ax_i = _axes_of(plane) if plane else (0, 1)
    fig = _figure((3.6 * len(idx) + 0.6, 3.8))
    axes = fig.subplots(1, len(idx), squeeze=False)[0]
    for ax, k in zip(axes, idx):
        cp = cps[k - 1]
        x0, mode = np.asarray(cp["x"]), np.asarray(cp["mode"])
        u = mode[:, :3]
        big = float(np.max(np.linalg.norm(u, axis=1))) or 1.0
        xm = x0 + scale * size * u / big
        order = _node_path(result)
        for seg in order:
            ax.plot(x0[seg, ax_i[0]], x0[seg, ax_i[1]], "--", color="0.6", linewidth=1)
            ax.plot(xm[seg, ax_i[0]], xm[seg, ax_i[1]], "-", color="tab:blue", linewidth=2)
        what = "mode" if cp["kind"] == "buckling" else f"{cp['kind']} point"
        ax.set_title(f"{what} {k}: load factor {cp['load_factor']:.5g}", fontsize="medium")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or ("buckling modes" if cps[0]["kind"] == "buckling" else "critical modes"))
    return _save(fig, path)


def _node_path(result):
    """Per element, its nodes in order along the beam (the lines a mode is drawn along)."""
    return [row for c in result.conn for row in np.asarray(c)]


def plot_series(t, curves: dict, path, ylabel: str = "", title: str = "", xlabel: str = "time",
                styles: Sequence[str] | None = None) -> Path:
    """Curves over time on one axis: ``curves`` maps a label to ``y`` (same length as ``t``) or to
    ``(t_i, y_i)`` for curves with their own times."""
    fig = _figure()
    ax = fig.subplots()
    styles = list(styles) if styles is not None else ["-", "--", "-.", ":"]
    for i, (label, c) in enumerate(curves.items()):
        ti, yi = c if isinstance(c, tuple) else (t, c)
        ax.plot(ti, yi, styles[i % len(styles)], label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if len(curves) > 1 or any(curves):
        ax.legend(loc="best", fontsize="small")
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_energy(result, path, title: str = "Energy") -> Path:
    """Kinetic, strain and total energy with the work of the loads and the energy dissipated by
    damping; the balance E - (W_ext - W_damp) in a lower panel."""
    r = result
    fig = _figure((7.0, 6.0))
    ax, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    E = r.kinetic_energy + r.strain_energy
    ax.plot(r.t, r.kinetic_energy, label="kinetic")
    ax.plot(r.t, r.strain_energy, label="strain")
    ax.plot(r.t, E, "k", label="total")
    ax.plot(r.t, r.external_work, "--", label="work of the loads")
    if np.any(r.damping_work != 0):
        ax.plot(r.t, r.damping_work, ":", label="dissipated by damping")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    ax.set_ylabel("energy")
    ax.set_title(title)
    ax2.plot(r.t, E - (r.external_work - r.damping_work), "k")
    ax2.set_ylabel("balance error")
    ax2.set_xlabel("time")
    ax2.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_momentum(result, path, title: str = "Momentum") -> Path:
    """Linear and angular momentum (about the origin) components over time."""
    r = result
    fig = _figure((7.0, 5.5))
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    for k, c in enumerate("xyz"):
        if np.any(r.linear_momentum[:, k] != 0):
            ax.plot(r.t, r.linear_momentum[:, k], label=f"p_{c}")
        if np.any(r.angular_momentum[:, k] != 0):
            ax2.plot(r.t, r.angular_momentum[:, k], label=f"J_{c}")
    ax.set_ylabel("linear momentum")
    ax2.set_ylabel("angular momentum (origin)")
    ax2.set_xlabel("time")
    for a in (ax, ax2):
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="best", fontsize="small")
    ax.set_title(title)
    return _save(fig, path)


# ----------------------------------------------------------------------------------------------
# shapes
# ----------------------------------------------------------------------------------------------
def plane_of(result, rtol: float = 1e-9) -> str | None:
    """The coordinate plane ("xy", "xz" or "yz") the whole motion stays in, or None (spatial)."""
    x = np.asarray(result.x)
    size = float(np.ptp(x.reshape(-1, 3), axis=0).max()) or 1.0
    spread = np.ptp(x.reshape(-1, 3), axis=0)
    for k, name in ((2, "xy"), (1, "xz"), (0, "yz")):
        if spread[k] <= rtol * size:
            return name
    return None


def beam_curves(result, step: int, points_per_element: int = 8) -> np.ndarray:
    """The deformed centre line at stored step ``step`` as an (m, 3) polyline, drawn through each
    element with its Lagrange shape functions; elements are separated by a row of NaN."""
    from .mesh import lagrange

    x = np.asarray(result.x[step])
    parts = []
    for conn in result.conn:
        conn = np.asarray(conn)
        order = conn.shape[1] - 1
        n_pts = 2 if order == 1 else points_per_element + 1
        N, _ = lagrange(order, np.linspace(-1.0, 1.0, n_pts))
        pts = np.einsum("sa,eak->esk", N, x[conn])  # (ne, n_pts, 3)
        pts = np.concatenate([pts, np.full((pts.shape[0], 1, 3), np.nan)], axis=1)
        parts.append(pts.reshape(-1, 3))
    return np.concatenate(parts, axis=0)


def _steps_every(result, every, t_from=None, t_to=None):
    t = np.asarray(result.t)
    if every is None:  # every stored step between the bounds given (a path's t, its load factor, turns back)
        keep = np.ones(t.size, dtype=bool)
        if t_from is not None:
            keep &= t >= float(t_from) - 1e-12
        if t_to is not None:
            keep &= t <= float(t_to) + 1e-12
        return np.flatnonzero(keep)
    t0 = t[0] if t_from is None else float(t_from)
    t1 = t[-1] if t_to is None else float(t_to)
    if not (np.isfinite(every) and every > 0):
        raise ValueError(f"every must be a positive time, got {every}")
    n_targets = int(np.ceil((t1 + 1e-9 * max(1.0, abs(t1)) - t0) / every))  # as np.arange(t0, t1+, every)
    if n_targets <= 0:
        return np.zeros(0, dtype=np.int64)
    if n_targets <= t.size:
        targets = t0 + every * np.arange(n_targets)
        return np.unique(np.abs(t[None, :] - targets[:, None]).argmin(axis=1))
    # more times than stored steps: a stored step is drawn if a time t0 + j every (j < n_targets)
    # falls in its cell (lo, hi] of the times nearest to it (ties go to the earlier step, as argmin),
    # so the cost grows with the stored steps, not with (t1 - t0) / every
    mid = 0.5 * (t[1:] + t[:-1])
    lo = np.concatenate([[-np.inf], mid])
    hi = np.concatenate([mid, [np.inf]])
    j = np.maximum(np.floor((lo - t0) / every) + 1.0, 0.0)  # the first multiple above lo
    first = t0 + every * j
    hit = (first <= hi) & (j < n_targets)
    return np.flatnonzero(hit)


def _axes_of(plane):
    return {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}[plane]


def _bounds(result, idx):
    pts = np.concatenate([beam_curves(result, int(k)) for k in idx])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    return pts.min(axis=0), pts.max(axis=0)


def plot_snapshots(result, every, path, plane: str | None = "auto", t_from: float | None = None,
                   t_to: float | None = None, title: str | None = None, undeformed: bool = True) -> Path:
    """Deformed shapes at every ``every`` time units (nearest stored steps) from ``t_from`` to
    ``t_to``, overlaid and coloured by time, as in the seed's animations.

    ``plane``: "xy", "xz", "yz", None for a 3D view, or "auto" (the plane the motion stays in).
    """
    from matplotlib import cm, colors

    if plane == "auto":
        plane = plane_of(result)
    idx = _steps_every(result, every, t_from, t_to)
    t = np.asarray(result.t)
    norm = colors.Normalize(vmin=float(t[idx[0]]), vmax=float(max(t[idx[-1]], t[idx[0]] + 1e-12)))
    cmap = cm.viridis
    fig = _figure((9.0, 6.0) if plane is None else (7.0, 6.0))
    if plane is None:
        ax = fig.add_subplot(projection="3d")
    else:
        ax = fig.add_subplot()
    X0 = None
    if undeformed:
        X0 = _reference_curve(result)
    for k in idx:
        c = beam_curves(result, int(k))
        col = cmap(norm(t[k]))
        if plane is None:
            ax.plot(c[:, 0], c[:, 1], c[:, 2], color=col, lw=1.6)
        else:
            i, j = _axes_of(plane)
            ax.plot(c[:, i], c[:, j], color=col, lw=1.2)
    if X0 is not None:
        if plane is None:
            ax.plot(X0[:, 0], X0[:, 1], X0[:, 2], "k:", lw=0.8)
        else:
            i, j = _axes_of(plane)
            ax.plot(X0[:, i], X0[:, j], "k:", lw=0.8, label="reference")
    if plane is None:
        lo, hi = _bounds(result, idx)
        if X0 is not None:
            X0f = X0[np.all(np.isfinite(X0), axis=1)]
            lo, hi = np.minimum(lo, X0f.min(axis=0)), np.maximum(hi, X0f.max(axis=0))
        _tight_3d(ax, lo, hi)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(plane[0])
        ax.set_ylabel(plane[1])
        ax.grid(True, alpha=0.3)
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, label="time", shrink=0.8, pad=0.08 if plane is None else 0.05)
    every_txt = f"every {every:g}" if every is not None else "every stored step"
    ax.set_title(title or f"deformed shapes, {every_txt}, t = {t[idx[0]]:g} .. {t[idx[-1]]:g}")
    return _save(fig, path)


def _reference_curve(result):
    X = np.asarray(result.X)
    fake = type("R", (), {})()
    fake.x = X[None]
    fake.conn = result.conn
    return beam_curves(fake, 0)


def _tight_3d(ax, lo, hi, pad=0.04, min_fraction=0.2):
    """3D limits tight around ``lo``..``hi`` (a margin of ``pad`` of the largest extent) at one
    scale on every axis: the box's sides are proportional to the extents, so shapes keep their
    proportions and no axis is padded to the largest one (a beam that flies 60 lengths along x stays
    a readable size). An extent below ``min_fraction`` of the largest is widened about its centre
    to that fraction, so that a flat motion still gets a 3D box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    size = float(np.max(hi - lo)) or 1.0
    half = 0.5 * np.maximum(hi - lo, min_fraction * size) + pad * size
    c = 0.5 * (lo + hi)
    ax.set_xlim(c[0] - half[0], c[0] + half[0])
    ax.set_ylim(c[1] - half[1], c[1] + half[1])
    ax.set_zlim(c[2] - half[2], c[2] + half[2])
    aspect = half / half.max()
    ax.set_box_aspect(tuple(aspect), zoom=1.0 + 0.25 * (1.0 - float(np.sort(aspect)[1])))  # fill a flat box's axes
    from matplotlib.ticker import MaxNLocator

    for k, axis in enumerate((ax.xaxis, ax.yaxis, ax.zaxis)):
        axis.set_major_locator(MaxNLocator(max(3, int(round(8 * aspect[k])))))
    return c - half, c + half


# ----------------------------------------------------------------------------------------------
# animation
# ----------------------------------------------------------------------------------------------
def turn_between(result, i, j) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of every section between stored steps ``i`` and ``j``
    (arrays of equal length): ``2 arccos |q_i . q_j|`` per node, shape (len(i), n)."""
    q = np.asarray(result.q)
    d = np.abs(np.einsum("tnk,tnk->tn", q[np.asarray(i)], q[np.asarray(j)]))
    return 2.0 * np.arccos(np.minimum(d, 1.0))


def frame_steps(result, every: float | None = None, max_frames: int = 120, max_turn: float | None = 0.4,
                t_from: float | None = None, t_to: float | None = None) -> np.ndarray:
    """The stored steps an animation draws, evenly spaced in time from ``t_from`` to ``t_to``.

    Every stored step, or the nearest to every ``every`` time units, thinned to at most
    ``max_frames`` by a uniform stride; but never so far apart that a section turns more than ``max_turn`` rad between
    two frames (a beam spun at 4 rad/s drawn every 0.25 s turns 1 rad a frame and looks stroboscopic,
    or even turns backwards; the default, 0.4 rad, is a sixteenth of a turn): that bound wins over
    ``max_frames``, up to ``4 * max_frames`` frames (give ``t_to`` for a shorter clip of a long fast
    run); the frames are then every ``stride``-th stored step, the largest stride that keeps to it.
    The bound is checked on the sum of the turns between consecutive stored steps, an upper bound of
    the turn between two frames.  Frames are stored steps: where consecutive stored steps are further
    apart than the bound (a coarse time step), every one is drawn and no motion is made up between.
    """
    idx = _steps_every(result, every, t_from, t_to)
    if idx.size > max_frames:  # a uniform stride: the frames stay evenly spaced in time
        idx = idx[::int(np.ceil(idx.size / max_frames))]
    if max_turn is None or idx.size < 2 or np.asarray(result.q).shape[0] < 2:
        return idx
    lo, hi = int(idx[0]), int(idx[-1])
    steps = np.arange(lo, hi + 1)
    inc = turn_between(result, steps[:-1], steps[1:]).max(axis=1)  # turn of the fastest section per step
    turn = np.concatenate([[0.0], np.cumsum(inc)])  # turn[k] - turn[j]: bound of the turn from j to k

    def worst(frames):
        return float(np.max(np.diff(turn[frames - lo]))) if frames.size > 1 else 0.0

    if worst(idx) <= max_turn:
        return idx
    # a uniform stride of stored steps, the largest that keeps to the bound (and to 4 max_frames)
    stride = max(int(np.median(np.diff(idx))), 1)
    fewest = int(np.ceil((steps.size - 1) / (4 * max_frames)))
    while stride > max(fewest, 1):
        stride -= 1
        if worst(steps[::stride]) <= max_turn:
            break
    out = steps[::stride]
    return out if out[-1] == hi else np.r_[out, hi]


def animation_view(results, steps, follow: bool | str = "auto") -> dict:
    """The view of an animation of ``results`` at their stored steps ``steps`` (one array each,
    frame by frame): ``curves`` (per result, per frame), ``follow`` (resolved from "auto": the
    flight spans more than twice the beam's largest extent), the view's ``lo`` and ``hi`` corners
    (absolute, or about the beam's centre when following: the largest extent of the beam on each
    axis with a margin of 8% of its size), the ``centres`` subtracted frame by frame (zero when
    not following), ``flight`` (the size the margins are taken of) and the ``triad`` length, 8% of
    the beam's size."""
    curves = [[beam_curves(r, int(k)) for k in s] for r, s in zip(results, steps)]
    pts = [np.concatenate([c[f] for c in curves]) for f in range(len(steps[0]))]
    pts = [p[np.all(np.isfinite(p), axis=1)] for p in pts]
    frame_lo = np.array([p.min(axis=0) for p in pts])
    frame_hi = np.array([p.max(axis=0) for p in pts])
    lo, hi = frame_lo.min(axis=0), frame_hi.max(axis=0)
    beam_size = float(np.max(frame_hi - frame_lo)) or 1.0
    flight = float(np.max(hi - lo)) or 1.0
    if follow == "auto":
        follow = flight > 2.0 * beam_size
    if follow:
        half = 0.5 * np.max(frame_hi - frame_lo, axis=0) + 0.08 * beam_size
        centres = 0.5 * (frame_lo + frame_hi)
        lo, hi, flight = -half, half, beam_size
    else:
        centres = np.zeros((len(steps[0]), 3))
    return {"curves": curves, "follow": bool(follow), "lo": lo, "hi": hi, "centres": centres,
            "flight": flight, "triad": 0.08 * beam_size}


_CASE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")


def animate(result, path, fps: int = 15, every: float | None = None, plane: str | None = "auto",
            max_frames: int = 120, triads: bool = True, dpi: int = 80, title: str = "",
            labels: Sequence[str] | None = None, max_turn: float | None = 0.4, t_from: float | None = None,
            t_to: float | None = None, follow: bool | str = "auto") -> Path:
    """Write an animation of the motion to ``path`` (.gif).

    ``result`` may be a list of results drawn together, with ``labels`` in a legend (the follower
    and the dead load of one problem); frames are the stored steps of the first picked by
    :func:`frame_steps` (``every``, ``max_frames``, ``max_turn``, ``t_from``, ``t_to``), the others'
    nearest in time.  Plane problems (detected with :func:`plane_of`, or ``plane=``) are drawn in
    2D with the nodes marked; spatial ones in 3D, at one scale on every axis, with the section
    triads t1 (red), t2 (green), t3 (blue) at up to 11 nodes of each beam.

    ``follow``: the view moves with the beam instead of showing the whole flight at once: the beam
    is drawn about the centre of its bounding box (axes x - x_c, ...; the centre's position is
    printed with the time); "auto" follows when the flight spans more than twice the beam's size
    (a free beam that travels 60 units keeps a readable size and readable triads).  The still parts
    are drawn once and only the moving ones per frame, on matplotlib's Agg canvas; the frames are
    written by Pillow, as matplotlib's PillowWriter does, only faster.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from PIL import Image

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix != ".gif":
        raise ValueError(f"{path}: unsupported animation type {suffix or '(none)'!r}; use .gif")
    if not (isinstance(fps, (int, np.integer)) and fps > 0):
        raise ValueError(f"fps must be a positive integer, got {fps!r}")
    results = _as_list(result)
    if labels is not None and len(labels) != len(results):
        raise ValueError(f"{len(labels)} labels for {len(results)} results")
    first = results[0]
    t = np.asarray(first.t)
    if plane == "auto":
        planes = {plane_of(r) for r in results}
        plane = planes.pop() if len(planes) == 1 else None
    idx = frame_steps(first, every, max_frames, max_turn, t_from, t_to)
    steps = [idx] + [np.abs(np.asarray(r.t)[None, :] - t[idx][:, None]).argmin(axis=1) for r in results[1:]]
    v = animation_view(results, steps, follow)
    curves, follow, lo, hi, centres, flight = v["curves"], v["follow"], v["lo"], v["hi"], v["centres"], v["flight"]
    axes_ij = (0, 1, 2) if plane is None else _axes_of(plane)
    view = hi - lo + 0.1 * flight
    if plane is None:
        figsize = (5.5, 5.0)
    else:
        i, j = axes_ij
        aspect = view[j] / view[i]
        figsize = (6.0, float(np.clip(6.0 * aspect + 0.8, 2.5, 7.0)))
    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    many = len(results) > 1
    colours = [_CASE_COLOURS[k % len(_CASE_COLOURS)] if many else "k" for k in range(len(results))]
    if plane is None:
        ax = fig.add_subplot(projection="3d")
        _tight_3d(ax, lo, hi, pad=0.05)
        names = ("x - x_c", "y - y_c", "z - z_c") if follow else ("x", "y", "z")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_zlabel(names[2])
        lines = [ax.plot([], [], [], color=c, lw=2, label=(labels[k] if labels else None))[0]
                 for k, c in enumerate(colours)]
        arrows = [[ax.plot([], [], [], color=c, lw=1.6)[0] for c in ("tab:red", "tab:green", "tab:blue")]
                  for _ in results] if triads else []
        dots = []
        label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)
    else:
        i, j = axes_ij
        ax = fig.add_subplot()
        pad = 0.05 * flight
        ax.set_xlim(lo[i] - pad, hi[i] + pad)
        ax.set_ylim(lo[j] - pad, hi[j] + pad)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel(f"{plane[0]} - {plane[0]}_c" if follow else plane[0])
        ax.set_ylabel(f"{plane[1]} - {plane[1]}_c" if follow else plane[1])
        lines = [ax.plot([], [], color=c, lw=2, label=(labels[k] if labels else None))[0]
                 for k, c in enumerate(colours)]
        dots = [ax.plot([], [], "o", color=("tab:blue" if not many else c), ms=3)[0] for c in colours]
        arrows = []
        label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top")
    if labels:
        ax.legend(loc="upper right", fontsize="small")
    if title:
        ax.set_title(title)
    moving = lines + dots + [a for arr in arrows for a in arr] + [label]
    for a in moving:
        a.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    if triads:
        picks = []
        for r in results:
            n = np.asarray(r.X).shape[0]
            picks.append(np.unique(np.linspace(0, n - 1, min(n, 11)).round().astype(int)))
        scale = v["triad"]
        R = [np.asarray(r.rotation_matrices) for r in results]
    frames = []
    for f, k in enumerate(idx):
        text = f"{'load factor' if 'load_factor' in first.data else 't'} = {t[k]:.4g}"
        if follow:
            text += ", centre (" + ", ".join(f"{centres[f][a]:.3g}" for a in axes_ij) + ")"
        label.set_text(text)
        for r_i, r in enumerate(results):
            c = curves[r_i][f] - centres[f]
            step = int(steps[r_i][f])
            x = np.asarray(r.x[step]) - centres[f]
            if plane is None:
                lines[r_i].set_data_3d(c[:, 0], c[:, 1], c[:, 2])
                if triads:
                    xs = x[picks[r_i]]
                    for col, art in enumerate(arrows[r_i]):
                        tip = xs + scale * R[r_i][step, picks[r_i], :, col]
                        seg = np.stack([xs, tip, np.full_like(xs, np.nan)], axis=1).reshape(-1, 3)
                        art.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
            else:
                lines[r_i].set_data(c[:, i], c[:, j])
                dots[r_i].set_data(x[:, i], x[:, j])
        canvas.restore_region(background)
        for a in moving:
            ax.draw_artist(a)
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()).quantize(colors=64, method=Image.Quantize.FASTOCTREE))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=max(20, int(round(1000 / fps))),
                   loop=0, optimize=False)
    return path


# ----------------------------------------------------------------------------------------------
# modes: shapes and Campbell diagrams
# ----------------------------------------------------------------------------------------------
def plot_mode_shapes(modes, path, which=None, amplitude: float | None = None, title: str | None = None) -> Path:
    """Mode shapes of a :class:`~gebeam.modal.ModalResult`, one panel each: the state the modes are
    about (grey) and the mode at its extremes (+- amplitude; complex modes: their real part at
    the phase of the largest entry), in the view of the model's two largest extents.  ``which``:
    mode indices from 0 (default the first six)."""
    ks = list(which if which is not None else range(min(modes.n_modes, 6)))
    ncol = min(3, len(ks))
    nrow = -(-len(ks) // ncol)
    fig = _figure((4.0 * ncol, 3.2 * nrow))
    for i, k in enumerate(ks):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        anim = modes.animation(k, amplitude)
        base = beam_curves(anim, 0)
        ext = np.nanmax(base, axis=0) - np.nanmin(base, axis=0)
        a, b = sorted(np.argsort(ext)[-2:])
        mid = anim.x.shape[0] // 2  # phase 1/2: the other extreme
        for step, style in ((0, "C0-"), (mid, "C3-")):
            c = beam_curves(anim, step)
            ax.plot(c[:, a], c[:, b], style, lw=1.5)
        anim.data["x"] = np.concatenate([modes.x[None], anim.data["x"]])  # the state itself first
        c = beam_curves(anim, 0)
        ax.plot(c[:, a], c[:, b], "-", color="0.6", lw=1)
        ax.set_aspect("equal", adjustable="datalim")
        f = modes.frequency_hz[k]
        z = modes.damping_ratio[k]
        label = "rigid body" if modes.rigid[k] else f"{f:.5g} Hz" + (f", zeta {z:.3g}" if abs(z) > 1e-9 else "")
        ax.set_title(f"mode {k + 1}: {label}", fontsize=9)
        ax.set_xlabel("xyz"[a])
        ax.set_ylabel("xyz"[b])
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_campbell(sweep, path, orders=(1, 2, 3, 4, 5, 6), title: str | None = None) -> Path:
    """A Campbell diagram of a :class:`~gebeam.modal_sweep.ModalSweep` over the rotation speed: the
    tracked frequencies (Hz) against the speed (rpm), with the 1P, 2P, ... lines; for a load sweep
    the frequencies and the damping ratios against the load factor, the instability marked."""
    p = np.asarray(sweep.parameter)
    f = sweep.frequency_hz
    if sweep.parameter_name == "rotation_speed":
        fig = _figure((7.0, 5.0))
        ax = fig.add_subplot(1, 1, 1)
        rpm = p * 60 / (2 * np.pi)
        for j in range(f.shape[1]):
            ax.plot(rpm, f[:, j], "o-", ms=3, label=f"mode {j + 1}")
        top = float(np.nanmax(f)) * 1.05 if f.size else 1.0
        for k in orders:
            line = k * p / (2 * np.pi)
            ax.plot(rpm, line, "--", color="0.5", lw=0.8)
            inside = line <= top
            if np.any(inside):
                i = int(np.nonzero(inside)[0][-1])
                ax.annotate(f"{k}P", (rpm[i], line[i]), fontsize=8, color="0.4")
        ax.set_ylim(0, top)
        ax.set_xlabel("rotation speed [rpm]")
        ax.set_ylabel("frequency [Hz]")
        ax.legend(fontsize=8)
        ax.set_title(title or "Campbell diagram")
        return _save(fig, path)
    fig = _figure((7.0, 6.0))
    ax, az = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for j in range(f.shape[1]):
        ax.plot(p, f[:, j], "o-", ms=3, label=f"mode {j + 1}")
        az.plot(p, sweep.damping_ratio[:, j], "o-", ms=3)
    if sweep.instability:
        for a in (ax, az):
            a.axvline(sweep.instability["parameter"], color="C3", lw=1)
        ax.annotate(f"{sweep.instability['kind']} at {sweep.instability['parameter']:.4g}",
                    (sweep.instability["parameter"], 0), color="C3", fontsize=9)
    ax.set_ylabel("frequency [Hz]")
    az.set_ylabel("damping ratio")
    az.set_xlabel("load factor")
    ax.legend(fontsize=8)
    ax.set_title(title or "modes along the load")
    return _save(fig, path)
