"""Bad model files, tried hard (hypothesis): every broken file gets one line on stderr naming the
key, exit status 2, no traceback, and no results file created or touched.

A valid model file is mutated in one place: wrong types, missing and unknown keys, NaN and
infinity, zero and negative stiffness or inertia, empty meshes, undefined node sets and sections,
duplicate names, supports and prescribed motions on the same DOF, absurd steps and end times.
The checks go through the in-process entry point ``gebeam.cli.main`` (fast: ~20 ms a case) and,
for a few cases, through a real ``python -m gebeam`` subprocess.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gebeam import cli
from gebeam.io.model_file import dumps_toml

BASE = {
    "schema_version": 1,
    "sections": {"steel": {"EA": 1e4, "GA1": 1e4, "GA2": 1e4, "EI1": 100.0, "EI2": 100.0, "GJ": 100.0,
                           "rhoA": 1.0, "rhoI": [1.0, 1.0, 2.0]}},
    "beams": [{"name": "beam", "type": "line", "start": [0.0, 0.0, 0.0], "end": [1.0, 0.0, 0.0],
               "n_elements": 2, "order": 1, "section": "steel"}],
    "node_sets": [{"name": "tip", "nodes": [2]}],
    "supports": [{"nodes": "beam.start", "dofs": "all"}],
    "loads": [{"type": "point", "nodes": "beam.end", "force": [0.0, -1.0, 0.0],
               "amplitude": {"type": "ramp", "t1": 0.02}}],
    "damping": [{"mu": 0.1, "kind": "linear"}],
    "analysis": {"kind": "dynamic", "t_end": 0.02, "dt": 0.01, "newton": {"rtol": 1e-9, "max_iter": 25}},
}

# leaves by kind: path -> shown as in the error messages (beams[0].start, sections.steel.EA)
FLOATS = [("sections", "steel", k) for k in ("EA", "GA1", "GA2", "EI1", "EI2", "GJ", "rhoA")] + [
    ("analysis", "t_end"), ("analysis", "dt"), ("analysis", "newton", "rtol"), ("damping", 0, "mu"),
    ("loads", 0, "amplitude", "t1")]
VECTORS = [("beams", 0, "start"), ("beams", 0, "end"), ("loads", 0, "force"), ("sections", "steel", "rhoI")]
INTS = [("beams", 0, "n_elements"), ("beams", 0, "order"), ("analysis", "newton", "max_iter"),
        ("schema_version",)]
STRINGS = [("beams", 0, "name"), ("beams", 0, "section"), ("beams", 0, "type"), ("supports", 0, "nodes"),
           ("loads", 0, "nodes"), ("loads", 0, "type"), ("analysis", "kind"), ("damping", 0, "kind"),
           ("node_sets", 0, "name")]
REQUIRED = [("schema_version",), ("beams",), ("sections", "steel", "EA"), ("sections", "steel", "GJ"),
            ("beams", 0, "name"), ("beams", 0, "type"), ("beams", 0, "start"), ("beams", 0, "end"),
            ("beams", 0, "section"), ("supports", 0, "nodes"), ("loads", 0, "nodes"), ("loads", 0, "type"),
            ("node_sets", 0, "name"), ("damping", 0, "mu")]
TABLES = [(), ("sections", "steel"), ("beams", 0), ("supports", 0), ("loads", 0), ("loads", 0, "amplitude"),
          ("analysis",), ("analysis", "newton"), ("damping", 0), ("node_sets", 0)]
STIFFNESS = [("sections", "steel", k) for k in ("EA", "GA1", "GA2", "EI1", "EI2", "GJ")]


def key_path(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def mutate(path, value=None, delete=False, base=BASE):
    d = copy.deepcopy(base)
    o = d
    for k in path[:-1]:
        o = o[k]
    if delete:
        del o[path[-1]]
    else:
        o[path[-1]] = value
    return d


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
not_number = st.one_of(st.text(max_size=5), st.booleans(), st.lists(finite, min_size=1, max_size=3),
                       st.just({"a": 1}))
not_string = st.one_of(finite, st.booleans(), st.integers(-5, 5), st.lists(st.text(max_size=3), min_size=1,
                                                                          max_size=2))
not_int = st.one_of(st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v != int(v)),
                    st.text(max_size=3), st.booleans(), st.lists(st.integers(), min_size=1, max_size=2))
not_vector = st.one_of(finite, st.text(max_size=3), st.lists(finite, min_size=0, max_size=2),
                       st.lists(finite, min_size=4, max_size=6), st.lists(st.text(max_size=2), min_size=3,
                                                                          max_size=3))
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])


@st.composite
def wrong_type(draw):
    kind = draw(st.sampled_from(["float", "int", "string", "vector", "rhoI"]))
    if kind == "rhoI":  # one number, three numbers or a 3x3 matrix are all valid
        path = ("sections", "steel", "rhoI")
        value = draw(st.one_of(st.text(max_size=3), st.booleans(), st.lists(finite, min_size=4, max_size=5),
                               st.lists(finite, min_size=2, max_size=2)))
    if kind == "float":
        path, value = draw(st.sampled_from(FLOATS)), draw(not_number)
    elif kind == "int":
        path, value = draw(st.sampled_from(INTS)), draw(not_int)
    elif kind == "string":
        path, value = draw(st.sampled_from(STRINGS)), draw(not_string)
    elif kind == "vector":
        path, value = draw(st.sampled_from(VECTORS[:-1])), draw(not_vector)
    return mutate(path, value), key_path(path)


@st.composite
def missing_key(draw):
    path = draw(st.sampled_from(REQUIRED))
    return mutate(path, delete=True), key_path(path)


@st.composite
def unknown_key(draw):
    table = draw(st.sampled_from(TABLES))
    name = "x_" + draw(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8))
    value = draw(st.one_of(finite, st.text(max_size=4), st.booleans(), st.lists(finite, max_size=3)))
    return mutate(table + (name,), value), name


@st.composite
def not_finite(draw):
    if draw(st.booleans()):
        path = draw(st.sampled_from(FLOATS))
        return mutate(path, draw(non_finite)), key_path(path)
    path = draw(st.sampled_from(VECTORS))
    i = draw(st.integers(0, 2))
    vec = list(copy.deepcopy(BASE)[path[0]][path[1]][path[2]])
    vec[i] = draw(non_finite)
    return mutate(path, vec), key_path(path) + f"[{i}]"


@st.composite
def bad_stiffness_or_inertia(draw):
    if draw(st.booleans()):
        path = draw(st.sampled_from(STIFFNESS))  # stiffness must be > 0
        value = draw(st.one_of(st.just(0.0), st.just(-0.0), st.floats(max_value=-1e-300, min_value=-1e300)))
        return mutate(path, value), key_path(path)
    value = draw(st.floats(max_value=-1e-300, min_value=-1e300))  # inertia must be >= 0
    if draw(st.booleans()):
        return mutate(("sections", "steel", "rhoA"), value), "sections.steel.rhoA"
    i = draw(st.integers(0, 2))
    rho = [1.0, 1.0, 2.0]
    rho[i] = value
    return mutate(("sections", "steel", "rhoI"), rho), "sections.steel.rhoI"


@st.composite
def empty_mesh(draw):
    case = draw(st.sampled_from(["no beams", "n_elements", "zero length", "one point"]))
    if case == "no beams":
        return mutate(("beams",), []), "beams"
    if case == "n_elements":
        return mutate(("beams", 0, "n_elements"), draw(st.integers(-10**6, 0))), "beams[0].n_elements"
    if case == "zero length":
        p = draw(st.lists(finite.filter(lambda v: abs(v) < 1e12), min_size=3, max_size=3))
        d = mutate(("beams", 0, "start"), p)
        d["beams"][0]["end"] = list(p)
        return d, "beams[0]"
    d = copy.deepcopy(BASE)
    d["beams"][0] = {"name": "beam", "type": "polyline", "points": [[0.0, 0.0, 0.0]], "section": "steel"}
    return d, "beams[0].points"


undefined_name = st.text(alphabet="abcdefghijklmnopqrstuvwxyz._", min_size=1, max_size=10).filter(
    lambda s: s not in ("all", "beam", "beam.start", "beam.end", "start", "end", "tip", "steel"))


@st.composite
def undefined_reference(draw):
    path = draw(st.sampled_from([("supports", 0, "nodes"), ("loads", 0, "nodes"), ("beams", 0, "section")]))
    return mutate(path, draw(undefined_name)), key_path(path)


@st.composite
def duplicate_name(draw):
    d = copy.deepcopy(BASE)
    case = draw(st.sampled_from(["beam", "node set", "automatic node set"]))
    if case == "beam":
        other = dict(d["beams"][0], start=[0.0, 1.0, 0.0], end=[1.0, 1.0, 0.0])
        d["beams"].insert(draw(st.integers(0, 1)), other)
        return d, "beams[1].name"
    if case == "node set":
        d["node_sets"].append({"name": "tip", "nodes": [draw(st.integers(0, 2))]})
        return d, "node_sets[1].name"
    d["node_sets"][0]["name"] = draw(st.sampled_from(["all", "beam", "beam.start", "beam.end", "start", "end"]))
    return d, "node_sets[0].name"


@st.composite
def conflicting_dofs(draw):
    d = copy.deepcopy(BASE)
    where = draw(st.sampled_from(["beam.start", "start"]))  # both name node 0, clamped by supports[0]
    if draw(st.booleans()):
        d["prescribed"] = [{"type": "displacement", "nodes": where, "dof": draw(st.sampled_from(["ux", "uy", "uz"])),
                            "amplitude": draw(finite)}]
    else:
        d["prescribed"] = [{"type": "rotation", "nodes": where, "amplitude": draw(finite)}]
    return d, "prescribed[0]"


@st.composite
def absurd_time(draw):
    key = draw(st.sampled_from(["t_end", "dt"]))
    value = draw(st.one_of(st.just(0.0), st.floats(max_value=-1e-300, min_value=-1e300), non_finite))
    return mutate(("analysis", key), value), f"analysis.{key}"


CATEGORIES = {
    "wrong type": wrong_type(), "missing key": missing_key(), "unknown key": unknown_key(),
    "not finite": not_finite(), "stiffness/inertia": bad_stiffness_or_inertia(), "empty mesh": empty_mesh(),
    "undefined reference": undefined_reference(), "duplicate name": duplicate_name(),
    "conflicting DOFs": conflicting_dofs(), "absurd time": absurd_time(),
}


def run_cli(model: dict, workdir: Path, existing: bool):
    """Write the model, run ``gebeam run`` in process; returns (status, stderr, stdout, results path)."""
    model_path = workdir / "model.toml"
    model_path.write_text(dumps_toml(model))
    out = workdir / "model.h5"
    args = ["run", str(model_path), "-o", str(out), "--quiet"]
    if existing:
        args.append("--overwrite")
    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        status = cli.main(args)
    return status, err.getvalue(), std.getvalue(), out


def check_rejected(model, key, workdir: Path, existing: bool):
    out = workdir / "model.h5"
    if out.exists():
        out.unlink()
    if existing:  # a results file from before must not be touched, even with --overwrite
        out.write_bytes(b"earlier results")
        os.utime(out, ns=(1_000_000_000, 1_000_000_000))
    status, err, std, out = run_cli(model, workdir, existing)
    assert status == 2, (key, status, err)
    assert "Traceback" not in err and std == "", (key, err, std)
    lines = err.strip().splitlines()
    assert len(lines) == 1, (key, err)
    assert lines[0].startswith("gebeam run: error: ") and str(workdir / "model.toml") in lines[0], lines[0]
    assert key in lines[0], (key, lines[0])
    if existing:
        assert out.read_bytes() == b"earlier results" and out.stat().st_mtime_ns == 1_000_000_000
    else:
        assert not out.exists()
    assert sorted(p.name for p in workdir.iterdir()) == sorted(["model.toml"] + (["model.h5"] if existing else []))


def test_the_base_model_is_valid(tmp_path):
    status, err, _, out = run_cli(BASE, tmp_path, existing=False)
    assert status == 0 and err == "" and out.exists()


@pytest.mark.parametrize("category", list(CATEGORIES))
def test_bad_model_files_are_rejected_cleanly(category, tmp_path_factory):
    workdir = tmp_path_factory.mktemp("bad")

    @settings(max_examples=300, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(case=CATEGORIES[category], existing=st.booleans())
    def check(case, existing):
        model, key = case
        check_rejected(model, key, workdir, existing)

    check()


@pytest.mark.parametrize("analysis, key", [({"t_end": 1e300}, "analysis"), ({"dt": 1e-300}, "analysis"),
                                           ({"max_cuts": 1000}, "analysis.max_cuts")])
def test_absurd_step_counts_are_rejected(analysis, key, tmp_path):
    model = copy.deepcopy(BASE)
    model["analysis"].update(analysis)
    check_rejected(model, key, tmp_path, existing=False)


SUBPROCESS_CASES = [
    (mutate(("sections", "steel", "EA"), -1.0), "sections.steel.EA"),
    (mutate(("analysis", "dt"), math.nan), "analysis.dt"),
    (mutate(("beams", 0, "x_typo"), 1), "x_typo"),
]


@pytest.mark.parametrize("model, key", SUBPROCESS_CASES)
def test_bad_model_files_in_a_real_process(model, key, tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(dumps_toml(model))
    out = tmp_path / "model.h5"
    p = subprocess.run([sys.executable, "-m", "gebeam", "run", str(path), "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in p.stderr, p.stderr
    assert p.stdout == "" and not out.exists()
