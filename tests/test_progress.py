"""gebeam.progress: tqdm's bars for runs, exports and sweeps -- drawn on a terminal only, erased at
the end, counting what the solver reports; silent without tqdm."""

from __future__ import annotations

import io
import sys

import numpy as np
import tqdm  # noqa: F401  (in the test extra: a missing one fails, never skips)

import gebeam as gb
from gebeam import progress

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
MODEL = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=SEC)],
                 supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_run_bar_over_simulated_time_on_a_terminal():
    out = Terminal()
    bar = progress.RunProgress(0.5, 0.05, stream=out, delay=0.0)
    res = gb.run(MODEL, gb.Analysis(t_end=0.5, dt=0.05), progress=bar)
    bar._bar.refresh()  # the last state, whatever the refresh interval let through
    text = out.getvalue()
    bar.close()
    assert bar._bar is None
    assert bar.steps == 10 and bar.iterations == int(np.sum(res.newton_iterations))
    assert "100%" in text and "t = 0.5 / 0.5, step 10/10" in text
    assert f"(total {bar.iterations})" in text
    assert out.getvalue().endswith("\r")  # erased: the line is blank again


def test_nothing_on_a_pipe_or_when_disabled():
    pipe = io.StringIO()
    bar = progress.RunProgress(0.2, 0.05, stream=pipe, delay=0.0)
    gb.run(MODEL, gb.Analysis(t_end=0.2, dt=0.05), progress=bar)
    bar.close()
    assert pipe.getvalue() == "" and bar.steps == 4
    term = Terminal()
    off = progress.RunProgress(0.2, 0.05, stream=term, delay=0.0, enabled=False)
    gb.run(MODEL, gb.Analysis(t_end=0.2, dt=0.05), progress=off)
    assert term.getvalue() == "" and off.steps == 4


def test_iterate_counts_the_items_on_a_bar():
    term = Terminal()
    assert list(progress.iterate(range(4), "export", unit="step", stream=term, delay=0.0)) == [0, 1, 2, 3]
    assert "export:" in term.getvalue() and "/4 [" in term.getvalue()


def test_without_tqdm_silent_counters(monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)  # as if it were not installed
    assert not progress.available()
    term = Terminal()
    with progress.bar(3, "x", stream=term) as b:
        b.update(3)
    assert b.n == 3 and term.getvalue() == ""
    run = progress.RunProgress(0.2, 0.05, stream=term, delay=0.0)
    gb.run(MODEL, gb.Analysis(t_end=0.2, dt=0.05), progress=run)
    assert run.steps == 4 and term.getvalue() == ""


def test_vtk_export_counts_its_steps(tmp_path, monkeypatch):
    from gebeam.io import vtk

    res = gb.run(MODEL, gb.Analysis(t_end=0.2, dt=0.05))
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)  # the bar's stream: stderr, here a terminal
    monkeypatch.setattr(progress, "DELAY", 0.0)  # shown at once, however short the export
    pvd = vtk.export_vtk(res, tmp_path, progress=True)
    assert pvd.exists() and "VTK export" in term.getvalue()
