"""The shortcuts a parameter study's case takes, each proven equivalent to the full path it skips:

* ``ModelTemplate.variant`` re-validates only the top-level keys a case's overrides touch: the same
  Model and Analysis as ``loads_model`` with every ``--set`` value, field by field, for every kind of
  parameter a study can have, or the same error message (all of the document's errors);
* an override's value that is a plain decimal number is read by ``int`` / ``float``, not by parsing a
  TOML document: the same value and type as tomllib's, to the bit, for study values and edge strings;
* ``Section``'s checks of a diagonal stiffness / inertia read the entries' signs instead of calling
  the eigensolver: the same sections accepted, the same messages, on the edge values;
* ``System.update_model`` keeps the translational mass and ``initial_accelerations`` its SuperLU
  factors where the masses do not change: the accelerations equal a fresh System's to the bit;
* ``System.update_model`` of a variant whose Discretization would differ in the sections' stiffness
  alone (the mesh, masses, inertias and node sets the same to the bit) copies the stiffness without
  discretising, and keeps the loads' arrays where the loads are the same: every array of the System
  and of its Discretization equals a fresh System's, to the bit, along a chain of variants;
* a case whose outputs all read the last step (``stat = "final"``) stores its first and last steps
  alone (``study.FINAL_ONLY``): its outputs equal a ``gebeam.run`` storing every step, to the bit,
  with damping, generalised-alpha, step cuts, a prescribed rotation and a follower load;
* the embedded LocalCluster's Dask settings (``parameter_sweep.local_cluster``) reach the scheduler
  and the worker processes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gebeam as gb
from gebeam.examples import EXAMPLES
from gebeam.io import model_file as mf
from gebeam.io.model_file import ModelFileError, ModelTemplate, loads_model
from gebeam.section import Section
from gebeam.system import System

P1 = EXAMPLES["p1_damped_cantilever"].cases[0].model_file
P4 = EXAMPLES["p4_flying_beam"].cases[0].model_file
LEE = EXAMPLES["lees_frame"].cases[0].model_file  # node sets, an arc-length path analysis
SPIN = EXAMPLES["spin_up"].cases[0].model_file  # a prescribed rotation given by a formula

# every kind of value a study sets: a section's scalars, its inertia as a number, 3 numbers or a
# matrix, a full stiffness C, a load's vector entry and amplitude, the time step, the integrator and
# its parameters, the output, Newton, the mass lumping, damping, an initial velocity, a whole table
VARIANTS = [
    (P4, ["sections.spaghetti.EI1=250.0", "sections.spaghetti.EI2=250.0"]),
    (P4, ["sections.spaghetti.rhoI=3.0"]),
    (P4, ["sections.spaghetti.rhoI=[1.0, 2.0, 3.0]"]),
    (P4, ["sections.spaghetti.rhoI=[[10.0, 1.0, 0.0], [1.0, 10.0, 0.0], [0.0, 0.0, 20.0]]"]),
    (P4, ["sections.spaghetti.C=[[1e4,0,0,0,0,0],[0,1e4,0,0,0,0],[0,0,1e4,0,0,0],[0,0,0,500.0,0,0],"
          "[0,0,0,0,500.0,0],[0,0,0,0,0,500.0]]"]),
    (P4, ["loads[0].force[0]=4.0", "loads[0].amplitude.t1=1.5", "analysis.dt=0.05"]),
    (P4, ["loads[0].amplitude={type = \"expression\", formula = \"A * (t < T)\", parameters = {A = 1.0, T = 2.0}}"]),
    (P4, ["analysis.integrator=generalized_alpha", "analysis.integrator_parameters.rho_inf=0.5", "output.every=2"]),
    (P4, ["analysis.newton.max_iter=7", "analysis.t_end=0.3", "lumped_mass=true"]),
    (P4, ["initial_velocity=[{nodes = \"all\", v = [0.0, 1.0, 0.0]}]"]),
    (P4, ["beams[0].n_elements=4"]),  # a mesh table: the mesh checks again
    (P4, []),
    (P1, ["damping[0].mu=0.5", "sections.flexible.rhoA=2.0"]),
    (P1, ["supports[0].dofs=[\"ux\", \"uy\"]"]),
    (LEE, ["sections.lee.EI1=2.0e6", "analysis.path.max_steps=7"]),
    (SPIN, ["prescribed[0].amplitude.parameters.W=3.0", "sections.kane.rhoA=2.0"]),
]
# values the model rejects: one error, several errors in two tables (the full validation's
# message lists them all), an unknown key, an unknown top-level key, the schema version
BAD = [
    (P4, ["sections.spaghetti.EI1=-1.0"]),
    (P4, ["analysis.dt=0.0", "sections.spaghetti.GJ=0.0"]),
    (P4, ["sections.spaghetti.rhoI=-1.0"]),
    (P4, ["sections.spaghetti.rhoI=[[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"]),
    (P4, ["sections.spaghetti.EII1=3.0"]),
    (P4, ["loads[0].nodes=\"beam.tip\""]),  # a reference between tables
    (P4, ["loads[0].amplitude.t0=3.0"]),  # t1 < t0: a check of two keys of one table
    (P4, ["solver.dt=0.1"]),
    (P4, ["schema_version=2"]),
    (P1, ["damping[0].kind=\"viscous\""]),
]
FIXED = ["analysis.t_end=0.6"]


def _counting(monkeypatch):
    calls = []
    real = mf.ModelFileTable.model_validate

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(mf.ModelFileTable, "model_validate", counted)
    return calls


@pytest.mark.parametrize("path, sets", VARIANTS)
def test_a_variant_equals_the_full_validation_field_by_field(path, sets, monkeypatch):
    """The variant's Model and Analysis are loads_model's (their reprs hold every value, floats by
    repr, to the bit), and no whole document was validated for it (the shortcut did run)."""
    text = path.read_text()
    template = ModelTemplate(text, path.name, FIXED)
    full = loads_model(text, path.name, FIXED + sets)
    calls = _counting(monkeypatch)
    fast = template.variant(sets)
    assert calls == []  # only the touched keys were validated
    assert repr(fast) == repr(full)
    for a, b in zip(fast, full):  # and field by field (dataclasses' equality, arrays by value)
        for f in a.__dataclass_fields__:
            assert repr(getattr(a, f)) == repr(getattr(b, f)), f


@pytest.mark.parametrize("path, sets", BAD)
def test_a_bad_variant_fails_with_the_full_validations_message(path, sets):
    text = path.read_text()
    template = ModelTemplate(text, path.name, FIXED)
    with pytest.raises(ModelFileError) as full:
        loads_model(text, path.name, FIXED + sets)
    with pytest.raises(ModelFileError) as fast:
        template.variant(sets)
    assert str(fast.value) == str(full.value)


def test_a_base_model_with_a_formula_takes_the_shortcut_too(monkeypatch):
    """An Expression amplitude pickles as its text (compiled again): a template whose base has one
    keeps its values like any other, and its variants equal the full load."""
    import pickle

    from gebeam.amplitudes import Expression

    e = Expression("A * sin(omega * t) if t < T else 0", {"A": 2.0, "omega": 3.0, "T": 5.0})
    e2 = pickle.loads(pickle.dumps(e))
    t = np.linspace(0.0, 6.0, 61)
    assert e2 == e and e2(t).tobytes() == e(t).tobytes()
    text = P4.read_text().replace('amplitude = {type = "rectangular", t1 = 2.5, value = 1.0, t0 = 0.0}',
                                  'amplitude = {type = "expression", formula = "A * (t <= T)", '
                                  'parameters = {A = 1.0, T = 2.5}}')
    template = ModelTemplate(text, "p4.toml", FIXED)
    assert template._fields is not None
    sets = ["sections.spaghetti.EI1=250.0"]
    full = loads_model(text, "p4.toml", FIXED + sets)
    calls = _counting(monkeypatch)
    fast = template.variant(sets)
    assert calls == [] and repr(fast) == repr(full)
    assert fast[0].loads[0].amplitude(2.0) == full[0].loads[0].amplitude(2.0) == 1.0


def test_variants_share_no_object_with_the_template_or_each_other():
    """run_case and the solver set attributes of a case's Analysis (sections = False) and a Model
    holds lists: a variant's objects are its own, so what one case changes never reaches the next."""
    text = P4.read_text()
    template = ModelTemplate(text, P4.name, FIXED)
    m1, a1 = template.variant(["sections.spaghetti.EI1=300.0"])
    a1.sections, a1.output_every, a1.dt = False, 7, 1.0
    m1.loads.append("spoiled")
    m1.beams[0].n_elements = 99
    m2, a2 = template.variant(["sections.spaghetti.EI1=300.0"])
    assert repr((m2, a2)) == repr(loads_model(text, P4.name, FIXED + ["sections.spaghetti.EI1=300.0"]))
    for x, y in ((m1, m2), (a1, a2), (m1.beams[0], m2.beams[0]), (m1.loads, m2.loads), (a1.integrator, a2.integrator)):
        assert x is not y


