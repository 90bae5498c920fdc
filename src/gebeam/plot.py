"""Figures and animations of results (matplotlib, Agg backend; needs the ``plot`` extra).

matplotlib is imported only when a function here is called, so the core never needs it.

* :func:`plot_history` -- time histories of node quantities (ux, uy, angle_z, ...), several results
  overlaid (e.g. follower against dead load);
* :func:`plot_series` -- any curves over time (derived quantities such as a deflection in a rotating
  frame, energies);
* :func:`plot_energy`, :func:`plot_momentum` -- the energy balance and the momenta of a run;
* :func:`plot_snapshots` -- deformed shapes overlaid every ``every`` seconds, the beam drawn between
  its nodes with the element shape functions;
* :func:`animate` -- a GIF of the motion (2D for plane problems, 3D with the section triads).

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
           "plane_of", "beam_curves", "FIGURE_TYPES"]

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
    fig.savefig(path, dpi=100)
    return path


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
    from .results import QUANTITIES

    results = _as_list(result)
    qs = _quantities(quantities)
    for q in qs:
        if q not in QUANTITIES:
            raise KeyError(f"unknown quantity {q!r}; choose from {', '.join(QUANTITIES)}")
    if labels is not None and len(labels) != len(results):
        raise ValueError(f"{len(labels)} labels for {len(results)} results")
    styles = list(styles) if styles is not None else ["-", "--", "-.", ":"]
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
    t0 = t[0] if t_from is None else float(t_from)
    t1 = t[-1] if t_to is None else float(t_to)
    if every is None:
        return np.arange(t.size)[(t >= t0 - 1e-12) & (t <= t1 + 1e-12)]
    if not (np.isfinite(every) and every > 0):
        raise ValueError(f"every must be a positive time, got {every}")
    targets = np.arange(t0, t1 + 1e-9 * max(1.0, abs(t1)), every)
    idx = np.unique([int(np.argmin(np.abs(t - s))) for s in targets])
    return idx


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
    fig = _figure((7.0, 6.0))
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
            ax.plot(c[:, 0], c[:, 1], c[:, 2], color=col, lw=1.2)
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
        _equal_3d(ax, lo, hi)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(plane[0])
        ax.set_ylabel(plane[1])
        ax.grid(True, alpha=0.3)
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, label="time", shrink=0.8)
    every_txt = f"every {every:g}" if every is not None else "every stored step"
    ax.set_title(title or f"deformed shapes, {every_txt}, t = {t[idx[0]]:g} .. {t[idx[-1]]:g}")
    return _save(fig, path)


def _reference_curve(result):
    X = np.asarray(result.X)
    fake = type("R", (), {})()
    fake.x = X[None]
    fake.conn = result.conn
    return beam_curves(fake, 0)


def _equal_3d(ax, lo, hi):
    c = 0.5 * (lo + hi)
    r = 0.5 * float(np.max(hi - lo)) or 1.0
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))


# ----------------------------------------------------------------------------------------------
# animation
# ----------------------------------------------------------------------------------------------
def animate(result, path, fps: int = 15, every: float | None = None, plane: str | None = "auto",
            max_frames: int = 120, triads: bool = True, dpi: int = 80, title: str = "") -> Path:
    """Write an animation of the motion to ``path`` (.gif).

    Frames every ``every`` time units (default: evenly spread), at most ``max_frames``.  Plane
    problems (detected with :func:`plane_of`, or ``plane=``) are drawn in 2D with the nodes marked;
    spatial ones in 3D with the section triads t1 (red), t2 (green), t3 (blue) at the nodes.
    The frames are drawn on matplotlib's Agg canvas -- the still parts once, the moving ones per
    frame -- and written by Pillow, as matplotlib's PillowWriter does, only faster.
    """
    from PIL import Image

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix != ".gif":
        raise ValueError(f"{path}: unsupported animation type {suffix or '(none)'!r}; use .gif")
    if not (isinstance(fps, (int, np.integer)) and fps > 0):
        raise ValueError(f"fps must be a positive integer, got {fps!r}")
    t = np.asarray(result.t)
    if plane == "auto":
        plane = plane_of(result)
    idx = np.arange(t.size) if every is None else _steps_every(result, every)
    if idx.size > max_frames:
        idx = idx[np.unique(np.linspace(0, idx.size - 1, max_frames).round().astype(int))]
    lo, hi = _bounds(result, idx)
    size = float(np.max(hi - lo)) or 1.0
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if plane is None:
        figsize = (5.5, 5.0)
    else:
        i, j = _axes_of(plane)
        aspect = (hi[j] - lo[j] + 0.1 * size) / (hi[i] - lo[i] + 0.1 * size)
        figsize = (6.0, float(np.clip(6.0 * aspect + 0.8, 2.5, 7.0)))
    fig = Figure(figsize=figsize, dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    if plane is None:
        ax = fig.add_subplot(projection="3d")
        _equal_3d(ax, lo - 0.05 * size, hi + 0.05 * size)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
        (line,) = ax.plot([], [], [], "k", lw=2)
        R = np.asarray(result.rotation_matrices) if triads else None
        arrows = [ax.plot([], [], [], color=c, lw=1.0)[0] for c in ("tab:red", "tab:green", "tab:blue")]
        moving = [line] + (arrows if triads else [])
        label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)
    else:
        i, j = _axes_of(plane)
        ax = fig.add_subplot()
        pad = 0.05 * size
        ax.set_xlim(lo[i] - pad, hi[i] + pad)
        ax.set_ylim(lo[j] - pad, hi[j] + pad)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel(plane[0])
        ax.set_ylabel(plane[1])
        (line,) = ax.plot([], [], "k", lw=2)
        (dots,) = ax.plot([], [], "o", color="tab:blue", ms=3)
        moving = [line, dots]
        label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top")
    if title:
        ax.set_title(title)
    moving.append(label)
    for a in moving:
        a.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    X = np.asarray(result.X)
    scale = 0.8 * float(np.median([np.linalg.norm(X[c[:, -1]] - X[c[:, 0]], axis=1).mean() / (c.shape[1] - 1)
                                   for c in result.conn]))  # triad length: about a node spacing
    frames = []
    for k in idx:
        c = beam_curves(result, int(k))
        x = np.asarray(result.x[k])
        label.set_text(f"t = {t[k]:.4g}")
        if plane is None:
            line.set_data_3d(c[:, 0], c[:, 1], c[:, 2])
            if triads:
                for col, art in enumerate(arrows):
                    seg = np.stack([x, x + scale * R[k, :, :, col], np.full_like(x, np.nan)], axis=1)
                    seg = seg.reshape(-1, 3)
                    art.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        else:
            line.set_data(c[:, i], c[:, j])
            dots.set_data(x[:, i], x[:, j])
        canvas.restore_region(background)
        for a in moving:
            ax.draw_artist(a)
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()).quantize(colors=64, method=Image.Quantize.FASTOCTREE))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=max(20, int(round(1000 / fps))),
                   loop=0, optimize=False)
    return path
