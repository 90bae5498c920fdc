"""Figures of the built-in examples (the seed's figures and the checks that go with them).

Each function takes ``cases`` -- a dict ``label -> (model, analysis, result)`` in the order of the
example's cases -- and the output directory, writes its figures there and returns their paths.
Derived quantities (a deflection in a rotating frame, the time of a revolution) are computed by the
small public helpers below, which the tests use too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import plot

__all__ = ["chord_angle", "deep_arch_path", "revolution_time", "rotating_frame_deflection",
           "tip_deflection_hinge_frame", "FIGURES"]


def chord_angle(result, start="beam.start", end="beam.end"):
    """Unwrapped angle (about z, from its initial direction) of the chord from ``start`` to ``end``."""
    d = result.history(end, "x") - result.history(start, "x"), result.history(end, "y") - result.history(start, "y")
    ang = np.unwrap(np.arctan2(d[1], d[0]))
    return ang - ang[0]


def revolution_time(result, turns: float = 1.0, angle=None):
    """First stored time at which ``angle`` (default: the chord angle) has turned ``turns`` full
    revolutions either way; the last time if it never does."""
    a = chord_angle(result) if angle is None else np.asarray(angle)
    hit = np.nonzero(np.abs(a) >= 2.0 * np.pi * turns)[0]
    return float(result.t[hit[0]] if hit.size else result.t[-1])


def rotating_frame_deflection(result, psi, node="beam.end"):
    """Deflection of ``node`` normal to the line at angle ``psi(t)`` through the origin (the
    transverse tip deflection of a beam on a hub turned by psi): -sin(psi) x + cos(psi) y."""
    psi = np.asarray(psi)
    return -np.sin(psi) * result.history(node, "x") + np.cos(psi) * result.history(node, "y")


def tip_deflection_hinge_frame(result, hinge="beam.start", tip="beam.end"):
    """Tip deflection in the frame that turns with the hinge section: the component of
    ``x_tip - x_hinge`` along t1 x ... i.e. normal to the hinge tangent t3, in the plane (x-y)."""
    R = result.rotation_matrices[:, result.nodes(hinge)[0]]
    t3 = R[:, :, 2]
    n = np.stack([-t3[:, 1], t3[:, 0], np.zeros_like(t3[:, 0])], axis=1)  # z x t3
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    rel = result.x[:, result.nodes(tip)[0]] - result.x[:, result.nodes(hinge)[0]]
    return np.einsum("ti,ti->t", rel, n)


def _windows(model):
    out = []
    for d in model.damping:
        out += list(d.windows)
    return out


def _history_with_windows(res_list, labels, node, q, path, title, windows, ylabel):
    """A single-quantity history with the damping windows shaded."""
    fig = plot._figure()
    ax = fig.subplots()
    for k, (r, lab) in enumerate(zip(res_list, labels)):
        ax.plot(r.t, r.history(node, q), ["-", "--", "-."][k % 3], label=lab, lw=1.2)
    for j, (a, b) in enumerate(windows):
        ax.axvspan(a, b, color="tab:orange", alpha=0.15, label="damping on" if j == 0 else None)
    ax.set_xlabel("time")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return plot._save(fig, path)


# ----------------------------------------------------------------------------------------------
def p1_figures(cases, directory):
    d = Path(directory)
    (m05, _, r05), (_, a25, r25) = list(cases.values())[:2]
    lab05, lab25 = list(cases)[:2]
    win = _windows(m05)
    out = [
        _history_with_windows([r05, r25], [lab05, lab25], "beam.end", "uy", d / "p1_tip_displacement.png",
                              "P1: tip transverse displacement (seed Fig. 3)", win, "u_y at the tip"),
        _history_with_windows([r05, r25], [lab05, lab25], "beam.end", "vy", d / "p1_tip_velocity.png",
                              "P1: tip transverse velocity (seed Fig. 4a)", win, "v_y at the tip"),
        _history_with_windows([r05], [lab05], "beam.end", "ay", d / "p1_tip_acceleration_h0.05.png",
                              f"P1: tip transverse acceleration, {lab05} (seed Fig. 4b)", win, "a_y at the tip"),
        _history_with_windows([r25], [lab25], "beam.end", "ay", d / "p1_tip_acceleration_h0.25.png",
                              f"P1: tip transverse acceleration, {lab25} (seed Fig. 4c)", win, "a_y at the tip"),
    ]
    if len(cases) > 2:  # the seed's remark on unstable accelerations: generalised-alpha at h = 0.25
        (_, _, rga), labga = list(cases.values())[2], list(cases)[2]
        out.append(_history_with_windows([r25, rga], [f"Newmark, {lab25}", labga], "beam.end", "ay",
                                         d / "p1_tip_acceleration_h0.25_integrators.png",
                                         "P1: tip acceleration at h = 0.25, Newmark (seed Fig. 4c) and "
                                         "generalised-alpha", win, "a_y at the tip"))
        out.append(_history_with_windows([r05, rga], [f"Newmark, {lab05}", labga], "beam.end", "uy",
                                         d / "p1_tip_displacement_integrators.png",
                                         "P1: tip displacement, Newmark h = 0.05 and generalised-alpha "
                                         "h = 0.25", win, "u_y at the tip"))
    uy = r05.history("beam.end", "uy")
    t_max = float(r05.t[int(np.argmax(np.abs(uy)))])
    out.append(plot.plot_snapshots(r05, 0.25, d / "p1_shapes.png", plane="xy", t_to=t_max,
                                   title=f"P1: shapes up to the maximum deflection, t = {t_max:g} (seed Fig. 2d)"))
    out.append(plot.plot_energy(r05, d / "p1_energy.png", title=f"P1: energy, {lab05}"))
    return out


def p2_figures(cases, directory):
    d = Path(directory)
    (_, a, r), = cases.values()
    hinge = r.history("beam.start", "angle_z")
    t_rev = revolution_time(r, angle=hinge)
    out = [plot.plot_snapshots(r, 0.5, d / "p2_shapes_first_revolution.png", plane="xy", t_to=t_rev,
                               title=f"P2: shapes every 0.5 over the first revolution (t <= {t_rev:g}, seed Fig. 5b)")]
    out.append(plot.plot_series(r.t, {"hinge rotation": hinge}, d / "p2_hinge_rotation.png",
                                ylabel="rotation about z (rad)", title="P2: hinge rotation"))
    out.append(plot.plot_series(r.t, {"tip deflection": tip_deflection_hinge_frame(r)},
                                d / "p2_tip_deflection_rotating_frame.png", ylabel="deflection",
                                title="P2: tip deflection in the frame turning with the hinge"))
    out.append(plot.plot_energy(r, d / "p2_energy.png", title="P2: energy"))
    out.append(plot.plot_momentum(r, d / "p2_momentum.png", title="P2: momentum (angular: about the hinge)"))
    return out


def p3_figures(cases, directory):
    d = Path(directory)
    labels = list(cases)
    res = [c[2] for c in cases.values()]
    # the seed: dead load continuous, follower dashed
    styles = ["--" if "follower" in lab else "-" for lab in labels]
    out = [plot.plot_history(res, "beam.end", "uy", d / "p3_tip_vertical_displacement.png", labels=labels,
                             styles=styles, title="P3: tip vertical displacement (seed Fig. 6c)")]
    out.append(plot.plot_history(res, "beam.end", "x", d / "p3_tip_horizontal_position.png", labels=labels,
                                 styles=styles, title="P3: tip horizontal position (seed Fig. 7)"))
    for lab, r in zip(labels, res):
        out.append(plot.plot_energy(r, d / f"p3_energy_{lab.split()[0]}.png", title=f"P3: energy, {lab}"))
    return out


def _p4(prefix, fig_name, cases, directory):
    d = Path(directory)
    (_, a, r), = cases.values()
    t2 = revolution_time(r, turns=2.0)
    out = [plot.plot_snapshots(r, 0.5, d / f"{prefix}_shapes.png", plane="xy", t_to=t2,
                               title=f"{fig_name}: shapes every 0.5 (t <= {t2:g})")]
    out.append(plot.plot_energy(r, d / f"{prefix}_energy.png", title=f"{fig_name}: energy"))
    out.append(plot.plot_momentum(r, d / f"{prefix}_momentum.png", title=f"{fig_name}: momentum"))
    return out


def p4_figures(cases, directory):
    return _p4("p4", "P4, EI = 500, h = 0.1 (seed Fig. 9a)", cases, directory)


def p4_flexible_figures(cases, directory):
    return _p4("p4_flexible", "P4, EI = 250, h = 0.5 (seed Fig. 9b)", cases, directory)


def spaghetti_3d_figures(cases, directory):
    d = Path(directory)
    (_, a, r), = cases.values()
    out = [plot.plot_snapshots(r, 1.0, d / "spaghetti_3d_shapes.png", plane=None,
                               title="3D flying spaghetti: shapes every 1.0")]
    out.append(plot.plot_history(r, "beam.end", "x,y,z", d / "spaghetti_3d_end_position.png",
                                 title="3D flying spaghetti: position of the free end (0, 8, 0)"))
    out.append(plot.plot_energy(r, d / "spaghetti_3d_energy.png", title="3D flying spaghetti: energy"))
    out.append(plot.plot_momentum(r, d / "spaghetti_3d_momentum.png", title="3D flying spaghetti: momentum"))
    return out


def spin_up_figures(cases, directory):
    from .builders import spin_up_angle

    d = Path(directory)
    (_, a, r), = cases.values()
    psi = spin_up_angle(r.t)
    out = [plot.plot_series(r.t, {"tip deflection": rotating_frame_deflection(r, psi)},
                            d / "spin_up_tip_deflection.png", ylabel="transverse tip deflection",
                            title="Spin-up: tip deflection in the rotating frame")]
    out.append(plot.plot_series(r.t, {"hub angle (computed)": r.history("beam.start", "angle_z"),
                                      "psi(t)": psi}, d / "spin_up_hub_angle.png", ylabel="rad",
                                title="Spin-up: hub angle", styles=["-", ":"]))
    # the hub drives the beam through a prescribed rotation: its work is not a load's, so no balance
    out.append(plot.plot_series(r.t, {"kinetic": r.kinetic_energy, "strain": r.strain_energy},
                                d / "spin_up_energy.png", ylabel="energy", title="Spin-up: energy"))
    return out


def _path_shapes(result, path, title, n=9):
    """Deformed shapes at n points spread evenly along the path's arc length (the reference
    dashed), each labelled with its load factor."""
    fig = plot._figure((6.5, 5.5))
    ax = fig.subplots()
    arc = np.asarray(result.data["arc_length"])
    idx = np.unique([int(np.argmin(np.abs(arc - s))) for s in np.linspace(0, arc[-1], n)])
    cmap = plot_colors(len(idx))
    for c, k in zip(cmap, idx):
        xy = plot.beam_curves(result, int(k))  # NaN rows between elements
        ax.plot(xy[:, 0], xy[:, 1], "--" if k == 0 else "-", color=c, linewidth=1.5,
                label=f"load factor {result.data['load_factor'][k]:.3g}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="x-small")
    ax.set_title(title)
    return plot._save(fig, path)


def plot_colors(n):
    from matplotlib import colormaps

    return [colormaps["viridis"](x) for x in np.linspace(0.0, 0.9, n)]


def lees_frame_figures(cases, directory):
    d = Path(directory)
    (_, a, r), = cases.values()
    out = [plot.plot_path(r, "load", "uy,ux", d / "lees_frame_path.png",
                          title="Lee's frame: load factor against the loaded point's displacements")]
    out.append(plot.plot_modes(r, d / "lees_frame_critical_modes.png", title="Lee's frame: modes at the limit points"))
    out.append(_path_shapes(r, d / "lees_frame_shapes.png", "Lee's frame: shapes along the path"))
    return out


def buckled_column_figures(cases, directory):
    from scipy.special import ellipk

    d = Path(directory)
    (_, a, r), = cases.values()
    out = [plot.plot_path(r, "column.end", "uy,angle_z", d / "buckled_column_path.png",
                          title="Buckled column: load factor (P / P_Euler) against the tip's deflection and rotation")]
    after = np.arange(r.n_steps) > int(np.argmax(np.asarray(r.data["point_kind"]) == 2))
    alpha = np.abs(r.history("column.end", "angle_z"))
    exact = (2 / np.pi) ** 2 * ellipk(np.sin(alpha / 2) ** 2) ** 2
    out.append(plot.plot_series(alpha[after], {"computed": np.asarray(r.data["load_factor"])[after],
                                               "elastica (elliptic integrals)": exact[after]},
                                d / "buckled_column_elastica.png", ylabel="P / P_Euler",
                                xlabel="tip rotation (rad)", title="Buckled column: post-buckling path",
                                styles=["o", "-"]))
    out.append(_path_shapes(r, d / "buckled_column_shapes.png", "Buckled column: shapes along the path"))
    out.append(plot.plot_modes(r, d / "buckled_column_mode.png", title="Buckled column: the critical mode"))
    return out


def deep_arch_path(result, radius):
    """The deep arch's path as DaDeppo & Schmidt draw it: the load factor P R^2 / EI and the apex's
    deflections over R, down (-uy) and sideways towards the hinge (-ux); returns (load factor,
    down, sideways)."""
    return (np.asarray(result.data["load_factor"]), -result.history("apex", "uy") / radius,
            -result.history("apex", "ux") / radius)


def deep_arch_figures(cases, directory):
    from .published import DEEP_ARCH_HORIZONTAL, DEEP_ARCH_LIMIT_LOAD, DEEP_ARCH_VERTICAL

    d = Path(directory)
    (m, a, r), = cases.values()
    arch = m.beams[0]
    radius = float(np.linalg.norm(np.subtract(arch.start, arch.center)))
    lam, down, side = deep_arch_path(r, radius)
    limit = np.nonzero(np.asarray(r.data["point_kind"]) == 1)[0]
    fig = plot._figure((9.4, 4.6))
    axes = fig.subplots(1, 2, sharey=True)
    marker, colour, _ = plot._MARKERS["limit"]
    for ax, x, published, name in ((axes[0], down, DEEP_ARCH_VERTICAL, "down (-uy)"),
                                   (axes[1], side, DEEP_ARCH_HORIZONTAL, "towards the hinge (-ux)")):
        ax.plot(x, lam, "-", marker=".", markersize=3, label="gebeam, 20 quadratic elements")
        ax.plot(published[:, 0], published[:, 1], "s", color="k", markerfacecolor="none", markersize=5,
                label="DaDeppo & Schmidt 1975")
        for j, k in enumerate(limit):
            ax.plot(x[k], lam[k], marker, color=colour, markersize=9, markerfacecolor="none", markeredgewidth=2,
                    label="limit points" if j == 0 else None)
            ax.annotate(f"{lam[k]:.4g}", (x[k], lam[k]), textcoords="offset points", xytext=(6, 4 if lam[k] > 0
                                                                                            else -12), fontsize="small")
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        ax.set_xlabel(f"apex deflection {name} / R")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("load factor P R$^2$ / EI")
    axes[1].legend(loc="upper left", fontsize="small")  # the empty corner of the sideways panel
    top = lam[limit[0]] if limit.size else float("nan")
    fig.suptitle(f"Deep arch (R = {radius:g}, 215 deg, clamped-hinged): limit load {top:.4f}, "
                 f"published {DEEP_ARCH_LIMIT_LOAD:g}")
    out = [plot._save(fig, d / "deep_arch_path.png")]
    out.append(_path_shapes(r, d / "deep_arch_shapes.png", "Deep arch: shapes along the path", n=10))
    out.append(plot.plot_modes(r, d / "deep_arch_critical_modes.png", title="Deep arch: modes at the limit points"))
    return out


FIGURES = {
    "p1_damped_cantilever": p1_figures,
    "p2_robot_arm": p2_figures,
    "p3_follower_vs_dead": p3_figures,
    "p4_flying_beam": p4_figures,
    "p4_flying_beam_flexible": p4_flexible_figures,
    "flying_spaghetti_3d": spaghetti_3d_figures,
    "spin_up": spin_up_figures,
    "lees_frame": lees_frame_figures,
    "buckled_column": buckled_column_figures,
    "deep_arch": deep_arch_figures,
}