def test_plain_numbers_are_read_as_tomllib_reads_them():
    """_parse_value's shortcut for plain decimal numbers (what study.toml_value writes) against
    tomllib on the same text: equal values of the same type, floats to the bit (their reprs, with
    the sign of zero); texts the shortcut does not match go to tomllib as before."""
    import tomllib

    from gebeam.study import toml_value

    rng = np.random.default_rng(7)
    values = list(rng.normal(size=200) * 10.0 ** rng.integers(-300, 300, size=200)) + \
        [0.0, -0.0, 1.0, -1.0, 250.0, 1e-320, 5e-324, 1.7976931348623157e308, 0.1, 1 / 3]
    texts = [toml_value(float(v)) for v in values] + [toml_value(int(k)) for k in (0, 7, -12, 10**18, -(10**20))]
    texts += ["1e5", "1E-5", "+1.5", "-0", "+0.0", "007", "1_000", "1.", ".5", "0x1f", "1e", "nan", "inf", "-inf",
              "1.0 # c", "true", "newmark", "[1.0, 2.0]", "\"text\""]
    for text in texts:
        fast = mf._parse_value(text)
        try:
            ref = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            ref = text
        assert type(fast) is type(ref) and repr(fast) == repr(ref), text


# ---- Section: the checks of a diagonal stiffness and inertia ----------------------------------
def _old_section_checks(s: Section):
    """Section.__post_init__'s checks as they were (the eigensolver on every matrix): the message or None."""
    C = s.C
    if not np.all(np.isfinite(C)):
        return f"section {s.name!r}: stiffness must be finite"
    if not np.allclose(C, C.T, rtol=1e-12, atol=0.0):
        return f"section {s.name!r}: stiffness matrix C must be symmetric"
    if np.linalg.eigvalsh(C).min() <= 0.0:
        return (f"section {s.name!r}: stiffness must be positive definite "
                "(EA, GA1, GA2, EI1, EI2 and GJ all > 0)")
    if not (np.isfinite(s.rhoA) and s.rhoA >= 0.0):
        return f"section {s.name!r}: rhoA must be >= 0 and finite"
    J = s.inertia
    if not np.all(np.isfinite(J)) or not np.allclose(J, J.T) or np.linalg.eigvalsh(J).min() < 0:
        return f"section {s.name!r}: rhoI must be symmetric positive semi-definite"
    return None


