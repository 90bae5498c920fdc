"""The built-in examples: each runs through :func:`gebeam.examples.run_example` (shortened with
overrides where the full run is long), its results file, figures and animation are written and valid,
and its physics is checked against the impulse of its loads, conservation laws or its design data."""

from __future__ import annotations

import numpy as np
import PIL.Image as PIL  # pillow is in the test extra: a missing one fails, never skips
import pytest

import gebeam as gb
from gebeam import plot
from gebeam.examples import EXAMPLES, load_case, run_cases, run_example
from gebeam.examples.builders import BUILDERS, SPIN_T, spin_up_angle
from gebeam.examples.figures import chord_angle, revolution_time, rotating_frame_deflection
from gebeam.examples.generate import model_text
from gebeam.examples.published import DEEP_ARCH_HORIZONTAL, DEEP_ARCH_LIMIT_LOAD, DEEP_ARCH_VERTICAL
from gebeam.io.hdf5 import load_results

# the short runs of the test suite: name -> overrides applied to every case
SHORT = {
    "p1_damped_cantilever": ["analysis.t_end=16"],  # undamped, damped [6, 12], undamped again
    "p2_robot_arm": ["analysis.t_end=3.5"],  # the pulse and one second of free rotation
    "p3_follower_vs_dead": ["analysis.t_end=3"],  # the first load cycle (period pi)
    "p4_flying_beam": ["analysis.t_end=6"],
    "p4_flying_beam_flexible": [],  # full run: 20 steps
    "flying_spaghetti_3d": ["analysis.t_end=7"],  # the pulse ends at 5
    "spin_up": ["analysis.t_end=18"],  # spin-up to T = 15 and 3 s at full speed
    "lees_frame": ["analysis.path.stop_value=-52"],  # just over the first limit point
    "buckled_column": ["analysis.path.max_load_factor=1.3"],  # the bifurcation and the start of the elastica
    "deep_arch": [],  # full run: 68 path steps, through both limit points
}

# examples whose animation is drawn here too (one plane, one spatial; the others' GIFs are the
# same code); the whole pipeline with its HDF5 results is run by test_run_example_writes_everything
# (and P3's, which draws its two cases together)
ANIMATED = {"p4_flying_beam_flexible", "flying_spaghetti_3d", "p3_follower_vs_dead"}

_RUNS: dict = {}
_FIGURES: dict = {}  # name -> {file name: the matplotlib Figure as saved}


def _run(name, tmp_path_factory):
    """Run the example once per session and draw its figures; returns (figure paths,
    {case label: Result}). The figures themselves are kept in _FIGURES, as saved (the real
    gebeam.plot._save writes each file; the wrapper only keeps the Figure it was given)."""
    if name not in _RUNS:
        cases = run_cases(name, SHORT[name])
        d = tmp_path_factory.mktemp(name)
        ex = EXAMPLES[name]
        saved, save = {}, plot._save

        def keep(fig, path):
            out = save(fig, path)
            saved[out.name] = fig
            return out

        plot._save = keep
        try:
            paths = ex.figures(cases, d)
        finally:
            plot._save = save
        if name in ANIMATED:
            paths.append(ex.animate(cases, d / f"{name}.gif"))
        _RUNS[name] = (paths, {label: c[2] for label, c in cases.items()})
        _FIGURES[name] = saved
    return _RUNS[name]


def _model(name, k=0):
    return load_case(EXAMPLES[name].cases[k], SHORT[name])


def test_registry_and_descriptions():
    assert set(EXAMPLES) == set(SHORT)
    for name, ex in EXAMPLES.items():
        assert ex.name == name
        assert ex.description and "\n" not in ex.description
        assert ex.model_file.is_file() and ex.model_file.suffix == ".toml"


