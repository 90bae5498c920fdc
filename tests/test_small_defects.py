"""Smaller defects of issue 21 (part 5): the static summary, singular static models named with
their free rigid-body motions.  (Pipes, file modes and path messages: tests/test_faults.py.)"""

from __future__ import annotations

import pytest

import gebeam as gb
from gebeam.cli import main
from gebeam.solver import SingularModelError, free_rigid_motions
from gebeam.system import System

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1, rhoI=1)
STATIC = """schema_version = 1
[sections.s]
EA = 1e4
GA1 = 1e4
GA2 = 1e4
EI1 = 100.0
EI2 = 100.0
GJ = 100.0
rhoA = 1.0
rhoI = 1.0
[[beams]]
name = "b"
type = "line"
start = [0.0, 0.0, 0.0]
end = [1.0, 0.0, 0.0]
n_elements = 4
order = 2
section = "s"
{supports}
[[loads]]
type = "point"
nodes = "b.end"
force = [0.0, -100.0, 0.0]
[analysis]
kind = "static"
"""
CLAMPED = '[[supports]]\nnodes = "b.start"\ndofs = "all"'


def test_static_summary_speaks_of_load_steps_and_no_energy_balance(tmp_path, capsys):
    # one load step of a large deflection (tip 0.33 of L): the trapezoidal work of one step is no
    # energy balance (the 46 % "difference" of a correct solution)
    path = tmp_path / "s.toml"
    path.write_text(STATIC.format(supports=CLAMPED))
    assert main(["run", str(path), "-o", str(tmp_path / "s.h5")]) == 0
    out = capsys.readouterr().out
    assert "1 load steps to load factor 1" in out and "load stepping" in out
    assert "time steps" not in out and "momentum" not in out and "difference" not in out
    assert "strain energy at load factor 1" in out


def test_a_static_model_without_supports_is_refused_naming_its_free_motions(tmp_path, capsys):
    path = tmp_path / "free.toml"
    path.write_text(STATIC.format(supports=""))
    assert main(["run", str(path), "-o", str(tmp_path / "f.h5")]) == 2
    err = capsys.readouterr().err
    assert "singular" in err and "6 rigid-body motions free" in err and "translation along x" in err
    assert "Traceback" not in err and not (tmp_path / "f.h5").exists()


def _line(name, y):
    return gb.Line(name, (0, y, 0), (1, y, 0), n_elements=2, order=1, section=SEC)


def test_free_motions_of_partly_supported_models():
    # pinned at one end: the three rotations about that point are free
    pinned = gb.Model(beams=[_line("b", 0.0)], supports=[gb.Support("b.start", dofs=["ux", "uy", "uz"])])
    free = free_rigid_motions(System(pinned.discretize()))
    assert len(free) == 3 and all(f.startswith("rotation") for f in free)
    # pinned at both ends: the rotation about the line through them (x) is free
    two = gb.Model(beams=[_line("b", 0.0)], supports=[gb.Support("b.start", dofs=["ux", "uy", "uz"]),
                                                      gb.Support("b.end", dofs=["ux", "uy", "uz"])])
    assert free_rigid_motions(System(two.discretize())) == ["rotation about x through (0.5, 0, 0)"]
    # a clamped beam and an unattached one: the second part's six motions
    parts = gb.Model(beams=[_line("b", 0.0), _line("c", 1.0)], supports=[gb.Clamped("b.start")])
    free = free_rigid_motions(System(parts.discretize()))
    assert len(free) == 6 and all("of the part with node 3" in f for f in free)
    clamped = gb.Model(beams=[_line("b", 0.0)], supports=[gb.Clamped("b.start")])
    assert free_rigid_motions(System(clamped.discretize())) == []
    with pytest.raises(SingularModelError, match="rigid-body motion"):
        gb.solve_static(parts)