def test_section_checks_accept_and_reject_what_the_eigensolver_did():
    """Random and edge values (zero, -0.0, tiny of either sign, NaN, inf, huge): the same sections
    accepted and the same message for each rejected one, for the six scalars and rhoI as a number or
    three numbers (the diagonal shortcut) and as a matrix (the eigensolver).  The values span 1e-100
    to 1e100: LAPACK's eigvalsh scales a matrix whose norm exceeds about 6.7e145 (dsyev's rmax,
    sqrt(1 / (safmin / eps))) and then loses entries 1e-162 times smaller (the next test)."""
    rng = np.random.default_rng(19)
    edge = [1.0, 0.0, -0.0, 1e-100, -1e-100, math.nan, math.inf, -math.inf, 1e100, -1.0, 2.5e-12]
    checked = rejected = 0
    for trial in range(600):
        pick = (lambda: float(rng.choice(edge))) if trial % 2 else (lambda: float(rng.lognormal(0.0, 3.0)))
        stiff = {k: pick() if rng.random() < 0.3 else float(rng.lognormal(5.0, 2.0))
                 for k in ("EA", "GA1", "GA2", "EI1", "EI2", "GJ")}
        kind = trial % 3
        rhoI = pick() if kind == 0 else tuple(pick() for _ in range(3)) if kind == 1 else \
            tuple(tuple(row) for row in np.diag([pick(), pick(), pick()]) + (trial % 5 == 0) * np.eye(3)[::-1])
        rhoA = pick() if rng.random() < 0.2 else 1.0
        kw = dict(stiff, rhoA=rhoA, rhoI=rhoI, name="s")
        try:
            Section(**kw)
            new = None
        except ValueError as e:
            new = str(e)
        # the old checks on the same values, bypassing __post_init__
        obj = object.__new__(Section)
        for k, v in dict(kw, C_full=None).items():
            object.__setattr__(obj, k, v)
        assert new == _old_section_checks(obj), kw
        checked += 1
        rejected += new is not None
    assert rejected > 100 and checked - rejected > 100  # both outcomes exercised