@pytest.mark.parametrize("stem", sorted(BUILDERS))
def test_shipped_model_files_are_the_builders(stem):
    """The shipped file loads to exactly the builder's model and analysis (if this fails after a
    change of a builder or of the format: python -m gebeam.examples.generate), and carries the
    example's notes (data, sources, the project's choices) as its header."""
    from gebeam.io.model_file import load_model

    path = EXAMPLES_DIR() / f"{stem}.toml"
    assert path.read_text(encoding="utf-8").startswith(model_text(stem).split("#\n# gebeam model file")[0])
    model, analysis = BUILDERS[stem]()
    m2, a2 = load_model(path)
    assert (m2, a2) == (model, analysis)


def EXAMPLES_DIR():
    from gebeam.examples import MODEL_DIR

    return MODEL_DIR


def test_file_and_builder_results_identical():
    """The model file and the Python builder give bit-identical results (a short P1 run)."""
    model, analysis = BUILDERS["p1_damped_cantilever"]()
    analysis.t_end = 1.0
    r1 = gb.run(model, analysis)
    r2 = gb.run(*load_case(EXAMPLES["p1_damped_cantilever"].cases[0], ["analysis.t_end=1.0"]))
    for key in ("x", "q", "v", "a", "kinetic_energy", "strain_energy"):
        assert np.array_equal(getattr(r1, key), getattr(r2, key)), key


@pytest.mark.parametrize("name", list(SHORT))
def test_outputs_are_valid(name, tmp_path_factory):
    paths, res = _run(name, tmp_path_factory)
    figures = [p for p in paths if p.suffix in (".png", ".gif")]
    assert len(figures) == len(paths) and sum(p.suffix == ".png" for p in figures) >= 3
    assert any(p.suffix == ".gif" for p in figures) == (name in ANIMATED)
    for p in figures:
        assert p.stat().st_size > 1000
        with PIL.open(p) as im:
            im.verify()
        with PIL.open(p) as im:
            assert min(im.size) >= 100
            if p.suffix == ".gif":
                assert im.n_frames >= 5
    # each run went somewhere: time advanced, or a path took steps (its t, the load factor, may end below 0)
    assert all(r.t[-1] > 0 if r.info["analysis"] == "dynamic" else len(r.t) > 2 for r in res.values())
    # no converged step of a shipped example is taken for a spurious root (gebeam.solver.StepCheck;
    # the full-length runs: python benchmarks/step_check.py)
    # (time stepping only: the path-following examples adapt their arc length by design)
    assert all(r.info["rejected_steps"] == 0 and r.info["step_cuts"] == 0 for r in res.values()
               if r.info["analysis"] == "dynamic")


def test_run_example_writes_everything(tmp_path):
    """The whole pipeline (what ``gebeam example NAME --run`` does): HDF5 results that load back
    equal to an in-memory run, figures, animation; a second run refuses to overwrite them."""
    ov = ["analysis.t_end=2.0"]
    paths = run_example("p4_flying_beam_flexible", tmp_path, ov)
    names = [p.name for p in paths]
    assert names[0] == "p4_flying_beam_flexible.h5" and names[-1] == "p4_flying_beam_flexible.gif"
    stored = load_results(tmp_path / names[0])
    assert stored.status == "completed"
    (_, _, mem), = run_cases("p4_flying_beam_flexible", ov).values()
    assert np.array_equal(stored.x, mem.x) and np.array_equal(stored.linear_momentum, mem.linear_momentum)
    for p in paths[1:]:
        with PIL.open(p) as im:
            im.verify()
    with pytest.raises(FileExistsError, match="never overwritten"):
        run_example("p4_flying_beam_flexible", tmp_path, ov, animation=False)


def test_unknown_example():
    with pytest.raises(KeyError, match="did you mean 'p2_robot_arm'"):
        run_example("p2_robot_ram", ".")


# ----------------------------------------------------------------------------------------------
# physics
# ----------------------------------------------------------------------------------------------
def _peaks(t, y):
    """Times and values of the local extrema of |y| (sampled)."""
    a = np.abs(y)
    k = np.nonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]))[0] + 1
    return t[k], a[k]


