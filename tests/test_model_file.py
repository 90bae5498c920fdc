"""Model files: round trips, validation errors with their key paths, overrides, generated docs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import gebeam as gb
from gebeam.amplitudes import Function
from gebeam.io.model_file import (
    ModelFileError,
    apply_overrides,
    dumps_model,
    format_doc,
    load_model,
    loads_model,
    save_model,
)

DOC = Path(__file__).resolve().parents[1] / "docs" / "model-format.md"

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=500.0, EI2=500.0, GJ=500.0, rhoA=1.0, rhoI=(10.0, 10.0, 20.0))

BASE = """\
schema_version = 1

[sections.steel]
EA = 1e4
GA1 = 1e4
GA2 = 1e4
EI1 = 500.0
EI2 = 500.0
GJ = 500.0
rhoA = 1.0
rhoI = [10.0, 10.0, 20.0]

[[beams]]
name = "arm"
type = "line"
start = [0.0, 0.0, 0.0]
end = [10.0, 0.0, 0.0]
n_elements = 4
order = 2
section = "steel"

[[node_sets]]
name = "mid"
near = [[5.0, 0.0, 0.0]]

[[supports]]
nodes = "arm.start"
dofs = "all"

[[loads]]
type = "point"
nodes = "arm.end"
force = [0.0, -1.0, 0.0]
amplitude = 1.0

[[loads]]
type = "point"
nodes = "mid"
moment = [0.0, 0.0, 2.0]
amplitude = {type = "ramp", t0 = 0.0, t1 = 1.0, value = 3.0}

[[loads]]
type = "distributed"
beam = "arm"
force = [0.0, -0.1, 0.0]
amplitude = {type = "table", t = [0.0, 1.0, 2.0], value = [0.0, 1.0, 0.0]}