def test_the_diagonal_check_is_exact_where_the_eigensolver_underflows():
    """The one difference: a diagonal stiffness spanning more than LAPACK's range (5e-324 and 1e300)
    is positive definite, and is now accepted; the eigensolver scaled the 5e-324 to 0 and rejected it."""
    stiff = dict(EA=1.0, GA1=5e-324, GA2=1e300, EI1=1.0, EI2=1.0, GJ=1.0)
    assert np.linalg.eigvalsh(np.diag(list(stiff.values()))).min() == 0.0
    s = Section(**stiff, rhoA=1.0, rhoI=1.0)
    assert s.C.diagonal().min() == 5e-324 > 0.0


def test_a_full_stiffness_matrix_is_still_checked_by_the_eigensolver():
    C = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    C[0, 1] = C[1, 0] = 2.0  # symmetric, eigenvalues 3 and -1: indefinite with positive diagonal
    with pytest.raises(ValueError, match="positive definite"):
        Section(C_full=C.tolist(), rhoA=1.0, rhoI=1.0, name="c")
    C[0, 1] = C[1, 0] = 0.5
    Section(C_full=C.tolist(), rhoA=1.0, rhoI=1.0, name="c")
    C[1, 0] = 0.4
    with pytest.raises(ValueError, match="symmetric"):
        Section(C_full=C.tolist(), rhoA=1.0, rhoI=1.0, name="c")


# ---- the mass and its factorisation kept between cases -----------------------------------------
def _initial_accelerations(system, model):
    from gebeam.solver import _apply_initial

    state = system.initial_state()
    _apply_initial(system, state, model)
    gb.integrators.Newmark().initial_accelerations(system, state)
    return state.a.copy(), state.A.copy()


@pytest.mark.parametrize("path, sets, mass_kept", [
    (P4, ["sections.spaghetti.EI1=250.0", "loads[0].force[0]=3.0"], True),  # the mass is the base's
    (P4, ["sections.spaghetti.rhoA=2.0"], False),  # a new mass: factorised again
    (P1, ["sections.flexible.EI1=900.0", "damping[0].mu=0.7"], True),  # supports, damping, a hat load
    (P1, ["lumped_mass=true"], False),
])
def test_initial_accelerations_with_the_kept_mass_equal_a_fresh_systems(path, sets, mass_kept):
    """update_model keeps the mass matrix (and initial_accelerations its SuperLU) exactly when the
    element and point masses are the base's to the bit: the accelerations equal those of a System
    built fresh for the variant, to the bit (the same factors of the same matrix, the same solve)."""
    text = path.read_text()
    base, _ = loads_model(text, path.name)
    model, _ = loads_model(text, path.name, sets)
    system = System(base.discretize())
    _initial_accelerations(system, base)
    M, lu = system.mass_matrix, system._mass_lu
    assert lu is not None
    system.update_model(model)
    a, A = _initial_accelerations(system, model)
    assert (system.mass_matrix is M) == mass_kept and (system._mass_lu[2] is lu[2]) == mass_kept
    fresh = System(model.discretize())
    a0, A0 = _initial_accelerations(fresh, model)
    assert a.tobytes() == a0.tobytes() and A.tobytes() == A0.tobytes()
    assert (fresh.mass_matrix != system.mass_matrix).nnz == 0