def test_p1_design_and_damping_windows(tmp_path_factory):
    _, res = _run("p1_damped_cantilever", tmp_path_factory)
    model, _ = _model("p1_damped_cantilever")
    L = 10.0
    for label, r in res.items():
        uy = r.history("beam.end", "uy")
        k = int(np.argmax(uy))
        # the design (references.md): tip deflection >= 30% of L with its maximum near t = 2.25
        assert uy[k] >= 0.3 * L
        assert abs(r.t[k] - 2.25) <= 0.25 + 1e-9, label  # within one step of the coarse run
        tp, ap = _peaks(r.t, uy)
        free1 = ap[(tp > 2.0) & (tp < 6.0)]
        free2 = ap[(tp > 12.0)]
        assert free1.size >= 2 and free2.size >= 1
        # where damping is off the envelope stays: the sampled peaks differ by the sampling error
        # A (1 - cos(omega h / 2)) < 2% for h <= 0.25, omega ~ 1.3, plus a little modal exchange
        assert np.ptp(free1) <= 0.02 * free1.max(), (label, free1)
        if free2.size >= 2:
            assert np.ptp(free2) <= 0.02 * free2.max(), (label, free2)
        # where it is on it decays: over 6 s with mu = 0.25 the amplitude falls by ~exp(-mu 6 / 2) = 0.47
        assert free2.max() <= 0.6 * free1.min(), (label, free1, free2)
        if "generalised-alpha" in label:
            continue  # numerically dissipative by design: its energy is checked below
        # energy: constant (to the scheme's energy error) with damping off, decreasing with it on;
        # E + dissipated = work of the load throughout
        E = r.kinetic_energy + r.strain_energy
        W = r.external_work - r.damping_work
        assert np.max(np.abs(E - W)) <= 2e-2 * W.max()
        # (a step ending inside a window is damped: the last undamped state is before t = 6, the
        # first undamped step after the window ends after t = 12)
        i2, i6, i12 = r.at(2.5), int(np.searchsorted(r.t, 6.0)) - 1, int(np.searchsorted(r.t, 12.0, "right"))
        # bound 1%: Newmark on SO(3) is not energy conserving; measured 0.5% at h = 0.25
        assert abs(E[i6] - E[i2]) <= 1e-2 * E[i2]
        assert E[i12] < 0.4 * E[i6]
        assert abs(E[-1] - E[i12]) <= 1e-2 * E[i12]
    win = model.damping[0].windows
    assert win == [(6.0, 12.0), (18.0, 24.0)]


def test_p2_angular_momentum_is_the_hinge_impulse(tmp_path_factory):
    _, res = _run("p2_robot_arm", tmp_path_factory)
    (r,) = res.values()
    model, analysis = _model("p2_robot_arm")
    h = analysis.dt
    after = r.t > 2.5 + 1e-9
    J = r.angular_momentum[after, 2]  # about the origin = the hinge
    # the hinge reaction has no moment about the hinge: J = the applied angular impulse, 80 * 2.5 =
    # 200 for the continuous pulse (the issue asks 1%), 80 (2.5 + h/2) as the trapezoidal rule samples
    # the closed pulse [0, 2.5]; Newmark on SO(3) keeps J to ~1e-5 here (rotational part O(h^2))
    assert np.all(np.abs(J - 200.0) <= 0.01 * 200.0)
    assert np.all(np.abs(J - 80.0 * (2.5 + h / 2)) <= 1e-4 * 200.0)
    assert np.allclose(r.linear_momentum[:, 2], 0.0) and np.allclose(r.angular_momentum[:, :2], 0.0)