[analysis]
kind = "dynamic"
t_end = 0.5
dt = 0.1
"""


def errors_of(text, overrides=None):
    with pytest.raises(ModelFileError) as exc:
        loads_model(text, "m.toml", overrides)
    msg = str(exc.value)
    assert "\n" not in msg  # one line
    return msg


def replace(old, new, text=BASE):
    assert old in text, old
    return text.replace(old, new, 1)


# ----------------------------------------------------------------------------------------------
# round trips
# ----------------------------------------------------------------------------------------------
def _models():
    soft = gb.Section(EA=5e3, GA1=4e3, GA2=4e3, EI1=50.0, EI2=60.0, GJ=70.0, rhoA=0.5, rhoI=2.0, name="soft")
    full_C = tuple(tuple(float(v) if i == j else (1.0 if abs(i - j) == 3 else 0.0) for j in range(6))
                   for i, v in enumerate((1e4, 1e4, 2e4, 300.0, 300.0, 200.0)))
    coupled = gb.Section(C_full=full_C, rhoA=2.0, rhoI=((3.0, 0.1, 0.0), (0.1, 3.0, 0.0), (0.0, 0.0, 6.0)),
                         name="coupled")
    # 1: every class of the public API at least once
    everything = gb.Model(
        beams=[
            gb.Line("a", (0, 0, 0), (2, 0, 0), n_elements=2, order=2, section="steel",
                    orientation=(0.0, 0.0, 1.0), section_ranges=[(1, 1, "soft")]),
            gb.Polyline("frame", [(2, 0, 0), (2, 2, 0), (4, 2, 0)], n_elements=[2, 3], order=1,
                        section=coupled),
            gb.Arc("ring", start=(4, 2, 0), center=(4, 3, 0), angle=math.pi / 2, normal=(0, 0, 1),
                   n_elements=3, order=3, section=soft, section_ranges=[(0, 0, SEC)]),
        ],
        sections={"steel": SEC, "soft": soft, "unnamed": gb.Section(EA=1, GA1=1, GA2=1, EI1=1, EI2=1, GJ=1)},
        node_sets=[gb.NodeSet("corner", nodes=[6]), gb.NodeSet("near_end", near=[(4.5, 2.5, 0.0)])],
        supports=[gb.Clamped("a.start"), gb.Pinned("frame.end"), gb.Hinge("corner", axis="x"),
                  gb.Support("near_end", ("uz",))],
        prescribed=[
            gb.PrescribedDisplacement("ring.end", dof="uy", amplitude=gb.Sine(omega=2.0, amplitude=0.1)),
            gb.PrescribedRotation("a.end", axis=(0, 1, 0), amplitude=gb.Hat(t_peak=0.5, t1=1.0, value=0.2)),
            gb.PrescribedDisplacement("ring.end", dof="ux", amplitude=gb.Sine(omega=1.0, t0=0.1, t1=2.0))],
        loads=[gb.PointLoad("frame", force=(0, -1, 0), moment=(0, 0, 0.5), follower=True,
                            amplitude=gb.Rectangular(t0=0.0, t1=2.5, value=8.0)),
               gb.DistributedLoad("ring", force=(0, 0, -1), moment=(0.1, 0, 0), follower=False,
                                  amplitude=gb.Table(t=(0, 1, 3), value=(0, 2, 2))),
               gb.DistributedLoad(force=(1, 0, 0), amplitude=gb.Ramp(t1=2.0, value=-1.5, t0=0.5)),
               gb.Gravity(g=(0, 0, -9.81), amplitude=gb.Constant(0.5)),
               gb.PointLoad("all", force=(0, 0, 1e-3))],
        damping=[gb.Damping(mu=0.3, kind="linear", windows=[(0.0, 1.0), (2.0, 3.0)]),
                 gb.Damping(mu=0.1, kind="angular")],
        initial=[gb.InitialVelocity("all", v=(1, 0, 0), omega=(0, 0, 0.2), about=(1, 1, 0)),
                 gb.InitialVelocity("frame", v=(0, 0, 0.5))],
        lumped_mass=True,
    )
    a1 = gb.Analysis(kind="dynamic", t_end=3.0, dt=0.005, integrator=gb.Newmark(beta=0.3025, gamma=0.6),
                     newton=gb.NewtonSettings(rtol=1e-8, xtol=1e-12, max_iter=12), output_every=5,
                     sections=False)
    # 2: a static analysis with a load-factor schedule, section given inline, strange names
    static = gb.Model(beams=[gb.Line("the beam", (0, 0, 0), (1, 1, 1), n_elements=3, section=SEC)],
                      supports=[gb.Clamped("start")], loads=[gb.PointLoad("end", force=(0, 0, -1))])
    a2 = gb.Analysis(kind="static", static=gb.Static(n_steps=3, load_factors=(0.25, 0.5, 1.0), time=1.5))
    # 3: the defaults
    plain = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), section=SEC)])
    # 4, 5: the other registered integrators, by name and parameters
    a4 = gb.Analysis(t_end=2.0, dt=0.02, integrator=gb.integrators.GeneralizedAlpha(rho_inf=0.6))
    if hasattr(a4, "max_cuts"):
        a4.max_cuts = 3
    a5 = gb.Analysis(t_end=2.0, dt=0.02, integrator=gb.integrators.EnergyMomentum())
    return [(everything, a1), (static, a2), (plain, gb.Analysis()), (plain, a4), (plain, a5)]


@pytest.mark.parametrize("case", range(5))
def test_round_trip_equal(case, tmp_path):
    model, analysis = _models()[case]
    path = tmp_path / "m.toml"
    save_model(model, analysis, path)
    m2, a2 = load_model(path)
    assert m2 == model
    assert a2 == analysis
    # and once more: the text is a fixed point
    assert dumps_model(m2, a2) == path.read_text()


def test_round_trip_keeps_every_class():
    text = dumps_model(*_models()[0])
    for word in ('type = "line"', 'type = "polyline"', 'type = "arc"', 'type = "point"',
                 'type = "distributed"', 'type = "gravity"', 'type = "displacement"', 'type = "rotation"',
                 'type = "sine"', 'type = "hat"', 'type = "rectangular"', 'type = "table"', 'type = "ramp"',
                 "[[damping]]", "[[initial_velocity]]", "[[node_sets]]", "section_ranges", "C = [[",
                 "lumped_mass = true"):
        assert word in text, word


def test_function_amplitude_cannot_be_saved():
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), section=SEC)],
                     loads=[gb.PointLoad("b.end", force=(0, 1, 0), amplitude=lambda t: t**2)])
    assert isinstance(model.loads[0].amplitude, Function)
    with pytest.raises(ModelFileError, match=r"loads\[0\]\.amplitude: a Python function amplitude"):
        dumps_model(model, gb.Analysis())


def test_points_masses_and_ties_in_a_model_file(tmp_path):
    """`[[points]]`, `[[masses]]` and `[[ties]]`: read, written back to the same model, and run to the
    same motion as the same model built in Python; a full inertia matrix, which the format cannot
    hold, is refused when saving instead of being dropped; bad references and values name their key."""
    beam = gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=4, order=2, section=SEC)
    model = gb.Model(beams=[beam], supports=[gb.Clamped("b.start")], points=[gb.Point("tip", (1, 0, 0))],
                     masses=[gb.PointMass("tip", mass=2.0, J=(0.1, 0.2, 0.3))],
                     constraints=[gb.Tie("tip", "b.end")], loads=[gb.PointLoad("tip", force=(0, -0.01, 0))])
    analysis = gb.Analysis(t_end=0.05, dt=0.01)
    text = dumps_model(model, analysis)
    assert "[[points]]" in text and "[[masses]]" in text and "[[ties]]" in text
    back, a2 = loads_model(text)
    assert back == model
    assert np.array_equal(gb.run(back, a2).x, gb.run(model, analysis).x)
    full = gb.Model(beams=[beam], masses=[gb.PointMass("b.end", mass=1.0, J=[[1, 0.1, 0], [0.1, 1, 0], [0, 0, 1]])])
    with pytest.raises(ModelFileError, match=r"masses: a point mass with a full inertia matrix"):
        dumps_model(full, gb.Analysis())
    for old, new, message in [('to = "b.end"', 'to = "b.ends"', r"ties\[0\]\.to: undefined node set 'b.ends' "
                                                                  r"\(did you mean 'b.end'\?\)"),
                              ("mass = 2.0", "mass = -2.0", r"masses\[0\]\.mass: must be >= 0"),
                              ('name = "tip"', 'name = "b"', r"points\[0\]\.name: duplicate node set name 'b'")]:
        assert old in text
        with pytest.raises(ModelFileError, match=message):
            loads_model(text.replace(old, new))


def test_file_model_means_what_it_says():
    """A static cantilever read from a file deflects like the Timoshenko beam: P L^3/(3 EI) + P L/GA.
    4 quadratic elements reproduce it to ~1e-6 at a load this small (geometric nonlinearity ~(w/L)^2 ~ 1e-8);
    1e-5 relative leaves room for that."""
    text = BASE.split("[[loads]]")[0] + ('[[loads]]\ntype = "point"\nnodes = "arm.end"\n'
                                         'force = [0, -1e-3, 0]\n\n[analysis]\nkind = "static"\n')
    model, analysis = loads_model(text)
    res = gb.run(model, analysis)
    P, L, EI, GA = 1e-3, 10.0, 500.0, 1e4
    expected = -(P * L**3 / (3 * EI) + P * L / GA)
    assert res.history("arm.end", "uy")[-1] == pytest.approx(expected, rel=1e-5)


# ----------------------------------------------------------------------------------------------
# validation: every class of error, with its key path
# ----------------------------------------------------------------------------------------------
def test_base_is_valid():
    model, analysis = loads_model(BASE)
    assert model.beams[0].n_elements == 4 and analysis.dt == 0.1


@pytest.mark.parametrize("old,new,expected", [
    # unknown keys, with the nearest valid name
    ("n_elements = 4", "n_element = 4", "beams[0].n_element: unknown key (did you mean 'n_elements'?)"),
    ("dt = 0.1", "dt = 0.1\ntend = 2.0", "analysis.tend: unknown key (did you mean 't_end'?)"),
    ("t1 = 1.0, value", "t1 = 1.0, valeu", "loads[1].amplitude.valeu: unknown key (did you mean 'value'?)"),
    ("[[beams]]", "[[beam]]", "beam: unknown key (did you mean 'beams'?)"),
    # missing keys
    ('name = "arm"\n', "", "beams[0].name: missing key"),
    ("end = [10.0, 0.0, 0.0]\n", "", "beams[0].end: missing key"),
    ("EI2 = 500.0\n", "", "sections.steel.EI2: missing key"),
    ('type = "distributed"', 'kind = "distributed"', "loads[2].type: missing key"),
    # wrong type
    ("n_elements = 4", "n_elements = 4.0", "beams[0].n_elements: expected an integer, got number 4.0"),
    ("n_elements = 4", 'n_elements = "4"', "beams[0].n_elements: expected an integer, got string '4'"),
    ("end = [10.0, 0.0, 0.0]", "end = [10.0, 0.0]", "beams[0].end: expected 3 values, got 2"),
    ("end = [10.0, 0.0, 0.0]", 'end = [10.0, "x", 0.0]', "beams[0].end[1]: expected a number"),
    ("dt = 0.1", "dt = true", "analysis.dt: expected a number, got boolean true"),
    ('type = "line"', 'type = "lin"', "beams[0].type: 'lin' is not one of 'line', 'polyline', 'arc' "
                                      "(did you mean 'line'?)"),
    ('dofs = "all"', 'dofs = ["ux", "uw"]', "supports[0].dofs[1]: 'uw' is not one of"),
    # non-physical values
    ("EA = 1e4", "EA = -1e4", "sections.steel.EA: must be > 0, got -10000"),
    ("GJ = 500.0", "GJ = 0.0", "sections.steel.GJ: must be > 0, got 0"),
    ("rhoA = 1.0", "rhoA = -1.0", "sections.steel.rhoA: must be >= 0, got -1"),
    ("rhoI = [10.0, 10.0, 20.0]", "rhoI = [10.0, -10.0, 20.0]", "sections.steel.rhoI: must be >= 0"),
    ("rhoI = [10.0, 10.0, 20.0]", "rhoI = [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
     "sections.steel.rhoI: rhoI must be symmetric positive semi-definite"),
    ("end = [10.0, 0.0, 0.0]", "end = [0.0, 0.0, 0.0]", "beams[0].end: zero-length beam: end equals start"),
    ("n_elements = 4", "n_elements = 0", "beams[0].n_elements: must be >= 1, got 0"),
    ("order = 2", "order = 4", "beams[0].order: must be 1, 2 or 3, got 4"),
    ("dt = 0.1", "dt = 0.0", "analysis.dt: must be > 0, got 0"),
    ("dt = 0.1", "dt = -0.1", "analysis.dt: must be > 0, got -0.1"),
    ("t_end = 0.5", "t_end = 0.0", "analysis.t_end: must be > 0, got 0"),
    ("t0 = 0.0, t1 = 1.0", "t0 = 2.0, t1 = 1.0", "loads[1].amplitude.t1: must be > t0 (2), got 1"),
    ("t = [0.0, 1.0, 2.0]", "t = [0.0, 2.0, 1.0]",
     "loads[2].amplitude.t: times must be strictly increasing"),
    ("value = [0.0, 1.0, 0.0]", "value = [0.0, 1.0]",
     "loads[2].amplitude.value: must have as many entries as t (3), got 2"),
    ("dt = 0.1", "dt = 0.1\n[analysis.newton]\nrtol = 2.0", "analysis.newton.rtol: must lie in (0, 1)"),
    # references
    ('nodes = "arm.end"', 'nodes = "arm.ends"', "loads[0].nodes: undefined node set 'arm.ends' "
                                                "(did you mean 'arm.end'?)"),
    ('nodes = "arm.start"', 'nodes = "base"', "supports[0].nodes: undefined node set 'base'; defined: "),
    ('section = "steel"', 'section = "steal"', "beams[0].section: undefined section 'steal' "
                                               "(did you mean 'steel'?)"),
    ('beam = "arm"', 'beam = "arn"', "loads[2].beam: undefined beam 'arn' (did you mean 'arm'?)"),
    # duplicate names
    ('name = "mid"', 'name = "arm.end"', "node_sets[0].name: duplicate node set name 'arm.end' "
                                         "(an automatic node set)"),
    # NaN and infinity
    ("EI1 = 500.0", "EI1 = nan", "sections.steel.EI1: must be a finite number, got nan"),
    ("force = [0.0, -1.0, 0.0]", "force = [0.0, -inf, 0.0]", "loads[0].force[1]: must be a finite number"),
    ("t1 = 1.0, value", "t1 = inf, value", "loads[1].amplitude.t1: must be a finite number, got inf"),
    # schema version
    ("schema_version = 1", "schema_version = 2", "schema_version: unsupported schema version 2"),
    ("schema_version = 1", "", "schema_version: missing key"),
    # not TOML at all
    ("dt = 0.1", "dt = = 0.1", "not valid TOML"),
])
def test_error_names_file_key_and_problem(old, new, expected):
    msg = errors_of(replace(old, new))
    assert msg.startswith("m.toml: " + expected), msg


def test_duplicate_beam_names():
    beam = BASE[BASE.index("[[beams]]"):BASE.index("[[node_sets]]")]
    text = replace("[[node_sets]]", beam.replace("[0.0, 0.0, 0.0]", "[0.0, 5.0, 0.0]") + "[[node_sets]]")
    assert errors_of(text).startswith("m.toml: beams[1].name: duplicate beam name 'arm' (also beams[0])")


def test_support_and_prescribed_motion_on_the_same_dof():
    text = BASE + '\n[[prescribed]]\ntype = "rotation"\nnodes = "start"\naxis = [0, 0, 1]\namplitude = 0.1\n'
    msg = errors_of(text)
    assert msg.startswith("m.toml: prescribed[0].nodes: DOF rx of node 0 (node set 'start') is fixed by "
                          "supports[0] (node set 'arm.start')"), msg
    text = BASE.replace('dofs = "all"', 'dofs = ["ux", "uz"]') + (
        '\n[[prescribed]]\ntype = "displacement"\nnodes = "start"\ndof = "uy"\namplitude = 0.1\n'
        '\n[[prescribed]]\ntype = "displacement"\nnodes = "all"\ndof = "uy"\namplitude = 0.2\n')
    msg = errors_of(text)
    assert msg.startswith("m.toml: prescribed[1].nodes: DOF uy of node 0 (node set 'all') is also prescribed "
                          "by prescribed[0]"), msg


def test_node_index_beyond_the_mesh():
    msg = errors_of(replace('near = [[5.0, 0.0, 0.0]]', "nodes = [3, 99]"))
    assert msg.startswith("m.toml: node_sets[0].nodes: node 99 does not exist; the mesh has nodes 0..8"), msg


def test_integrator_by_name_and_its_parameters():
    text = replace("dt = 0.1", 'dt = 0.1\nintegrator = "newmark"\n[analysis.integrator_parameters]\n'
                               "beta = 0.3\ngamma = 0.55")
    _, analysis = loads_model(text)
    assert analysis.integrator == gb.Newmark(beta=0.3, gamma=0.55)
    msg = errors_of(text.replace("beta = 0.3", "bta = 0.3"))
    assert msg.startswith("m.toml: analysis.integrator_parameters.bta: unknown parameter "
                          "(did you mean 'beta'?)")
    msg = errors_of(text.replace("beta = 0.3", "beta = 0.9"))
    assert msg.startswith("m.toml: analysis.integrator_parameters: Newmark needs 0 < beta <= 1/2"), msg
    msg = errors_of(text.replace('"newmark"', '"nemwark"'))
    assert msg.startswith("m.toml: analysis.integrator: 'nemwark' is not one of 'newmark'"), msg


def test_all_errors_are_collected_and_counted():
    text = replace("EA = 1e4", "EA = -1.0", replace("dt = 0.1", "dt = 0", replace("order = 2", "ordr = 2")))
    with pytest.raises(ModelFileError) as exc:
        loads_model(text, "m.toml")
    paths = [p for p, _ in exc.value.errors]
    assert paths == ["sections.steel.EA", "beams[0].ordr", "analysis.dt"]
    assert str(exc.value).endswith("(and 2 more errors)")


def test_missing_file():
    with pytest.raises(ModelFileError, match="nope.toml: no such file"):
        load_model("nope.toml")


# ----------------------------------------------------------------------------------------------
# overrides
# ----------------------------------------------------------------------------------------------
def test_overrides_apply_before_validation():
    model, analysis = loads_model(BASE, overrides=[
        "analysis.dt=0.005", "beams[0].n_elements=20", "sections.steel.EI1=250",
        'loads[1].amplitude={type = "sine", omega = 2.0}', "analysis.integrator=newmark",
        "output.every=3", "analysis.newton.max_iter=7"])
    assert analysis.dt == 0.005 and analysis.output_every == 3 and analysis.newton.max_iter == 7
    assert model.beams[0].n_elements == 20
    assert model.sections["steel"].EI1 == 250.0
    assert model.loads[1].amplitude == gb.Sine(omega=2.0)
    # an override is validated like the file
    msg = errors_of(BASE, ["beams[0].n_elements=0"])
    assert msg.startswith("m.toml: beams[0].n_elements: must be >= 1, got 0")
    msg = errors_of(BASE, ["analysis.dtt=0.1"])
    assert msg.startswith("m.toml: analysis.dtt: unknown key (did you mean 'dt'?)")


@pytest.mark.parametrize("override,expected", [
    ("analysis.dt", "analysis.dt: expected KEY.PATH=VALUE"),
    ("beams[5].n_elements=2", "beams[5].n_elements=2: beams[5] does not exist; beams has 1 entries"),
    ("analysis.dt.x=2", "analysis.dt.x=2: analysis.dt is not a table"),
    ("a..b=1", "a..b=1: bad key path"),
])
def test_bad_overrides(override, expected):
    assert errors_of(BASE, [override]).startswith("m.toml: --set " + expected)


def test_apply_overrides_does_not_touch_the_input():
    data = {"analysis": {"dt": 0.1}}
    out = apply_overrides(data, ["analysis.dt=0.2", "output.every=2"])
    assert data == {"analysis": {"dt": 0.1}} and out == {"analysis": {"dt": 0.2}, "output": {"every": 2}}


# ----------------------------------------------------------------------------------------------
# documentation
# ----------------------------------------------------------------------------------------------
def test_doc_is_up_to_date():
    assert DOC.exists(), "run: python -m gebeam.io.model_file --write-doc docs/model-format.md"
    assert DOC.read_text(encoding="utf-8") == format_doc(), \
        "docs/model-format.md is stale; run: python -m gebeam.io.model_file --write-doc docs/model-format.md"


def test_doc_documents_every_key():
    from gebeam.io import model_file as mf

    doc = format_doc()
    for table in mf.TABLES:  # every table of the format (the typed models)
        for name, key in table.model_fields.items():
            assert f"| `{key.alias or name}` |" in doc, (table.__name__, name)
    for name in gb.integrators.INTEGRATORS:
        assert f'integrator = "{name}"' in doc


def test_doc_example_is_a_valid_model():
    doc = format_doc()
    example = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    model, analysis = loads_model(example, "doc")
    assert analysis.dt == 0.005 and model.supports[0].dofs == ("ux", "uy", "uz", "rx", "ry")