def test_update_model_refuses_moved_node_sets():
    """The supports and loads find their nodes by the node sets' names: a variant whose node set
    holds other nodes gets a new System (the sweep's fallback), not the old nodes."""
    text = P4.read_text().replace('nodes = "beam.start"', 'nodes = "tip"') + \
        '\n[[node_sets]]\nname = "tip"\nnear = [[6.0, 0.0, 0.0]]\n'
    base, _ = loads_model(text, "p4.toml")
    moved, _ = loads_model(text, "p4.toml", ["node_sets[0].near=[[0.0, 8.0, 0.0]]"])
    system = System(base.discretize())
    with pytest.raises(ValueError, match="update_model needs the same node sets"):
        system.update_model(moved)


# ---- update_model without a discretisation -------------------------------------------------------
def _arrays(obj, path, out, depth=0):
    """Every array, number and string reachable from a System or Discretization (not the model)."""
    import dataclasses

    if isinstance(obj, np.ndarray):
        out[path] = (obj.dtype.str, obj.shape, obj.tobytes())
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _arrays(v, f"{path}.{k}", out, depth + 1)
    elif isinstance(obj, (list, tuple)) and depth < 6:
        for i, v in enumerate(obj):
            _arrays(v, f"{path}[{i}]", out, depth + 1)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, gb.Model) and depth < 6:
        for f in dataclasses.fields(obj):
            if f.name != "model":
                _arrays(getattr(obj, f.name), f"{path}.{f.name}", out, depth + 1)
    elif isinstance(obj, (int, float, bool, str, bytes)) or obj is None:
        out[path] = repr(obj)
    return out


def _system_arrays(system):
    out = _arrays(system.disc, "disc", {})
    for k, v in vars(system).items():
        if k not in ("disc", "_mass", "_mass_lu", "loads"):
            _arrays(v, k, out)
    for i, (_, follower, nodes, F) in enumerate(system.loads):  # the amplitudes: the model's own
        _arrays((follower, nodes, F), f"loads[{i}]", out)
    return out


# consecutive cases of one System: what changes, and whether the stiffness-only path applies (None:
# update_model refuses the variant, or none was made for the model yet, and a new System is made)
CHAIN = [
    (P4, ["sections.spaghetti.EI1=250.0", "sections.spaghetti.EI2=250.0"], True),
    (P4, ["sections.spaghetti.EI1=900.0", "sections.spaghetti.GJ=7.5"], True),
    (P4, ["sections.spaghetti.C=[[1e4,0,0,0,0,0],[0,1e4,0,0,0,0],[0,0,2e4,0,0,0],[0,0,0,500.0,0,0],"
          "[0,0,0,0,400.0,0],[0,0,0,0,0,500.0]]"], True),
    (P4, ["loads[0].force[0]=4.0", "loads[0].amplitude.t1=1.5"], True),  # new loads: their arrays again
    (P4, ["loads[0].force[0]=4.0", "loads[0].amplitude.t1=1.5", "sections.spaghetti.EA=2e4"], True),
    (P4, ["sections.spaghetti.rhoA=2.0"], False),  # a new mass: discretised
    (P4, ["sections.spaghetti.rhoA=2.0", "sections.spaghetti.EI1=300.0"], True),
    (P4, ["sections.spaghetti.rhoI=[1.0, 2.0, 3.0]"], False),
    (P4, ["lumped_mass=true"], False),
    (P4, ["lumped_mass=true", "sections.spaghetti.EI2=100.0"], True),
    (P4, ["masses=[{nodes = \"beam.end\", mass = 3.0, J = [1.0, 1.0, 2.0]}]"], None),  # refused: a new System
    (P4, ["masses=[{nodes = \"beam.end\", mass = 3.0, J = [1.0, 1.0, 2.0]}]", "sections.spaghetti.EI1=1e3"], True),
    (P4, ["masses=[{nodes = \"beam.end\", mass = 2.0, J = [1.0, 1.0, 2.0]}]"], False),
    (P4, ["analysis.dt=0.05", "sections.spaghetti.EI1=1e3"], None),  # no point masses: a new System
    (P4, ["analysis.dt=0.02", "sections.spaghetti.EI1=2e3"], True),
    (P1, ["sections.flexible.EI1=900.0", "damping[0].mu=0.7"], None),  # another model: a System of its own
    (P1, ["sections.flexible.EI1=800.0", "damping[0].mu=0.1"], True),
    (P1, ["sections.flexible.rhoA=2.0"], False),
    (LEE, ["sections.lee.EI1=2.0e6"], False),
    (LEE, ["sections.lee.EI1=3.0e6", "loads[0].force[1]=-2.0"], True),
]


