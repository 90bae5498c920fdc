"""gebeam.plot on tiny results: files of each type are written and valid, shapes are interpolated
with the element shape functions, plane problems are detected, bad input gets a clear error."""

from __future__ import annotations

import numpy as np
import PIL.Image as PIL  # pillow is in the test extra: a missing one fails, never skips
import pytest

import gebeam as gb
from gebeam import plot

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)


@pytest.fixture(scope="module")
def plane_result():
    """A cantilever of 2 quadratic elements swinging in the x-y plane under a tip load."""
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=SEC)],
                     supports=[gb.Clamped("b.start")],
                     loads=[gb.PointLoad("b.end", force=(0, -50.0, 0), amplitude=gb.Ramp(t1=0.1))])
    return gb.run(model, gb.Analysis(t_end=0.3, dt=0.02))


@pytest.fixture(scope="module")
def spatial_result():
    """The same beam loaded out of its plane and twisted: a 3D motion."""
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=SEC)],
                     supports=[gb.Clamped("b.start")],
                     loads=[gb.PointLoad("b.end", force=(0, -30.0, 30.0), moment=(5.0, 0, 0))])
    return gb.run(model, gb.Analysis(t_end=0.2, dt=0.02))


def _valid(path, min_frames=1):
    assert path.exists() and path.stat().st_size > 500
    with PIL.open(path) as im:
        im.verify()
    with PIL.open(path) as im:
        assert getattr(im, "n_frames", 1) >= min_frames
        return im.size


@pytest.mark.parametrize("ext", [".png", ".svg", ".pdf"])
def test_history_file_types(plane_result, tmp_path, ext):
    p = plot.plot_history(plane_result, "b.end", "ux,uy", tmp_path / f"tip{ext}")
    assert p.exists() and p.stat().st_size > 500
    head = p.read_bytes()[:8]
    assert {".png": b"\x89PNG", ".pdf": b"%PDF"}.get(ext, b"<") in head or head.startswith(b"<?xml")
    if ext == ".png":
        _valid(p)


def test_history_overlay_and_node_sets(plane_result, tmp_path):
    r = plane_result
    p = plot.plot_history([r, r], "b.end", ["uy", "angle_z"], tmp_path / "two.png", labels=["a", "b"])
    _valid(p)
    p = plot.plot_history(r, "b", "uy", tmp_path / "all_nodes.png")  # a set of 5 nodes: 5 lines
    _valid(p)
    with pytest.raises(ValueError, match="2 labels for 1 results"):
        plot.plot_history(r, "b.end", "uy", tmp_path / "x.png", labels=["a", "b"])
    with pytest.raises(KeyError, match="unknown quantity 'uq'"):
        plot.plot_history(r, "b.end", "uq", tmp_path / "x.png")
    with pytest.raises(ValueError, match="unsupported figure type '.jpg'"):
        plot.plot_history(r, "b.end", "uy", tmp_path / "x.jpg")
    with pytest.raises(KeyError, match="unknown node set"):
        plot.plot_history(r, "nowhere", "uy", tmp_path / "x.png")


def test_energy_momentum_series(plane_result, tmp_path):
    _valid(plot.plot_energy(plane_result, tmp_path / "e.png"))
    _valid(plot.plot_momentum(plane_result, tmp_path / "m.png"))
    _valid(plot.plot_series(plane_result.t, {"uy": plane_result.history("b.end", "uy")}, tmp_path / "s.png"))


def test_plane_detection(plane_result, spatial_result):
    assert plot.plane_of(plane_result) == "xy"
    assert plot.plane_of(spatial_result) is None


