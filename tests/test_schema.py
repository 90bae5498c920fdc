"""The model format's JSON Schema (``gebeam schema``, for editors): it accepts every built-in
example's model file, rejects what the loader rejects key by key (property-based, with the same bad
files as tests/test_bad_input_property.py), and the command writes it and the documentation."""

from __future__ import annotations

import contextlib
import copy
import importlib.util
import io
import json
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from gebeam import cli
from gebeam.examples import MODEL_DIR
from gebeam.io import model_file as mf

jsonschema = pytest.importorskip("jsonschema")

SCHEMA = mf.json_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)
HERE = Path(__file__).resolve().parent


def _bad_inputs():
    """tests/test_bad_input_property.py, loaded by path (its strategies and base model)."""
    spec = importlib.util.spec_from_file_location("bad_input_property", HERE / "test_bad_input_property.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BAD = _bad_inputs()


def run(*args):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        status = cli.main([str(a) for a in args])
    return status, out.getvalue(), err.getvalue()


def test_the_schema_is_a_valid_json_schema():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["$schema"].endswith("2020-12/schema") and SCHEMA["additionalProperties"] is False
    assert SCHEMA["properties"]["schema_version"]["const"] == mf.SCHEMA_VERSION


@pytest.mark.parametrize("path", sorted(MODEL_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_every_built_in_model_file_is_valid(path):
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    VALIDATOR.validate(data)


def test_the_base_model_of_the_bad_input_tests_is_valid():
    VALIDATOR.validate(BAD.BASE)


@pytest.mark.parametrize("change, where", [
    (lambda d: d["beams"][0].update(n_element=2), "n_element"),  # a typo
    (lambda d: d["beams"][0].update(n_elements=2.5), "n_elements"),  # wrong type
    (lambda d: d["beams"][0].update(type="lin"), "type"),  # unknown tag
    (lambda d: d["beams"][0].update(end=[1.0, 0.0]), "end"),  # 2 values for 3
    (lambda d: d["sections"]["steel"].update(EA=-1.0), "EA"),  # out of range
    (lambda d: d["analysis"]["newton"].update(rtol=2.0), "rtol"),
    (lambda d: d.update(schema_version=2), "schema_version"),
    (lambda d: d["loads"][0].update(amplitude={"type": "expression"}), "formula"),  # missing key
    (lambda d: d["loads"][0].update(amplitude=True), "amplitude"),
    (lambda d: d["supports"][0].update(dofs=["ux", "uw"]), "dofs"),
    (lambda d: d["sections"]["steel"].pop("GJ"), "GJ"),  # required without C
    (lambda d: d.update(beams=[]), "beams"),
])
def test_the_schema_rejects_a_bad_file(change, where):
    data = copy.deepcopy(BAD.BASE)
    change(data)
    errors = list(VALIDATOR.iter_errors(data))
    assert errors, where
    with pytest.raises(mf.ModelFileError):  # and so does the loader
        mf._validate(data, "m.toml")


@pytest.mark.parametrize("category", ["wrong type", "missing key", "unknown key"])
def test_what_the_loader_rejects_key_by_key_the_schema_rejects(category):
    """The bad files of tests/test_bad_input_property.py that one key makes bad (a wrong type, a missing
    or unknown key): the editor's schema flags each of them too (what needs several keys or the mesh is
    left to the loader)."""

    @settings(max_examples=150, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(case=BAD.CATEGORIES[category])
    def check(case):
        data, key = case
        with pytest.raises(mf.ModelFileError):
            mf._validate(copy.deepcopy(data), "m.toml")
        assert not VALIDATOR.is_valid(data), (key, data)

    check()


def test_schema_directive_and_key_are_accepted():
    """The editor's ways of naming the schema inside a model file are no error for gebeam."""
    text = (MODEL_DIR / "p2_robot_arm.toml").read_text(encoding="utf-8")
    plain = mf.loads_model(text)
    assert mf.loads_model("#:schema ./gebeam-model.schema.json\n" + text) == plain
    assert mf.loads_model('"$schema" = "gebeam-model.schema.json"\n' + text) == plain
    VALIDATOR.validate(tomllib.loads('"$schema" = "gebeam-model.schema.json"\n' + text))


def test_every_table_is_documented_and_listed():
    """mf.TABLES (what the documentation test walks) holds every table class of the format."""
    def subclasses(c):
        return {c} | {s for d in c.__subclasses__() for s in subclasses(d)}

    tables = {c for c in subclasses(mf._Table) if not c.__name__.startswith("_")}
    assert tables == set(mf.TABLES)


# ----------------------------------------------------------------------------------------------
# the command
# ----------------------------------------------------------------------------------------------
def test_gebeam_schema_to_stdout_and_to_a_file(tmp_path):
    status, out, err = run("schema")
    assert status == 0 and err == "" and json.loads(out) == SCHEMA
    path = tmp_path / "gebeam-model.schema.json"
    status, out, err = run("schema", "-o", path)
    assert status == 0 and out.strip() == str(path) and json.loads(path.read_text()) == SCHEMA
    status, out, err = run("schema", "-o", path)  # exists: not replaced without --overwrite
    assert status == 2 and "exists; use --overwrite" in err and "Traceback" not in err
    assert run("schema", "-o", path, "--overwrite")[0] == 0
    status, _, err = run("schema", "-o", tmp_path / "nowhere" / "s.json")
    assert status == 2 and "no such directory" in err


def test_gebeam_schema_markdown_is_the_committed_doc(tmp_path):
    status, out, _ = run("schema", "--markdown")
    doc = (HERE.parent / "docs" / "model-format.md").read_text(encoding="utf-8")
    assert status == 0 and out == doc, \
        "docs/model-format.md is stale: gebeam schema --markdown -o docs/model-format.md --overwrite"