def test_update_model_of_a_stiffness_variant_equals_a_fresh_system(monkeypatch):
    """Along a chain of variants of one System (as a sweep's worker runs them), every array of the
    updated System and of its Discretization is a fresh System's for that variant, to the bit; and
    the variants whose masses, inertias, node sets and mesh are the last case's take the path that
    does not discretise (mesh.discretize not called)."""
    from gebeam import mesh

    calls = []
    real = mesh.discretize

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    systems = {}
    for path, sets, shortcut in CHAIN:
        model, _ = loads_model(path.read_text(), path.name, sets)
        system = systems.get(path)
        if system is not None:
            monkeypatch.setattr(mesh, "discretize", counted)
            calls.clear()
            try:
                system.update_model(model)
            except ValueError as e:
                assert shortcut is None and str(e).startswith("update_model needs"), (sets, e)
                system = None
            else:
                assert shortcut is not None and (calls == []) == shortcut, sets
            monkeypatch.setattr(mesh, "discretize", real)
        if system is None:
            systems[path] = system = System(model.discretize())
        fresh = System(model.discretize())
        a, b = _system_arrays(system), _system_arrays(fresh)
        assert a.keys() == b.keys()
        for k in a:
            assert a[k] == b[k], (sets, k)
        assert [ld[0] for ld in system.loads] == [ld.amplitude for ld in model.loads]
        assert all(x is y for x, y in zip((ld[0] for ld in system.loads), (ld.amplitude for ld in model.loads)))


def test_identical_means_the_same_values_to_the_bit():
    """system.identical, which lets update_model keep what it computed for the last model: the same
    types, numbers with the same sign of zero, containers, arrays and dataclasses element by element;
    a NaN only as the same object."""
    from gebeam.system import identical

    nan = float("nan")
    same = [(1.0, 1.0), (np.float64(2.5), np.float64(2.5)), ((1, "a", [2.0, None]), (1, "a", [2.0, None])),
            ({"a": 1.0, "b": [True]}, {"a": 1.0, "b": [True]}), (np.arange(3.0), np.arange(3.0)), (nan, nan),
            (gb.Section(EA=1, GA1=1, GA2=1, EI1=1, EI2=1, GJ=1, rhoI=(1.0, 2.0, 3.0)),
             gb.Section(EA=1, GA1=1, GA2=1, EI1=1, EI2=1, GJ=1, rhoI=(1.0, 2.0, 3.0)))]
    other = [(0.0, -0.0), (1.0, np.float64(1.0)), (1, 1.0), (1, True), (float("nan"), float("nan")), ([1.0], (1.0,)),
             ({"a": 1, "b": 2}, {"b": 2, "a": 1}), (np.arange(3.0), np.arange(3)), (np.zeros(2), np.zeros((1, 2))),
             (np.array([0.0]), np.array([-0.0])), ([1.0, 2.0], [1.0, 2.0, 3.0]), (object(), object()),
             (gb.Section(EA=1, GA1=1, GA2=1, EI1=1, EI2=1, GJ=1, rhoI=1.0),
              gb.Section(EA=1, GA1=1, GA2=1, EI1=1, EI2=1, GJ=1, rhoI=1))]
    for a, b in same:
        assert identical(a, b) and identical(b, a), (a, b)
    for a, b in other:
        assert not identical(a, b) and not identical(b, a), (a, b)


# ---- the embedded cluster's settings -----------------------------------------------------------
def test_local_cluster_settings_reach_the_scheduler_and_the_workers():
    """A real LocalCluster of 2 worker processes: the workers' profiler is off and their memory
    watched every second, the scheduler's event loop ticks every second (Dask's default: 20 ms)."""
    pytest.importorskip("distributed")
    import dask
    from distributed import Client

    from gebeam.parameter_sweep import CLUSTER_CONFIG, local_cluster

    with local_cluster(2) as cluster, Client(cluster) as client:
        got = client.run(lambda: (dask.config.get("distributed.worker.profile.enabled"),
                                  dask.config.get("distributed.worker.memory.monitor-interval")))
        assert len(got) == 2 and set(got.values()) == {(False, "1s")}
        assert client.run_on_scheduler(lambda dask_scheduler: dask_scheduler._tick_interval) == 1.0
    assert dask.config.get("distributed.worker.profile.enabled") is True  # this process' settings untouched
    assert CLUSTER_CONFIG["distributed.admin.tick.interval"] == "1s"


