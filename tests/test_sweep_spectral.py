"""Frequencies and critical loads as study outputs (gebeam.study): a sweep of the section's stiffness
gives frequencies in proportion to its square root and equal to direct ``gb.solve_modal`` runs; a
sweep of the load gives the Euler load; modes about a static run's final state; and the checks of
such outputs against the base model's analysis (exit 2, one line).

The base model is the built-in buckled column: a cantilever column, L = 1, EI = 1, EA = GA = 1e5,
rhoA = 1, rhoI = 1e-5, 8 quadratic elements, planar (x-y), under an axial tip load of its Euler
load pi^2 EI / (4 L^2)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("xarray")
pytest.importorskip("zarr")

import gebeam as gb  # noqa: E402
from gebeam.cli import main  # noqa: E402
from gebeam.examples import EXAMPLES  # noqa: E402
from gebeam.io.model_file import load_model  # noqa: E402
from gebeam.study import STATUS, StudyFileError, load_study, loads_study  # noqa: E402

COLUMN = EXAMPLES["buckled_column"].cases[0].model_file

MODAL = """\
example = "buckled_column"
set = ["analysis.kind=modal", "analysis.modal.n_modes=3"]
[design]
type = "zip"
[[parameters]]
name = "EI"
key = ["sections.column.EI1", "sections.column.EI2", "sections.column.GJ"]
values = [1.0, 4.0, 16.0]
[[parameters]]
name = "EA"
key = ["sections.column.EA", "sections.column.GA1", "sections.column.GA2"]
values = [1e5, 4e5, 16e5]
[[outputs]]
name = "f1"
quantity = "frequency"
mode = 1
[[outputs]]
name = "w1"
quantity = "frequency"
mode = 1
unit = "rad/s"
[[outputs]]
name = "f3"
quantity = "frequency"
mode = 3
"""

BUCKLING = """\
example = "buckled_column"
set = ["analysis.kind=buckling", "analysis.buckling.n_modes=2"]
[[parameters]]
name = "P"
key = "loads[0].force[0]"
values = [-1.0, -2.0, -4.0]
[[outputs]]
name = "lam1"
quantity = "critical_load"
mode = 1
[[outputs]]
name = "lam2"
quantity = "critical_load"
mode = 2
"""


def _model(study, case):
    return load_model(COLUMN, study.overrides(case))


def test_frequencies_scale_as_the_root_of_the_stiffness_and_equal_solve_modal(tmp_path):
    """Every stiffness times 4 and 16 (EI with EA and GA, a zip design): K scales by a power of 2,
    exactly in floating point, the mass stays, so every frequency doubles and quadruples -- to the
    bit, since the shift, the factorisation and the Lanczos start vector (a fixed seed) all scale
    with it. Each case is the direct gb.solve_modal of its model, to the bit."""
    (tmp_path / "modal.toml").write_text(MODAL)
    report = gb.sweep(tmp_path / "modal.toml", workers=0)
    ds = report.dataset
    assert (ds["status"].values == STATUS["completed"]).all()
    f1, w1, f3 = ds["f1"].values, ds["w1"].values, ds["f3"].values
    np.testing.assert_array_equal(f1 / f1[0], [1.0, 2.0, 4.0])  # sqrt(EI / EI_0)
    np.testing.assert_array_equal(f3 / f3[0], [1.0, 2.0, 4.0])
    np.testing.assert_allclose(w1, 2 * np.pi * f1, rtol=1e-15)
    s = load_study(tmp_path / "modal.toml")
    for case in range(3):
        model, analysis = _model(s, case)
        modes = gb.solve_modal(model, 3)
        assert f1[case] == modes.frequency_hz[0] and w1[case] == modes.omega[0] and f3[case] == modes.frequency_hz[2]
    # against Euler-Bernoulli's cantilever, omega_1 = 1.87510^2 sqrt(EI / (rhoA L^4)): the Timoshenko
    # beam's shear (EI / GA = 1e-5) and rotary inertia (rhoI / rhoA = 1e-5) lower it by about
    # (beta L)^2 (1e-5 + 1e-5) / 2 = 3.5e-5; the 8 quadratic elements' error is far below that
    np.testing.assert_allclose(w1[0], 1.8751040687**2, rtol=1e-4)
    assert ds["f1"].attrs["units"] == "Hz" and ds["w1"].attrs["units"] == "rad/s" and ds["f3"].attrs["mode"] == 3


def test_a_sweep_of_the_load_gives_the_euler_load(tmp_path):
    """The critical load factor lambda of a load P: lambda P is the column's Euler load
    (2n - 1)^2 pi^2 EI / (4 L^2) whatever P (the linearised problem scales exactly with P, a power of
    2 here); the tolerances are those of the Timoshenko column (P_E / GA = 2.5e-5 for the first, 2.2e-4
    for the second mode) and of 8 quadratic elements."""
    (tmp_path / "buckling.toml").write_text(BUCKLING)
    ds = gb.sweep(tmp_path / "buckling.toml", workers=0).dataset
    P = -ds["P"].values
    lam1, lam2 = ds["lam1"].values, ds["lam2"].values
    np.testing.assert_array_equal(lam1 * P, lam1[0] * P[0])
    np.testing.assert_allclose(lam1 * P, np.pi**2 / 4, rtol=3e-5)
    np.testing.assert_allclose(lam2 * P, 9 * np.pi**2 / 4, rtol=5e-4)
    s = load_study(tmp_path / "buckling.toml")
    model, analysis = _model(s, 2)
    assert lam1[2] == gb.run(model, analysis).buckling_factors[0]  # as gebeam run computes it


def test_frequencies_about_the_final_state_of_a_static_run(tmp_path):
    """A static base model: the frequencies are those about each case's final (preloaded) state,
    gb.solve_modal(model, n, about=result) with n the highest mode asked for. The axial compression
    lowers the first bending frequency; its square falls nearly linearly with the load and vanishes at
    the buckling load (a beam-column's frequency-load interaction): the straight line through the two
    loaded cases reaches zero within 2% of the Euler load pi^2 EI / (4 L^2)."""
    text = MODAL.replace('analysis.kind=modal", "analysis.modal.n_modes=3', 'analysis.kind=static').replace(
        '[design]\ntype = "zip"\n', "")
    text = text.split("[[parameters]]")[0] + """[[parameters]]
name = "P"
key = "loads[0].force[0]"
values = [-0.01, -1.0, -2.0]
[[outputs]]
name = "f1"
quantity = "frequency"
mode = 1
[[outputs]]
name = "tip"
quantity = "x"
node = "column.end"
stat = "final"
"""
    (tmp_path / "static.toml").write_text(text)
    ds = gb.sweep(tmp_path / "static.toml", workers=0).dataset
    assert (ds["status"].values == STATUS["completed"]).all()
    s = load_study(tmp_path / "static.toml")
    f1 = ds["f1"].values
    for case in range(3):
        model, analysis = _model(s, case)
        analysis.sections = False
        assert f1[case] == gb.solve_modal(model, 1, about=gb.run(model, analysis)).frequency_hz[0]
    P = -ds["P"].values
    assert f1[0] > f1[1] > f1[2] > 0
    zero = P[2] + f1[2] ** 2 * (P[2] - P[1]) / (f1[1] ** 2 - f1[2] ** 2)
    np.testing.assert_allclose(zero, np.pi**2 / 4, rtol=2e-2)


@pytest.mark.parametrize("edit, path, what", [
    (('mode = 3', 'mode = 4'), "outputs[2].mode", "analysis.modal.n_modes = 3"),
    (('mode = 3', 'mode = 0'), "outputs[2].mode", "must be >= 1"),
    (('unit = "rad/s"', 'unit = "rpm"'), "outputs[1].unit", "unknown unit 'rpm'"),
    (('mode = 3', 'mode = 3\nstat = "max"'), "outputs[2].stat", "give mode = K"),
    (('name = "f3"\nquantity = "frequency"\nmode = 3', 'name = "f3"\nquantity = "frequency"'), "outputs[2].mode",
     "missing"),
    (('analysis.kind=modal", "analysis.modal.n_modes=3', 'analysis.kind=buckling'), "outputs[0].quantity",
     "frequency needs a base model"),
    (('mode = 3', 'mode = 3\n[[outputs]]\nname = "E"\nquantity = "total_energy"\nstat = "final"'),
     "outputs[3].quantity", "its outputs are frequency"),
    (('analysis.modal.n_modes=3', 'analysis.modal.n_modes=3", "analysis.modal.load_factors=[0.1, 0.2]'),
     "outputs[0].quantity", "a sweep"),
])
def test_bad_spectral_outputs(edit, path, what):
    with pytest.raises(StudyFileError) as e:
        loads_study(MODAL.replace(*edit), "study.toml")
    assert e.value.path == path and what in str(e.value), str(e.value)


def test_bad_critical_load_outputs_exit_2(tmp_path, capsys):
    for edit, what in ((('analysis.kind=buckling', 'analysis.kind=dynamic'), "outputs[0].quantity: critical_load "
                                                                             "needs a base model with analysis.kind = "
                                                                             "\"buckling\""),
                       (('mode = 2', 'mode = 3'), "outputs[1].mode: mode 3, but the base model's buckling analysis "
                                                  "computes analysis.buckling.n_modes = 2 modes"),
                       (('mode = 2', 'mode = 2\nunit = "N"'), "outputs[1].unit: critical_load is a load factor")):
        (tmp_path / "b.toml").write_text(BUCKLING.replace(*edit))
        capsys.readouterr()
        assert main(["sweep", str(tmp_path / "b.toml"), "--workers", "0"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err, err
        assert not (tmp_path / "b.zarr").exists()
