"""Figures of a parameter study's store (``gebeam plot STUDY.zarr``): outputs against one grid
parameter (lines), against two (heat maps), and a scatter matrix of parameters and outputs for
sampled designs (or grids of more than two parameters).  Time-history outputs are drawn as one
curve per case.  Failed cases (NaN) are left out of every panel.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .plot import _figure, _save

__all__ = ["plot_study", "study_outputs"]


def study_outputs(ds) -> list[str]:
    """The output variables of a study store, in the order of the study file."""
    if "outputs" in ds.attrs:
        return [k for k in list(ds.attrs["outputs"]) if k in ds.data_vars]
    skip = {"status", "message", "seconds", "newton_iterations"}
    return [k for k in ds.data_vars if k not in skip]


def _log_axis(ds, name):
    vals = np.asarray(ds[name].values, dtype=float)
    return "log" in str(ds[name].attrs.get("design", "")) and np.all(vals > 0)


def _label(ds, name):
    a = ds[name].attrs
    if "mode" in a:  # a frequency or a critical load
        return f"{name}\n({a['quantity']} of mode {a['mode']}" + (f", {a['units']})" if a.get("units") != "1" else ")")
    if "quantity" in a:
        what = a["quantity"] + (f" at {a['node']}" if a.get("node") else "")
        stat = a["stat"] + (f" t = {a['time']:g}" if a["stat"] == "at" else "")
        return f"{name}\n({stat} of {what})"
    if "key" not in a:
        return name
    keys = str(a["key"]).split(", ")
    return f"{name}\n({keys[0]}" + (f" and {len(keys) - 1} more)" if len(keys) > 1 else ")")


def plot_study(ds, path, outputs=None, title: str | None = None) -> Path:
    """Draw the outputs ``outputs`` (default: all) of the study store ``ds`` (an xarray Dataset)
    into ``path`` (PNG, SVG or PDF)."""
    names = list(outputs or study_outputs(ds))
    unknown = [n for n in names if n not in ds.data_vars]
    if unknown:
        raise KeyError(f"unknown output {unknown[0]!r}; the store has {', '.join(study_outputs(ds))}")
    attrs = dict(ds.attrs)
    ds = ds[names].where(ds["status"] == 1).assign(status=ds["status"])  # completed cases only
    ds.attrs.update(attrs)
    hist = [n for n in names if "time" in ds[n].dims]
    scalars = [n for n in names if n not in hist]
    params = list(ds.attrs.get("parameters") or [])
    grid = "case" not in ds["status"].dims
    title = title or ds.attrs.get("title", "")
    if scalars and grid and len(params) == 1:
        fig = _lines(ds, scalars, params[0], hist)
    elif scalars and grid and len(params) == 2:
        fig = _heat_maps(ds, scalars, params, hist)
    elif scalars:
        fig = _scatter_matrix(ds, scalars, params, hist)
    else:
        fig = _figure((7.0, 3.2 * len(hist)))
        axes = fig.subplots(len(hist), 1, squeeze=False)[:, 0]
        for ax, n in zip(axes, hist):
            _histories(ax, ds, n, params)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def _histories(ax, ds, name, params):
    da = ds[name]
    curves = da.values.reshape(-1, da.sizes["time"])
    colours = None
    if params:  # one value per case, in the order of the curves
        v = np.asarray(ds[params[0]].broadcast_like(da.isel(time=0)).values, dtype=float).reshape(-1)
        lo, hi = np.nanmin(v), np.nanmax(v)
        colours = (v - lo) / (hi - lo) if hi > lo else np.zeros_like(v)
    import matplotlib as mpl

    cmap = mpl.colormaps["viridis"]
    for k, c in enumerate(curves):
        if np.all(np.isnan(c)):
            continue
        ax.plot(ds["time"].values, c, color=cmap(colours[k]) if colours is not None else "C0", lw=0.8, alpha=0.8)
    ax.set_xlabel("time")
    ax.set_ylabel(_label(ds, name))
    if params:
        ax.set_title(f"one curve per case, coloured by {params[0]}", fontsize=9)
    ax.grid(alpha=0.3)


def _lines(ds, names, param, hist):
    n = len(names) + len(hist)
    cols = min(n, 2)
    rows = math.ceil(n / cols)
    fig = _figure((5.0 * cols, 3.4 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).reshape(-1)
    x = ds[param].values
    for ax, name in zip(axes, names):
        ax.plot(x, ds[name].values, "o-", ms=3)
        ax.set_xlabel(_label(ds, param))
        ax.set_ylabel(_label(ds, name))
        if _log_axis(ds, param):
            ax.set_xscale("log")
        ax.grid(alpha=0.3)
    for ax, name in zip(axes[len(names):], hist):
        _histories(ax, ds, name, [param])
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig


def _heat_maps(ds, names, params, hist):
    n = len(names) + len(hist)
    cols = min(n, 2)
    rows = math.ceil(n / cols)
    fig = _figure((5.4 * cols, 4.0 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).reshape(-1)
    py, px = params
    ds = ds.sortby([py, px])  # cell edges need monotonic axes
    for ax, name in zip(axes, names):
        z = np.ma.masked_invalid(ds[name].transpose(py, px).values)  # ds sorted by both axes (below)
        mesh = ax.pcolormesh(ds[px].values, ds[py].values, z, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=_label(ds, name))
        ax.set_xlabel(_label(ds, px))
        ax.set_ylabel(_label(ds, py))
        if _log_axis(ds, px):
            ax.set_xscale("log")
        if _log_axis(ds, py):
            ax.set_yscale("log")
    for ax, name in zip(axes[len(names):], hist):
        _histories(ax, ds, name, params)
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig


def _scatter_matrix(ds, names, params, hist):
    """Pairs of every parameter and output: scatter plots below the diagonal, histograms on it."""
    cols = list(params) + list(names)
    values = []
    for c in cols:
        da = ds[c]
        if "case" in ds["status"].dims:
            values.append(np.asarray(da.values, dtype=float).reshape(-1))
        else:  # a grid of more than two parameters: every case a point
            values.append(np.asarray(da.broadcast_like(ds["status"]).values, dtype=float).reshape(-1))
    ok = np.all([np.isfinite(v) for v in values], axis=0)
    k = len(cols)
    extra = 1 if hist else 0
    size = max(1.8, min(2.6, 12.0 / k))
    fig = _figure((size * k, size * (k + 1.4 * extra)))
    gs = fig.add_gridspec(k + extra, k, height_ratios=[1] * k + ([1.4] if hist else []))
    for i in range(k):
        for j in range(i + 1):
            ax = fig.add_subplot(gs[i, j])
            if i == j:
                ax.hist(values[i][ok], bins=min(30, max(5, int(np.sqrt(ok.sum())))), color="C0", alpha=0.8)
            else:
                ax.scatter(values[j][ok], values[i][ok], s=6, alpha=0.7)
            if i == k - 1:
                ax.set_xlabel(_label(ds, cols[j]), fontsize=8)
            else:
                ax.tick_params(labelbottom=False)
            if j == 0 and i > 0:
                ax.set_ylabel(_label(ds, cols[i]), fontsize=8)
            ax.tick_params(labelsize=7)
    if hist:
        sub = gs[k, :].subgridspec(1, len(hist))
        for m, name in enumerate(hist):
            _histories(fig.add_subplot(sub[0, m]), ds, name, params)
    return fig