def test_p3_follower_moves_the_tip_further(tmp_path_factory):
    _, res = _run("p3_follower_vs_dead", tmp_path_factory)
    fol, dead = res["follower load"], res["dead load"]
    ux_f, ux_d = fol.history("beam.end", "ux"), dead.history("beam.end", "ux")
    # the seed's Fig. 7 and references.md: the follower load gives the larger horizontal displacement
    assert np.max(np.abs(ux_f)) > 1.1 * np.max(np.abs(ux_d))
    # both bend the same way first, by about w/L ~ 0.3-0.5 (quasi-static 0.31/0.33 at F0, plus
    # dynamic amplification, the load period pi being 2.2 times the first period 1.42)
    for r in (fol, dead):
        uy = r.history("beam.end", "uy")
        assert 0.2 * 10 < np.max(uy) < 0.7 * 10
        E = r.kinetic_energy + r.strain_energy
        assert np.max(np.abs(E - r.external_work)) <= 1e-2 * np.max(E)


def _com(result, model):
    m = model.discretize().m_node  # row sums of the consistent mass: exact weights of the centroid
    return np.einsum("n,tnk->tk", m, result.x) / m.sum(), m.sum()


@pytest.mark.parametrize("name", ["p4_flying_beam", "p4_flying_beam_flexible"])
def test_p4_momentum_is_the_sampled_impulse(name, tmp_path_factory):
    _, res = _run(name, tmp_path_factory)
    (r,) = res.values()
    model, analysis = _model(name)
    h = analysis.dt
    after = r.t > 2.5 + 1e-9
    # the closed pulse [0, 2.5] with a step landing on 2.5: the trapezoidal rule applies 8 (2.5 + h/2)
    impulse = 8.0 * (2.5 + h / 2)
    # Newmark conserves linear momentum exactly up to the Newton residual (rtol 1e-9 of the force scale)
    assert np.allclose(r.linear_momentum[after, 0], impulse, rtol=0, atol=1e-7 * impulse)
    assert np.allclose(r.linear_momentum[after, 1:], 0.0, atol=1e-7 * impulse)
    c, mass = _com(r, model)
    t = r.t[after]
    v = np.diff(c[after, 0]) / np.diff(t)
    # centre of mass velocity: p / m = 2.0 + 0.4 h; the centroid moves exactly at p/m with Newmark's
    # trapezoidal update of the positions (x1 - x0 = h (v0 + v1) / 2)
    assert np.allclose(v, impulse / mass, rtol=1e-7)
    assert impulse / mass == pytest.approx(2.0, abs=0.21)
    # angular momentum constant after the pulse: Newmark on SO(3) keeps it to O(h^2) only; measured
    # 0.2% at h = 0.1 (bound 1%), and at the seed's coarse h = 0.5 (omega h = 1.8 for the first
    # bending mode) it oscillates by up to 15% about its mean (bound 20%)
    J = r.angular_momentum[after, 2]
    assert np.ptp(J) <= (0.01 if h <= 0.1 else 0.2) * abs(J).max()
    # energy: equals the work of the pulse, with a bounded drift (Newmark on SO(3) is not energy
    # conserving): measured 0.3% at h = 0.1 (bound 1%); at the coarse h = 0.5 it swings by up to 17%
    # before it blows up after t = 10 (bound 20%: this pins the seed's coarse run, not accuracy)
    E = r.kinetic_energy + r.strain_energy
    W = r.external_work[after]
    assert np.allclose(W, W[0])
    assert np.max(np.abs(E[after] - W[0])) <= (0.01 if h <= 0.1 else 0.2) * W[0]


def test_p4_two_revolutions_in_full_run():
    """Full P4 (EI = 500, h = 0.1, 225 steps): the chord turns two revolutions (clockwise: the
    moment about -z outweighs the force's moment 32 about the centroid) within the file's t_end."""
    model, analysis = load_case(EXAMPLES["p4_flying_beam"].cases[0])
    r = gb.run(model, analysis)
    ang = chord_angle(r)
    assert ang[-1] < -4 * np.pi
    assert revolution_time(r, 2.0) < analysis.t_end
    E = r.kinetic_energy + r.strain_energy
    assert np.max(np.abs(E[r.t > 2.6] - r.external_work[-1])) <= 1e-2 * r.external_work[-1]