FINAL_OUTPUTS = "".join(
    f'[[outputs]]\nname = "{q}"\nquantity = "{q}"\nstat = "final"\n'
    for q in ("kinetic_energy", "strain_energy", "total_energy", "external_work", "damping_work", "linear_momentum_x",
              "linear_momentum_y", "angular_momentum_z"))
P3F = EXAMPLES["p3_follower_vs_dead"].cases[0].model_file  # a follower load
# (model, fixed --set values, the parameter's key and values, a node): damping, generalised-alpha,
# a time step that Newton cuts (P4 at dt = 2.5: sub-steps on the Python path), a prescribed
# rotation given by a formula, a follower load
FINAL_CASES = [
    (P1, ["analysis.t_end=1.0", "analysis.dt=0.25"], "damping[0].mu", [0.1, 0.5], "beam.end"),
    (P1, ["analysis.t_end=1.0", "analysis.dt=0.25", "analysis.integrator=generalized_alpha"],
     "sections.flexible.EI1", [1.0, 2.0], "beam.end"),
    (P4, ["analysis.t_end=5.0", "analysis.dt=2.5"], "sections.spaghetti.EI1", [250.0, 500.0], "beam.end"),
    (SPIN, ["analysis.t_end=0.2"], "sections.kane.rhoA", [1.0, 2.0], "beam.end"),
    (P3F, ["analysis.t_end=0.05"], "loads[0].force[1]", [-1.0, -2.0], "beam.end"),
]


@pytest.mark.parametrize("path, fixed, key, vals, node", FINAL_CASES)
def test_a_case_of_final_outputs_stores_two_steps_and_equals_a_full_run(path, fixed, key, vals, node,
                                                                          monkeypatch):
    """Stored steps do not steer the march: a case whose outputs read the last step alone runs with
    ``output_every = FINAL_ONLY`` (checked: two steps stored) and its outputs equal, to the bit, the
    last stored step of ``gebeam.run`` storing every step with the same --set values.  With a
    rotation among the outputs the case stores every step: ``rz`` of the last step alone differs
    from ``rz`` of the whole history in its last bits (a matrix product over the stored steps)."""
    from gebeam import analysis as an
    from gebeam import study as S

    stored, real = [], an.run

    def run(model, analysis, **kw):
        res = real(model, analysis, **kw)
        stored.append((analysis.output_every, res.t.size))
        return res

    monkeypatch.setattr(an, "run", run)
    for extra, final_only in (("ux", True), ("rz", False)):
        text = (f'model = "{path.as_posix()}"\nset = {fixed!r}\n[[parameters]]\nkey = "{key}"\n'
                f'values = {vals!r}\n' + FINAL_OUTPUTS +
                f'[[outputs]]\nname = "x_end"\nquantity = "x"\nnode = "{node}"\nstat = "final"\n'
                f'[[outputs]]\nname = "extra"\nquantity = "{extra}"\nnode = "{node}"\nstat = "final"\n'
                ).replace("'", '"')
        study = S.loads_study(text)
        cuts = 0
        for case in range(study.n_cases):
            row = S.run_case(study.parts, study.case_overrides(case))
            assert row["status"] == "completed", row["message"]
            model, analysis = loads_model(path.read_text(), path.name, study.overrides(case))
            full = real(model, analysis)
            assert analysis.output_every == 1 and full.t.size > 2
            assert stored[-1] == ((S.FINAL_ONLY, 2) if final_only else (1, full.t.size))
            cuts += int(full.info["step_cuts"])
            for o in study.outputs:
                assert row["outputs"][o.name] == o.evaluate(full), (case, o.name)
            assert row["newton_iterations"] == int(np.sum(full.data["newton_iterations"]))
        if path == P4:
            assert cuts > 0  # the step cuts' Python path was taken