def test_curves_use_shape_functions(plane_result):
    r = plane_result
    k = len(r.t) - 1
    c = plot.beam_curves(r, k, points_per_element=4)
    conn = r.conn[0]
    x = r.x[k]
    # 2 elements x (5 points + NaN separator)
    assert c.shape == (12, 3) and np.all(np.isnan(c[5])) and np.all(np.isnan(c[11]))
    e0 = c[:5]
    # xi = -1, 0, 1 are the element's nodes
    assert np.allclose(e0[0], x[conn[0, 0]]) and np.allclose(e0[2], x[conn[0, 1]]) and np.allclose(e0[4], x[conn[0, 2]])
    # xi = 1/2: quadratic Lagrange weights (-1/8, 3/4, 3/8)
    assert np.allclose(e0[3], -x[conn[0, 0]] / 8 + 0.75 * x[conn[0, 1]] + 0.375 * x[conn[0, 2]])


def test_snapshots(plane_result, spatial_result, tmp_path):
    w, h = _valid(plot.plot_snapshots(plane_result, 0.1, tmp_path / "s2.png"))
    assert w > 300 and h > 300
    _valid(plot.plot_snapshots(spatial_result, 0.05, tmp_path / "s3.png", plane=None))
    _valid(plot.plot_snapshots(plane_result, 0.05, tmp_path / "part.png", plane="xy", t_from=0.1, t_to=0.2))
    with pytest.raises(ValueError, match="every must be a positive time"):
        plot.plot_snapshots(plane_result, 0.0, tmp_path / "bad.png")


def test_steps_every_picks_nearest_stored_steps(plane_result):
    idx = plot._steps_every(plane_result, 0.1)
    assert np.allclose(plane_result.t[idx], [0.0, 0.1, 0.2, 0.3])


def test_animation(plane_result, spatial_result, tmp_path):
    n = len(plane_result.t)
    _valid(plot.animate(plane_result, tmp_path / "a2.gif", fps=10), min_frames=n)
    _valid(plot.animate(spatial_result, tmp_path / "a3.gif", every=0.04), min_frames=6)
    with PIL.open(tmp_path / "a2.gif") as im:
        im.seek(n - 1)  # the last frame is there
        last = np.asarray(im.convert("RGB"))
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
    assert np.any(first != last)  # the beam moved between the first and the last frame
    with pytest.raises(ValueError, match="use .gif"):
        plot.animate(plane_result, tmp_path / "a.avi")
    with pytest.raises(ValueError, match="fps must be a positive integer"):
        plot.animate(plane_result, tmp_path / "a.gif", fps=0)


def test_tidy_wraps_a_long_title_and_moves_a_legend_off_the_curves():
    """The checks catch both defects on a figure made to have them, and tidy (run by every save)
    removes them: the title wraps inside the figure, the legend goes outside the axes."""
    fig = plot._figure()
    ax = fig.subplots()
    t = np.linspace(0.0, 1.0, 200)
    for k in range(6):  # curves everywhere: no place inside the axes is free
        ax.plot(t, np.sin(2 * np.pi * (t + k / 6)), label=f"curve {k}")
    ax.legend(loc="center")
    fig.suptitle("a title far too long to fit on one line of a figure seven inches wide " * 2)
    fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()
    assert plot.legend_covers_lines(ax, renderer)
    assert fig._suptitle.get_window_extent(renderer).width > fig.bbox.width
    plot.tidy(fig)
    assert not plot.legend_covers_lines(ax, renderer)
    box = fig._suptitle.get_window_extent(renderer)
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width and "\n" in fig._suptitle.get_text()
    assert len(ax.get_legend().get_texts()) == 6  # the same entries


def test_frame_steps_bound_the_turn_between_frames(plane_result):
    idx = plot.frame_steps(plane_result, max_turn=None)
    assert np.array_equal(idx, np.arange(len(plane_result.t)))
    turn = plot.turn_between(plane_result, idx[:-1], idx[1:]).max(axis=1)
    bound = 0.5 * turn.max()  # half the largest turn of a stored step: needs no more than every step
    coarse = plot.frame_steps(plane_result, max_frames=3, max_turn=None)
    fine = plot.frame_steps(plane_result, max_frames=3, max_turn=3 * bound)
    assert coarse.size <= 3 < fine.size
    assert plot.turn_between(plane_result, fine[:-1], fine[1:]).max() <= 3 * bound