def test_spaghetti_3d_momentum(tmp_path_factory):
    _, res = _run("flying_spaghetti_3d", tmp_path_factory)
    (r,) = res.values()
    after = r.t > 5.0 + 1e-9
    # hat pulse of force 20 along x: impulse 20 * 2.5 = 50, sampled exactly by the trapezoidal rule
    # (the hat is piecewise linear with its kinks on step times)
    assert np.allclose(r.linear_momentum[after], [50.0, 0.0, 0.0], atol=1e-6 * 50)
    J = r.angular_momentum[after]
    assert np.max(np.abs(J - J[0])) <= 5e-3 * np.linalg.norm(J[0])
    assert np.linalg.norm(J[0, :2]) > 0.1 * np.linalg.norm(J[0])  # it is a spatial motion
    E = r.kinetic_energy + r.strain_energy
    assert np.max(np.abs(E[after] - r.external_work[after])) <= 5e-3 * E[after].max()


def test_spin_up_tip_follows_the_hub(tmp_path_factory):
    _, res = _run("spin_up", tmp_path_factory)
    (r,) = res.values()
    psi = spin_up_angle(r.t)
    hub = r.history("beam.start", "angle_z")
    # the hub follows psi(t) exactly: the model file gives it as a formula (an expression amplitude);
    # what is left is the round-off of the angle taken from the hub's quaternion, eps times the angle
    # (up to 42 rad; measured 1.8e-15)
    assert np.max(np.abs(hub - psi)) <= 1e-12
    d = rotating_frame_deflection(r, psi)
    L = 10.0
    # while the hub accelerates harder and harder (psi'' grows up to t = T/2) the tip lags (negative
    # deflection); quasi-static estimate of the largest lag with the peak angular acceleration 2W/T
    # (no centrifugal stiffening): 11 q0 L^4 / (120 EI), q0 = rhoA L 2W/T -> 0.42; the computed lag
    # is within a factor 2 of it
    lagging = (r.t > 0.5) & (r.t <= SPIN_T / 2)
    assert np.all(d[lagging] < 0)
    q0 = 1.2 * L * 2 * 4.0 / SPIN_T
    est = 11 * q0 * L**4 / (120 * 1.4e4)
    assert 0.5 * est < -d.min() < 2.0 * est
    # after the spin-up the tip follows the hub: the deflection stays small and bounded
    late = r.t >= SPIN_T + 0.5
    assert np.max(np.abs(d[late])) <= 1e-3 * L


def test_spin_up_formula_moves_the_beam_as_the_table_did(tmp_path_factory):
    """The spin-up's hub angle was a table of 301 values every 0.05 s (linear in between); it is now
    the formula itself.  The motion is the same: the table's hub angle differs from the closed form by
    its interpolation error, at most dk^2/8 max psi'' = 0.05^2/8 * 2W/T = 1.7e-4 rad (measured 1.6e-4),
    and the tip, which follows the hub with a small elastic lag, by at most L times that (measured
    1.2e-3 against 1.7e-3)."""
    import dataclasses

    from gebeam.amplitudes import Expression, Table

    _, res = _run("spin_up", tmp_path_factory)
    (new,) = res.values()
    model, analysis = load_case(EXAMPLES["spin_up"].cases[0], SHORT["spin_up"])
    psi = model.prescribed[0].amplitude
    assert isinstance(psi, Expression)
    tk = np.r_[np.linspace(0.0, SPIN_T, 301), SPIN_T + 1000.0]  # the table the example had
    table = Table(t=tuple(tk), value=tuple(np.round(spin_up_angle(tk), 12)))
    bound = 0.05**2 / 8 * 2 * 4.0 / SPIN_T
    t = np.linspace(0.0, 18.0, 36001)
    assert np.max(np.abs(np.array([table(x) for x in t]) - psi(t))) <= bound
    old = gb.run(dataclasses.replace(model, prescribed=[dataclasses.replace(model.prescribed[0], amplitude=table)]),
                 analysis)
    assert np.array_equal(old.t, new.t)
    hub_old = old.history("beam.start", "angle_z")
    assert np.max(np.abs(hub_old - spin_up_angle(old.t))) <= bound
    tip = np.hypot(*(new.history("beam.end", q) - old.history("beam.end", q) for q in ("ux", "uy")))
    assert np.max(tip) <= 10.0 * bound


def test_p1_generalized_alpha_case_smooths_the_acceleration(tmp_path_factory):
    """The seed's Fig. 4c (Newmark, h = 0.25) has a noisy tip acceleration; generalised-alpha
    (rho_inf = 0.5) at the same step is smooth, with the same displacement.  Measure: the fraction
    of the acceleration's spectral energy above half the Nyquist frequency after the pulse
    (tests/test_integrators.py measured 4.4% for Newmark and 0.4% here on the full run; bound:
    a factor 3 between them).  Displacement over the first 6 s: within 10% of the peak of the
    h = 0.05 run (the first mode's phase error of a second-order scheme at h = 0.25, measured 7%)."""
    _, res = _run("p1_damped_cantilever", tmp_path_factory)
    r05, r25, rga = res.values()

    def hf(r):
        t, a = r.t[r.t >= 2.0], r.history("beam.end", "ay")[r.t >= 2.0]
        spec = np.abs(np.fft.rfft(a - a.mean())) ** 2
        w = 2 * np.pi * np.fft.rfftfreq(t.size, t[1] - t[0])
        return spec[w > np.pi / (2 * 0.25)].sum() / spec.sum()

    assert hf(rga) < hf(r25) / 3
    early = rga.t <= 6.0  # before the phase error of the coarse step accumulates
    u05 = np.interp(rga.t, r05.t, r05.history("beam.end", "uy"))
    assert np.max(np.abs(rga.history("beam.end", "uy") - u05)[early]) <= 0.1 * np.max(np.abs(u05))
    # numerical dissipation removes energy and adds none: E + damping work stays below the work of
    # the pulse (the physical energy is not the scheme's Lyapunov function: it oscillates by the
    # truncation error, measured 0.15%; bound 1%)
    E = rga.kinetic_energy + rga.strain_energy + rga.damping_work
    assert np.max(E) <= 1.01 * np.max(rga.external_work)


@pytest.mark.parametrize("integrator", ["generalized_alpha", "energy_momentum"])
def test_every_example_runs_with_any_integrator_by_one_override(integrator):
    """`--set analysis.integrator=X` on any shipped model file (whose [analysis.integrator_parameters]
    are Newmark's): a few steps of every case run, with X and its defaults."""
    for name, ex in EXAMPLES.items():
        for case in ex.cases:
            model, analysis = load_case(case, [f"analysis.integrator={integrator}"])
            assert analysis.integrator.name == integrator
            dt = analysis.dt
            r = gb.run(model, gb.Analysis(t_end=3 * dt, dt=dt, integrator=analysis.integrator, sections=False))
            assert r.n_steps == 4 and np.all(np.isfinite(r.x)), (name, case.label)


# ----------------------------------------------------------------------------------------------
# figures a reader can trust at a glance
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(SHORT))
def test_titles_fit_and_legends_leave_the_curves_clear(name, tmp_path_factory):
    """Every title lies inside its figure (P1's integrator comparison was cut off), and no legend
    lies over a data line (P4 flexible's energy legend covered the curves)."""
    _run(name, tmp_path_factory)
    figures = _FIGURES[name]
    assert len(figures) >= 3
    for file, fig in figures.items():
        renderer = fig.canvas.get_renderer()
        fig.draw_without_rendering()
        for text in plot._titles(fig):
            box = text.get_window_extent(renderer)
            # a pixel of slack: text extents are rounded to the pixel grid
            assert box.x0 >= -1 and box.x1 <= fig.bbox.width + 1, (file, text.get_text())
            assert box.y0 >= -1 and box.y1 <= fig.bbox.height + 1, (file, text.get_text())
        for ax in fig.axes:
            assert not plot.legend_covers_lines(ax, renderer), (file, ax.get_title())


def test_spaghetti_shapes_in_a_tight_box_at_one_scale(tmp_path_factory):
    """The 3D shapes: limits tight around the drawn beam on every axis (not a 60-unit cube around a
    beam of 10) and one scale on every axis (box sides proportional to the limits)."""
    _run("flying_spaghetti_3d", tmp_path_factory)
    fig = _FIGURES["flying_spaghetti_3d"]["spaghetti_3d_shapes.png"]
    ax = next(a for a in fig.axes if a.name == "3d")
    pts = np.concatenate([np.column_stack(ln.get_data_3d()) for ln in ax.lines])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = float(np.max(hi - lo))
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    span = lims[:, 1] - lims[:, 0]
    assert np.all(lims[:, 0] <= lo) and np.all(lims[:, 1] >= hi)  # nothing cut off
    # at most the margin (4% of the largest extent each side) beyond the data, or the 20% floor of a
    # flat extent: what _tight_3d promises
    assert np.all(span <= np.maximum(hi - lo, 0.2 * size) + 0.08 * size + 1e-9), (span, hi - lo)
    aspect = np.asarray(ax.get_box_aspect())
    assert np.allclose(aspect / aspect.max(), span / span.max(), rtol=1e-6)


def test_spaghetti_animation_follows_the_beam_with_readable_triads(tmp_path_factory):
    """The flight spans about 60 units, six beam lengths: the animation's view follows the beam, a
    window of about the beam's size, and every frame's beam lies inside it."""
    _, runs = _run("flying_spaghetti_3d", tmp_path_factory)
    (r,) = runs.values()
    ex = EXAMPLES["flying_spaghetti_3d"]
    idx = plot.frame_steps(r, ex.animation_every)
    curves = [plot.beam_curves(r, int(k)) for k in idx]
    curves = [c[np.all(np.isfinite(c), axis=1)] for c in curves]
    extent = max(float(np.max(c.max(axis=0) - c.min(axis=0))) for c in curves)
    flight = np.ptp(np.concatenate(curves), axis=0).max()
    assert flight > 2.0 * extent  # the case where a fixed view makes the beam tiny
    view = plot.animation_view([r], [idx])
    assert view["follow"]
    window = view["hi"] - view["lo"]
    assert window.max() <= 1.2 * extent  # the window is the beam's size (+ 8% margins) ...
    for c, centre in zip(curves, view["centres"]):  # ... and each frame's beam is inside it
        assert np.all(c - centre >= view["lo"] - 1e-9) and np.all(c - centre <= view["hi"] + 1e-9)
    assert view["triad"] >= 0.05 * window.max()  # a triad is at least a twentieth of the view


@pytest.mark.parametrize("name", sorted(SHORT))
def test_animation_turns_at_most_0_4_rad_a_frame(name, tmp_path_factory):
    """No section turns more than 0.4 rad between two frames of an example's animation (the spin-up
    turned about 1 rad a frame) unless every stored step is drawn; frames stay evenly spaced."""
    _, runs = _run(name, tmp_path_factory)
    ex = EXAMPLES[name]
    r = list(runs.values())[ex.animate_cases[0]]
    opts = {k: v for k, v in ex.animation_options.items() if k in ("t_from", "t_to", "max_frames")}
    idx = plot.frame_steps(r, ex.animation_every, **opts)
    turn = plot.turn_between(r, idx[:-1], idx[1:]).max(axis=1)
    # frames are stored steps: where those are coarser than the bound (P4 flexible, h = 0.5) every
    # stored step is drawn, and no finer motion is made up between them
    assert turn.max() <= 0.4 + 1e-12 or np.all(np.diff(idx) == 1)
    if r.info.get("analysis") == "path":  # t is the load factor, not time: a uniform stride of points
        assert len(set(np.diff(idx)[:-1].tolist())) <= 1
    else:
        dt = np.diff(r.t[idx])
        assert np.ptp(dt[:-1]) <= 1e-9 * max(1.0, r.t[-1])  # a uniform stride (the last may be shorter)
    if name == "spin_up":  # the defect this guards against: every 0.2 s, thinned to 120 frames
        old = plot.frame_steps(r, ex.animation_every, max_turn=None)
        assert plot.turn_between(r, old[:-1], old[1:]).max() > 0.7


def test_p3_animation_shows_follower_and_dead(tmp_path_factory):
    """The P3 GIF, titled follower against dead, draws both: in a frame mid-run, hundreds of
    pixels of each case's colour (a legend's handle is a few dozen)."""
    paths, _ = _run("p3_follower_vs_dead", tmp_path_factory)
    gif = next(p for p in paths if p.suffix == ".gif")
    with PIL.open(gif) as im:
        im.seek(im.n_frames // 2)
        rgb = np.asarray(im.convert("RGB")).astype(int)
    for colour in ((31, 119, 180), (255, 127, 14)):  # tab:blue (follower), tab:orange (dead)
        near = np.abs(rgb - np.array(colour)).sum(axis=2) < 60  # the GIF's palette is 64 colours
        assert near.sum() > 200, colour


def test_lees_frame_example_limit_load(tmp_path_factory):
    """The example's path over Lee's frame's limit load, 18.5 EI/L^2 = 1.85 published (0.5%: see
    tests/test_stability.py), located as a limit point."""
    _, res = _run("lees_frame", tmp_path_factory)
    (r,) = res.values()
    (cp,) = r.info["critical_points"]
    assert cp.kind == "limit" and cp.load_factor == pytest.approx(1.85, rel=5e-3)


def test_buckled_column_example_bifurcation(tmp_path_factory):
    """The example's column bifurcates at its Euler load (2e-5: 8 quadratic elements, see
    tests/test_stability.py) and leaves the straight path."""
    _, res = _run("buckled_column", tmp_path_factory)
    (r,) = res.values()
    (cp,) = r.info["critical_points"]
    assert cp.kind == "bifurcation" and cp.load_factor == pytest.approx(1.0, abs=2e-5)
    assert abs(r.history("column.end", "uy")[-1]) > 0.3  # buckled: the tip has moved sideways


def test_deep_arch_example_limit_load_and_figures(tmp_path_factory):
    """DaDeppo & Schmidt's deep arch: the example's path passes the limit load, 8.97 EI/R^2 published
    (0.2%: the published value's three digits and this mesh's 2.7e-4, see
    test_snap_through_of_the_deep_arch in tests/test_stability.py), snaps through to a second limit
    point below zero and stops with the apex 1.3 R down.  Its figures are written, the path figure
    with the published points drawn over the computed curves (the same points the stability test
    measures the path against), and its animation draws every point of the path: a path's t is
    its load factor, which turns back, so frames are not picked by t."""
    paths, res = _run("deep_arch", tmp_path_factory)
    (r,) = res.values()
    assert r.info["stop"] == "uy of apex reached -130"
    top, bottom = r.info["critical_points"]
    assert top.kind == "limit" and bottom.kind == "limit"
    assert top.load_factor == pytest.approx(DEEP_ARCH_LIMIT_LOAD, rel=2e-3)
    assert bottom.load_factor < 0.0 and bottom.step > top.step
    assert [p.name for p in paths] == ["deep_arch_path.png", "deep_arch_shapes.png", "deep_arch_critical_modes.png"]
    assert all(p.is_file() and p.stat().st_size > 1000 for p in paths)
    axes = _FIGURES["deep_arch"]["deep_arch_path.png"].axes
    for ax, published in zip(axes, (DEEP_ARCH_VERTICAL, DEEP_ARCH_HORIZONTAL)):
        assert any(np.array_equal(line.get_xydata(), published) for line in ax.get_lines())
    assert np.array_equal(plot.frame_steps(r), np.arange(len(r.t)))
