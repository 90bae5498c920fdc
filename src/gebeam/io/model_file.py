"""Model files: TOML text for a :class:`~gebeam.model.Model` and its :class:`~gebeam.analysis.Analysis`.

One declarative schema (:data:`SCHEMA`) knows every key: its type, default, meaning, units and check.
Loading validates the whole file against it before anything runs; every problem becomes a
:class:`ModelFileError` whose message is one line, ``<file>: <key path>: <what is wrong>``.
The same schema generates ``docs/model-format.md`` (:func:`format_doc`).

>>> text = '''
... schema_version = 1
... [sections.steel]
... EA = 1e4
... GA1 = 1e4
... GA2 = 1e4
... EI1 = 500.0
... EI2 = 500.0
... GJ = 500.0
... rhoA = 1.0
... rhoI = [10.0, 10.0, 20.0]
... [[beams]]
... name = "arm"
... type = "line"
... start = [0, 0, 0]
... end = [10, 0, 0]
... n_elements = 5
... order = 2
... section = "steel"
... [[supports]]
... nodes = "arm.start"
... dofs = "all"
... [[loads]]
... type = "point"
... nodes = "arm.end"
... force = [0, -1, 0]
... amplitude = {type = "ramp", t1 = 1.0}
... [analysis]
... t_end = 1.0
... dt = 0.1
... '''
>>> model, analysis = loads_model(text, overrides=["analysis.dt=0.05"])
>>> model.beams[0].n_elements, analysis.dt
(5, 0.05)
>>> loads_model(dumps_model(model, analysis)) == (model, analysis)
True
>>> loads_model(text.replace("n_elements = 5", "n_element = 5"))
Traceback (most recent call last):
...
gebeam.io.model_file.ModelFileError: <string>: beams[0].n_element: unknown key (did you mean 'n_elements'?)
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..amplitudes import AMPLITUDES, Amplitude, Constant, Hat, Ramp, Rectangular, Sine, Table
from ..analysis import Analysis
from ..integrators import INTEGRATORS, Static
from ..model import (
    DOF_NAMES,
    Arc,
    Damping,
    DistributedLoad,
    Gravity,
    InitialVelocity,
    Line,
    Model,
    NodeSet,
    PointLoad,
    Polyline,
    PrescribedDisplacement,
    PrescribedRotation,
    Support,
)
from ..newton import NewtonSettings
from ..section import Section
from ..solver import MAX_CUTS, MAX_STEPS

__all__ = ["ModelFileError", "SCHEMA_VERSION", "load_model", "loads_model", "save_model", "dumps_model",
           "apply_overrides", "format_doc", "write_doc"]

SCHEMA_VERSION = 1


class ModelFileError(ValueError):
    """A model file (or an override, or a model to save) is not valid.

    ``str(error)`` is one line ``<file>: <key path>: <what is wrong>``; ``errors`` holds every problem
    found as ``(key path, what)`` pairs (the message shows the first and counts the others).
    """

    def __init__(self, source: str, errors: list[tuple[str, str]]):
        self.source = source
        self.errors = list(errors)
        path, what = self.errors[0]
        msg = f"{source}: {path}: {what}" if path else f"{source}: {what}"
        if len(self.errors) > 1:
            n = len(self.errors) - 1
            msg += f" (and {n} more error{'s' if n > 1 else ''})"
        super().__init__(msg)

    @property
    def path(self) -> str:
        return self.errors[0][0]


class _Invalid(Exception):
    def __init__(self, path, what):
        super().__init__(what)
        self.path, self.what = path, what


# ==============================================================================================
# value types
# ==============================================================================================
def _kind(v) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, (int, float)):
        return f"number {v!r}"
    if isinstance(v, str):
        return f"string {v!r}"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return type(v).__name__


def _fmt(v):
    """A Python value as TOML, for the documentation."""
    return _emit_value(v)


class Spec:
    """The type of a value: ``convert(value, path, ctx)`` checks and converts it, ``doc`` names it."""

    doc = ""

    def convert(self, v, path, ctx):  # pragma: no cover - abstract
        raise NotImplementedError


class _Float(Spec):
    doc = "float"

    def convert(self, v, path, ctx):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Invalid(path, f"expected a number, got {_kind(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise _Invalid(path, f"must be a finite number, got {v}")
        return v


class _Int(Spec):
    doc = "integer"

    def convert(self, v, path, ctx):
        if isinstance(v, bool) or not isinstance(v, int):
            raise _Invalid(path, f"expected an integer, got {_kind(v)}")
        return int(v)


class _Bool(Spec):
    doc = "boolean"

    def convert(self, v, path, ctx):
        if not isinstance(v, bool):
            raise _Invalid(path, f"expected true or false, got {_kind(v)}")
        return v


class _Str(Spec):
    def __init__(self, choices: Callable[[], list] | list | None = None):
        self._choices = choices

    @property
    def choices(self):
        return self._choices() if callable(self._choices) else self._choices

    @property
    def doc(self):
        return "string" if not self._choices else "one of " + ", ".join(f'"{c}"' for c in self.choices)

    def convert(self, v, path, ctx):
        if not isinstance(v, str):
            raise _Invalid(path, f"expected a string, got {_kind(v)}")
        ch = self.choices
        if ch is not None and v not in ch:
            raise _Invalid(path, f"{v!r} is not one of {', '.join(map(repr, ch))}{_suggest(v, ch)}")
        return v


class _List(Spec):
    """An array of ``item`` values, converted to a tuple (or a list with ``as_list``)."""

    def __init__(self, item: Spec, length: int | None = None, min_length: int = 0, as_list=False, doc=None):
        self.item, self.length, self.min_length, self.as_list = item, length, min_length, as_list
        self._doc = doc

    @property
    def doc(self):
        if self._doc:
            return self._doc
        n = f"{self.length} " if self.length else ""
        return f"array of {n}{self.item.doc}s"

    def convert(self, v, path, ctx):
        if not isinstance(v, list):
            raise _Invalid(path, f"expected {self.doc}, got {_kind(v)}")
        if self.length is not None and len(v) != self.length:
            raise _Invalid(path, f"expected {self.length} values, got {len(v)}")
        if len(v) < self.min_length:
            n = self.min_length
            raise _Invalid(path, f"expected at least {n} value{'s' if n > 1 else ''}, got {len(v)}")
        out = [self.item.convert(x, f"{path}[{i}]", ctx) for i, x in enumerate(v)]
        return out if self.as_list else tuple(out)


FLOAT, INT, BOOL, STR = _Float(), _Int(), _Bool(), _Str()
VEC3 = _List(FLOAT, 3, doc="array of 3 floats")


class _Either(Spec):
    """One of several specs chosen by the TOML type of the value (number, string, array, table)."""

    def __init__(self, options: dict, doc: str):
        self.options, self.doc = options, doc

    def convert(self, v, path, ctx):
        kind = ("table" if isinstance(v, dict) else "array" if isinstance(v, list) else
                "string" if isinstance(v, str) else "boolean" if isinstance(v, bool) else
                "number" if isinstance(v, (int, float)) else "other")
        if kind not in self.options:
            raise _Invalid(path, f"expected {self.doc}, got {_kind(v)}")
        return self.options[kind].convert(v, path, ctx)


class _RhoI(Spec):
    doc = "float, array of 3 floats, or 3x3 array"

    def convert(self, v, path, ctx):
        if isinstance(v, list) and v and all(isinstance(r, list) for r in v):
            return _List(_List(FLOAT, 3), 3).convert(v, path, ctx)
        if isinstance(v, list):
            return VEC3.convert(v, path, ctx)
        return FLOAT.convert(v, path, ctx)


# ----------------------------------------------------------------------------------------------
REQUIRED = object()


@dataclass
class Key:
    """One key of a table: type, default (``REQUIRED`` if it must be given), meaning, units, check.

    ``check(value) -> str | None`` returns what is wrong with a converted value (or None).
    """

    name: str
    spec: Spec
    default: Any = REQUIRED
    doc: str = ""
    units: str = "-"
    check: Callable | None = None
    default_doc: str | None = None

    def default_text(self):
        if self.default_doc is not None:
            return self.default_doc
        if self.default is REQUIRED:
            return "required"
        if self.default is None:
            return "none"
        return f"`{_fmt(self.default)}`"


def _suggest(name, valid):
    close = difflib.get_close_matches(str(name), [str(v) for v in valid], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


class TableSpec(Spec):
    """A TOML table with known keys.  ``build(clean, path, ctx)`` turns the converted dict into an
    object (a ``ValueError`` there becomes an error at the table's path); ``check(clean, path)``
    raises :class:`_Invalid` for problems that involve several keys."""

    def __init__(self, title, keys, doc="", build=None, check=None, extra=None):
        self.title, self.keys, self.table_doc = title, list(keys), doc
        self.build, self.check, self.extra = build, check, extra
        self.doc = "table"

    @property
    def names(self):
        return [k.name for k in self.keys]

    def convert(self, v, path, ctx):
        if not isinstance(v, dict):
            raise _Invalid(path, f"expected a table, got {_kind(v)}")
        p = (path + ".") if path else ""
        clean, ok = {}, True
        known = {k.name: k for k in self.keys}
        extra = self.extra(v) if self.extra else {}
        for name in v:
            if name not in known and name not in extra:
                valid = list(known) + list(extra)
                hint = _suggest(name, valid) or f"; valid keys: {', '.join(valid)}"
                ctx.errors.append((p + name, "unknown key" + hint))
                ok = False
        for k in self.keys:
            if k.name not in v:
                if k.default is REQUIRED:
                    ctx.errors.append((p + k.name, "missing key"))
                    ok = False
                else:
                    clean[k.name] = copy.copy(k.default)
                continue
            try:
                val = k.spec.convert(v[k.name], p + k.name, ctx)
                if k.check is not None:
                    why = k.check(val)
                    if why:
                        raise _Invalid(p + k.name, why)
                clean[k.name] = val
            except _Invalid as e:
                ctx.errors.append((e.path, e.what))
                ok = False
            except _Skip:
                ok = False
        for name, spec in extra.items():
            if name in v:
                try:
                    clean[name] = spec.convert(v[name], p + name, ctx)
                except _Invalid as e:
                    ctx.errors.append((e.path, e.what))
                    ok = False
        if not ok:
            raise _Skip()
        if self.check is not None:
            self.check(clean, path)
        if self.build is not None:
            try:
                return self.build(clean, path, ctx)
            except (ValueError, TypeError) as e:
                raise _Invalid(path, str(e)) from None
        return clean


class _Skip(Exception):
    """A nested table had errors (already recorded); its parent goes on with the other keys."""


def _convert(spec, v, path, ctx):
    """Convert ``v``, recording an error and returning None if it is invalid."""
    try:
        return spec.convert(v, path, ctx)
    except _Invalid as e:
        ctx.errors.append((e.path, e.what))
    except _Skip:
        pass
    return None


class Tagged(Spec):
    """A table whose ``type`` key selects one of several table specs."""

    def __init__(self, title, variants: dict, doc="", tag="type"):
        self.title, self.variants, self.table_doc, self.tag = title, variants, doc, tag
        self.doc = "table"

    def convert(self, v, path, ctx):
        if not isinstance(v, dict):
            raise _Invalid(path, f"expected a table, got {_kind(v)}")
        p = (path + ".") if path else ""
        if self.tag not in v:
            raise _Invalid(p + self.tag, f"missing key (one of {', '.join(map(repr, self.variants))})")
        t = v[self.tag]
        if not isinstance(t, str) or t not in self.variants:
            raise _Invalid(p + self.tag, f"{t!r} is not one of {', '.join(map(repr, self.variants))}"
                           + (_suggest(t, self.variants) if isinstance(t, str) else ""))
        rest = {k: x for k, x in v.items() if k != self.tag}
        return self.variants[t].convert(rest, path, ctx)


class ArrayOf(Spec):
    def __init__(self, item: Spec):
        self.item = item
        self.doc = "array of tables"

    def convert(self, v, path, ctx):
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise _Invalid(path, f"expected an array of tables ([[{path}]]), got {_kind(v)}")
        out = [_convert(self.item, x, f"{path}[{i}]", ctx) for i, x in enumerate(v)]
        if any(x is None for x in out):
            raise _Skip()
        return out


class NamedTables(Spec):
    """A table of named sub-tables (``[sections.steel]``)."""

    def __init__(self, item: Spec):
        self.item = item
        self.doc = "table of tables"

    def convert(self, v, path, ctx):
        if not isinstance(v, dict) or not all(isinstance(x, dict) for x in v.values()):
            raise _Invalid(path, f"expected named tables ([{path}.NAME]), got {_kind(v)}")
        out = {}
        for name, x in v.items():
            out[name] = _convert(self.item, x, f"{path}.{_key(name)}", ctx)
        if any(x is None for x in out.values()):
            raise _Skip()
        return out


@dataclass
class _Context:
    errors: list = field(default_factory=list)
    section_name: str = ""


# ==============================================================================================
# checks
# ==============================================================================================
def positive(v):
    return None if v > 0 else f"must be > 0, got {v:g}"


def nonnegative(v):
    return None if v >= 0 else f"must be >= 0, got {v:g}"


def at_least(n):
    def check(v):
        return None if v >= n else f"must be >= {n}, got {v}"
    return check


def in_range(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f"must be from {lo} to {hi}, got {v}"
    return check


def in_open_unit(v):
    return None if 0.0 < v < 1.0 else f"must lie in (0, 1), got {v:g}"


def nonzero_vector(v):
    return None if any(x != 0.0 for x in v) else "must not be the zero vector"


def _all_nonnegative(v):
    a = np.asarray(v, float)
    if a.ndim == 0:
        return nonnegative(float(a))
    if a.ndim == 1:
        return None if np.all(a >= 0) else f"must be >= 0, got {list(v)}"
    return None  # 3x3: checked (symmetric, positive semi-definite) by Section


def _increasing(v):
    return None if all(b > a for a, b in zip(v[:-1], v[1:])) else "times must be strictly increasing"


class _Dofs(Spec):
    doc = '"all" or array of DOF names (ux uy uz rx ry rz)'

    def convert(self, v, path, ctx):
        if isinstance(v, str):
            if v != "all":
                raise _Invalid(path, f"{v!r} is not \"all\" or an array of DOF names"
                               + (_suggest(v, ["all", *DOF_NAMES]) or ' (clamped: "all", pinned: '
                                  '["ux", "uy", "uz"], hinge about z: ["ux", "uy", "uz", "rx", "ry"])'))
            return DOF_NAMES
        out = _List(_Str(list(DOF_NAMES)), min_length=1).convert(v, path, ctx)
        if len(set(out)) != len(out):
            raise _Invalid(path, f"a DOF is listed twice in {list(out)}")
        return out


# ==============================================================================================
# the schema
# ==============================================================================================
def _amp_check_ramp(c, path):
    if not c["t1"] > c["t0"]:
        raise _Invalid(f"{path}.t1", f"must be > t0 ({c['t0']:g}), got {c['t1']:g}")


def _amp_check_rect(c, path):
    if not c["t1"] >= c["t0"]:
        raise _Invalid(f"{path}.t1", f"must be >= t0 ({c['t0']:g}), got {c['t1']:g}")


def _amp_check_hat(c, path):
    if not c["t0"] < c["t_peak"]:
        raise _Invalid(f"{path}.t_peak", f"must be > t0 ({c['t0']:g}), got {c['t_peak']:g}")
    if not c["t_peak"] < c["t1"]:
        raise _Invalid(f"{path}.t1", f"must be > t_peak ({c['t_peak']:g}), got {c['t1']:g}")


def _amp_check_table(c, path):
    if len(c["t"]) != len(c["value"]):
        raise _Invalid(f"{path}.value",
                       f"must have as many entries as t ({len(c['t'])}), got {len(c['value'])}")


def _amp_check_sine(c, path):
    if c["t1"] is not None and not c["t1"] >= c["t0"]:
        raise _Invalid(f"{path}.t1", f"must be >= t0 ({c['t0']:g}), got {c['t1']:g}")


def _build_sine(c, path, ctx):
    c = dict(c)
    if c["t1"] is None:
        c["t1"] = math.inf
    return Sine(**c)


def _build(cls):
    return lambda c, path, ctx: cls(**c)


_AMP_UNITS = "load factor (-) or prescribed value"
AMPLITUDE_TABLE = Tagged("amplitude", {
    "constant": TableSpec("constant", [
        Key("value", FLOAT, 1.0, "the constant value", _AMP_UNITS)], "a(t) = value.", _build(Constant)),
    "ramp": TableSpec("ramp", [
        Key("t1", FLOAT, 1.0, "end of the ramp", "time"),
        Key("value", FLOAT, 1.0, "value reached at t1 and kept", _AMP_UNITS),
        Key("t0", FLOAT, 0.0, "start of the ramp (0 before)", "time")],
        "0 up to t0, linear to value at t1, value afterwards (t1 > t0).", _build(Ramp), _amp_check_ramp),
    "table": TableSpec("table", [
        Key("t", _List(FLOAT, min_length=1), REQUIRED, "times, strictly increasing", "time",
            _increasing),
        Key("value", _List(FLOAT, min_length=1), REQUIRED, "values at the times t", _AMP_UNITS)],
        "Piecewise linear through (t[i], value[i]), constant beyond the ends.", _build(Table),
        _amp_check_table),
    "sine": TableSpec("sine", [
        Key("omega", FLOAT, 1.0, "angular frequency", "1/time"),
        Key("amplitude", FLOAT, 1.0, "amplitude", _AMP_UNITS),
        Key("phase", FLOAT, 0.0, "phase", "rad"),
        Key("t0", FLOAT, 0.0, "start (0 before)", "time"),
        Key("t1", FLOAT, None, "end (0 after); omit for no end", "time", default_doc="no end")],
        "amplitude * sin(omega (t - t0) + phase) for t0 <= t <= t1, 0 outside.", _build_sine,
        _amp_check_sine),
    "rectangular": TableSpec("rectangular", [
        Key("t1", FLOAT, 1.0, "end of the pulse (included)", "time"),
        Key("value", FLOAT, 1.0, "value on [t0, t1]", _AMP_UNITS),
        Key("t0", FLOAT, 0.0, "start of the pulse", "time")],
        "value on the closed interval [t0, t1], 0 elsewhere (t1 >= t0).", _build(Rectangular),
        _amp_check_rect),
    "hat": TableSpec("hat", [
        Key("t_peak", FLOAT, 1.0, "time of the peak", "time"),
        Key("t1", FLOAT, 2.0, "end (0 after)", "time"),
        Key("value", FLOAT, 1.0, "peak value", _AMP_UNITS),
        Key("t0", FLOAT, 0.0, "start (0 before)", "time")],
        "Triangle: 0 at t0, value at t_peak, 0 at t1 and after (t0 < t_peak < t1).", _build(Hat),
        _amp_check_hat),
}, "A time function a(t). Give a number for a constant, or an inline table with a `type` key, e.g. "
   "`amplitude = {type = \"ramp\", t1 = 2.0, value = 1.0}`.")


class _ConstantAmp(Spec):
    doc = "float"

    def convert(self, v, path, ctx):
        return Constant(FLOAT.convert(v, path, ctx))


AMPLITUDE = _Either({"number": _ConstantAmp(), "table": AMPLITUDE_TABLE},
                    "a number or an amplitude table")
AMPLITUDE.doc = "float or amplitude table"


# ---- sections --------------------------------------------------------------------------------
_STIFF = [("EA", "axial stiffness (along t3)", "force"),
          ("GA1", "shear stiffness along t1", "force"),
          ("GA2", "shear stiffness along t2", "force"),
          ("EI1", "bending stiffness about t1", "force*length^2"),
          ("EI2", "bending stiffness about t2", "force*length^2"),
          ("GJ", "torsional stiffness (about t3)", "force*length^2")]


def _check_section(c, path):
    if c["C"] is None:
        for name, _, _ in _STIFF:
            if c[name] is None:
                raise _Invalid(f"{path}.{name}", "missing key (or give the full 6x6 stiffness C)")
            if not c[name] > 0:
                raise _Invalid(f"{path}.{name}", f"must be > 0, got {c[name]:g}")


def _build_section(c, path, ctx):
    kw = {name: (c[name] if c[name] is not None else 0.0) for name, _, _ in _STIFF}
    name = c["name"] if c["name"] is not None else ctx.section_name
    try:
        return Section(**kw, rhoA=c["rhoA"], rhoI=c["rhoI"], C_full=c["C"], name=name)
    except ValueError as e:
        msg = str(e)
        key = "rhoI" if "rhoI" in msg else "rhoA" if "rhoA" in msg else "C" if c["C"] is not None else ""
        raise _Invalid(f"{path}.{key}" if key else path, msg.split(": ", 1)[-1]) from None


SECTION = TableSpec("section", [
    *[Key(n, FLOAT, None, d, u, default_doc="required without C") for n, d, u in _STIFF],
    Key("rhoA", FLOAT, 0.0, "mass per unit length", "mass/length", nonnegative),
    Key("rhoI", _RhoI(), 0.0, "rotational inertia per unit length in the section frame: a 3x3 matrix, "
        "3 numbers diag(I1, I2, J), or one number I meaning diag(I, I, 2I)", "mass*length",
        _all_nonnegative),
    Key("C", _List(_List(FLOAT, 6), 6, doc="6x6 array of floats"), None,
        "full symmetric positive definite 6x6 stiffness in the order "
        "Gamma1, Gamma2, Gamma3, K1, K2, K3 (overrides the six scalars)", "force, force*length, "
        "force*length^2 by block"),
    Key("name", STR, None, "name kept in the Section object", default_doc="the table's name"),
], "Cross-section properties in the section frame (t1, t2 span the cross-section, t3 is normal to it). "
   "Stiffness C = diag(GA1, GA2, EA, EI1, EI2, GJ) unless the full matrix `C` is given.",
    build=_build_section, check=_check_section)


class _SectionsSpec(NamedTables):
    def convert(self, v, path, ctx):
        if not isinstance(v, dict) or not all(isinstance(x, dict) for x in v.values()):
            raise _Invalid(path, f"expected named tables ([{path}.NAME]), got {_kind(v)}")
        out = {}
        for name, x in v.items():
            ctx.section_name = name
            out[name] = _convert(self.item, x, f"{path}.{_key(name)}", ctx)
        if any(x is None for x in out.values()):
            raise _Skip()
        return out


class _InlineSection(Spec):
    doc = "string (a name in [sections]) or section table"

    def convert(self, v, path, ctx):
        if isinstance(v, str):
            return v
        if isinstance(v, dict):
            ctx.section_name = ""
            r = _convert(SECTION, v, path, ctx)
            if r is None:
                raise _Skip()
            return r
        raise _Invalid(path, f"expected a section name or a section table, got {_kind(v)}")


SECTION_REF = _InlineSection()

SECTION_RANGE = TableSpec("section range", [
    Key("first", INT, REQUIRED, "first element (0-based, within the beam)", "-", at_least(0)),
    Key("last", INT, REQUIRED, "last element (included)", "-", at_least(0)),
    Key("section", SECTION_REF, REQUIRED, "section of these elements"),
], "Elements first..last of the beam get another section.",
    build=lambda c, path, ctx: (c["first"], c["last"], c["section"]))


# ---- beams -----------------------------------------------------------------------------------
def _beam_keys(n_elements_spec=INT, n_doc="number of elements"):
    return [
        Key("name", STR, REQUIRED, "unique beam name; defines the node sets NAME, NAME.start, NAME.end"),
        Key("n_elements", n_elements_spec, 1, n_doc, "-",
            (lambda v: None if (min(v) if isinstance(v, tuple) else v) >= 1
             else f"must be >= 1, got {list(v) if isinstance(v, tuple) else v}")),
        Key("order", INT, 1, "element order: 1 linear, 2 quadratic, 3 cubic", "-",
            lambda v: None if v in (1, 2, 3) else f"must be 1, 2 or 3, got {v}"),
        Key("section", SECTION_REF, REQUIRED, "the beam's section: a name in [sections] or an inline table"),
        Key("orientation", VEC3, None, "approximate direction of the section axis t1 (turned normal to "
            "the tangent)", "-", nonzero_vector, default_doc="automatic"),
        Key("section_ranges", _List(SECTION_RANGE, as_list=True, doc="array of tables"), [],
            "other sections on element ranges: `[{first = 0, last = 2, section = \"stiff\"}]`"),
    ]


def _check_orientation(c, path, tangent, where=""):
    o = c["orientation"]
    if o is None:
        return
    t = np.asarray(tangent, float) / np.linalg.norm(tangent)
    o = np.asarray(o, float)
    if np.linalg.norm(o - np.dot(o, t) * t) < 1e-8 * np.linalg.norm(o):
        raise _Invalid(f"{path}.orientation", f"is parallel to the beam axis{where}")


def _check_line(c, path):
    if c["start"] == c["end"]:
        raise _Invalid(f"{path}.end", "zero-length beam: end equals start")
    _check_orientation(c, path, np.subtract(c["end"], c["start"]))


def _check_polyline(c, path):
    pts = c["points"]
    for i in range(1, len(pts)):
        if pts[i] == pts[i - 1]:
            raise _Invalid(f"{path}.points[{i}]", f"zero-length segment: equals points[{i - 1}]")
    for i in range(1, len(pts)):
        _check_orientation(c, path, np.subtract(pts[i], pts[i - 1]), f" (segment {i - 1})")
    ne = c["n_elements"]
    if isinstance(ne, tuple) and len(ne) != len(pts) - 1:
        raise _Invalid(f"{path}.n_elements",
                       f"expected one count per segment ({len(pts) - 1}), got {len(ne)}")


def _check_arc(c, path):
    r = np.subtract(c["start"], c["center"])
    if np.linalg.norm(r) == 0.0:
        raise _Invalid(f"{path}.center", "zero-length beam: center equals start (radius 0)")
    if c["angle"] == 0.0:
        raise _Invalid(f"{path}.angle", "zero-length beam: angle is 0")
    n = np.asarray(c["normal"])
    if abs(np.dot(r, n)) > 1e-9 * np.linalg.norm(r) * np.linalg.norm(n):
        raise _Invalid(f"{path}.normal", "must be normal to start - center")
    _check_orientation(c, path, np.cross(n, r), " at the start")


def _beam_common(c):
    return dict(name=c["name"], order=c["order"], section=c["section"], orientation=c["orientation"],
                section_ranges=c["section_ranges"])


BEAM = Tagged("beams", {
    "line": TableSpec("line", _beam_keys() + [
        Key("start", VEC3, REQUIRED, "first end point", "length"),
        Key("end", VEC3, REQUIRED, "second end point", "length")],
        "A straight beam from start to end.",
        build=lambda c, path, ctx: Line(start=c["start"], end=c["end"], n_elements=c["n_elements"],
                                        **_beam_common(c)),
        check=_check_line),
    "polyline": TableSpec("polyline", _beam_keys(
        _Either({"number": INT, "array": _List(INT, min_length=1)}, "an integer or an array of integers"),
        "elements per segment: one integer for all, or one per segment") + [
        Key("points", _List(VEC3, min_length=2, doc="array of [x, y, z] points (at least 2)"), REQUIRED,
            "the points; kinks are shared nodes (frames)", "length")],
        "A beam through points, straight between them.",
        build=lambda c, path, ctx: Polyline(points=c["points"], n_elements=(
            list(c["n_elements"]) if isinstance(c["n_elements"], tuple) else c["n_elements"]),
            **_beam_common(c)),
        check=_check_polyline),
    "arc": TableSpec("arc", _beam_keys() + [
        Key("start", VEC3, REQUIRED, "first end point", "length"),
        Key("center", VEC3, REQUIRED, "centre of the circle", "length"),
        Key("angle", FLOAT, REQUIRED, "angle turned, right-handed about normal", "rad"),
        Key("normal", VEC3, (0.0, 0.0, 1.0), "normal of the arc's plane (normalised)", "-", nonzero_vector)],
        "A circular arc from start around center. The section axis t1 defaults to normal.",
        build=lambda c, path, ctx: Arc(start=c["start"], center=c["center"], angle=c["angle"],
                                       normal=c["normal"], n_elements=c["n_elements"], **_beam_common(c)),
        check=_check_arc),
}, "Each `[[beams]]` table is one beam; `type` selects its geometry. Beams meeting at a point share "
   "the node there (coincident nodes are merged).")


# ---- node sets, supports, prescribed motion --------------------------------------------------
def _check_node_set(c, path):
    if (c["nodes"] is None) == (c["near"] is None):
        raise _Invalid(path, "give exactly one of nodes or near")


NODE_SET = TableSpec("node set", [
    Key("name", STR, REQUIRED, "unique name, different from the automatic ones"),
    Key("nodes", _List(INT, min_length=1, as_list=True), None, "global node indices (0-based)", "-",
        lambda v: None if min(v) >= 0 else "node indices must be >= 0"),
    Key("near", _List(VEC3, min_length=1, as_list=True, doc="array of [x, y, z] points"), None,
        "the nodes nearest to these points", "length"),
], "A named set of nodes, by index (`nodes`) or nearest to points (`near`). Automatic node sets: `all`, "
   "and for each beam NAME: `NAME` (its nodes), `NAME.start`, `NAME.end`; with a single beam also "
   "`start` and `end`.",
    build=lambda c, path, ctx: NodeSet(**c), check=_check_node_set)

SUPPORT = TableSpec("support", [
    Key("nodes", STR, REQUIRED, "node set"),
    Key("dofs", _Dofs(), "all", "fixed DOFs: \"all\" (clamped), [\"ux\", \"uy\", \"uz\"] (pinned), "
        "[\"ux\", \"uy\", \"uz\", \"rx\", \"ry\"] (hinge about z), ..."),
], "Fix DOFs of a node set. Rotation DOFs are components of the spatial rotation increment.",
    build=lambda c, path, ctx: Support(**c))

PRESCRIBED = Tagged("prescribed", {
    "displacement": TableSpec("displacement", [
        Key("nodes", STR, REQUIRED, "node set"),
        Key("dof", _Str(["ux", "uy", "uz"]), "ux", "the translation DOF"),
        Key("amplitude", AMPLITUDE, REQUIRED, "displacement history u(t)", "length")],
        "Displacement history u_dof(t) = amplitude(t) of a node set.",
        build=lambda c, path, ctx: PrescribedDisplacement(**c)),
    "rotation": TableSpec("rotation", [
        Key("nodes", STR, REQUIRED, "node set"),
        Key("axis", VEC3, (0.0, 0.0, 1.0), "fixed rotation axis (normalised)", "-", nonzero_vector),
        Key("amplitude", AMPLITUDE, REQUIRED, "rotation angle history psi(t)", "rad")],
        "Rotation of a node set by the angle amplitude(t) about a fixed axis (prescribes rx, ry, rz).",
        build=lambda c, path, ctx: PrescribedRotation(**c)),
}, "Prescribed motion of a node set; the DOFs it drives must not also be fixed by a support.")

# ---- loads -----------------------------------------------------------------------------------
_FOLLOWER = "false: fixed spatial directions (dead); true: given in the reference configuration, turning " \
            "with the nodes (follower)"
LOAD = Tagged("loads", {
    "point": TableSpec("point", [
        Key("nodes", STR, REQUIRED, "node set; the load acts on each of its nodes"),
        Key("force", VEC3, (0.0, 0.0, 0.0), "force", "force"),
        Key("moment", VEC3, (0.0, 0.0, 0.0), "moment", "force*length"),
        Key("amplitude", AMPLITUDE, 1.0, "time function multiplying force and moment", "-",
            default_doc="`1.0`"),
        Key("follower", BOOL, False, _FOLLOWER)],
        "Force and moment on each node of a node set, times amplitude(t).",
        build=lambda c, path, ctx: PointLoad(**c)),
    "distributed": TableSpec("distributed", [
        Key("beam", STR, "all", "beam name, or \"all\""),
        Key("force", VEC3, (0.0, 0.0, 0.0), "force per unit reference length", "force/length"),
        Key("moment", VEC3, (0.0, 0.0, 0.0), "moment per unit reference length", "force"),
        Key("amplitude", AMPLITUDE, 1.0, "time function", "-", default_doc="`1.0`"),
        Key("follower", BOOL, False, _FOLLOWER)],
        "Force and moment per unit reference length on a beam's elements (consistent nodal loads).",
        build=lambda c, path, ctx: DistributedLoad(**c)),
    "gravity": TableSpec("gravity", [
        Key("g", VEC3, (0.0, -9.81, 0.0), "acceleration of gravity", "length/time^2"),
        Key("amplitude", AMPLITUDE, 1.0, "time function", "-", default_doc="`1.0`")],
        "Dead distributed force rhoA * g on all elements.",
        build=lambda c, path, ctx: Gravity(**c)),
}, "Applied loads; `type` selects the kind.")


# ---- damping, initial conditions -------------------------------------------------------------
def _windows_check(v):
    for i, (a, b) in enumerate(v):
        if not b >= a:
            return f"window {i} [{a:g}, {b:g}] must have t1 >= t0"
    return None


DAMPING = TableSpec("damping", [
    Key("mu", FLOAT, REQUIRED, "damping coefficient", "1/time", nonnegative),
    Key("kind", _Str(["linear", "angular"]), "linear", "\"linear\": force -mu M v (translational mass); "
        "\"angular\": moment -mu J omega (rotational inertia)"),
    Key("windows", _List(_List(FLOAT, 2), as_list=True, doc="array of [t0, t1] pairs"), [],
        "active time windows; always active if empty", "time", _windows_check),
], "Internal damping proportional to velocity (seed eq. 25).",
    build=lambda c, path, ctx: Damping(**c))

INITIAL_VELOCITY = TableSpec("initial velocity", [
    Key("nodes", STR, "all", "node set"),
    Key("v", VEC3, (0.0, 0.0, 0.0), "translational velocity v0", "length/time"),
    Key("omega", VEC3, (0.0, 0.0, 0.0), "spatial angular velocity", "rad/time"),
    Key("about", VEC3, (0.0, 0.0, 0.0), "point of the rigid velocity field", "length"),
], "Initial velocity of a node set: the rigid field v = v0 + omega x (x - about), angular velocity omega.",
    build=lambda c, path, ctx: InitialVelocity(**c))


# ---- analysis --------------------------------------------------------------------------------
NEWTON = TableSpec("newton", [
    Key("rtol", FLOAT, NewtonSettings.rtol, "relative residual tolerance", "-", in_open_unit),
    Key("xtol", FLOAT, NewtonSettings.xtol, "relative increment tolerance (with residual below sqrt(rtol))",
        "-", in_open_unit),
    Key("max_iter", INT, NewtonSettings.max_iter, "iterations per step at most", "-", at_least(1)),
], "Newton-Raphson convergence controls.", build=lambda c, path, ctx: NewtonSettings(**c))

STATIC = TableSpec("static", [
    Key("n_steps", INT, Static.n_steps, "equal load increments up to 1", "-", at_least(1)),
    Key("load_factors", _List(FLOAT, min_length=1), None, "explicit load-factor schedule (overrides n_steps)",
        "-", default_doc="n_steps equal steps"),
    Key("time", FLOAT, Static.time, "time at which amplitudes are evaluated", "time"),
], "Static load stepping: loads are factor * F * amplitude(time).",
    build=lambda c, path, ctx: Static(**c))


def _spec_for_default(v):
    if isinstance(v, bool):
        return BOOL
    if isinstance(v, int):
        return INT
    if isinstance(v, float):
        return FLOAT
    if isinstance(v, str):
        return STR
    if isinstance(v, (tuple, list)):
        return _List(FLOAT)
    return None


def integrator_fields(cls):
    """(name, spec, default) of the parameters of an integrator dataclass."""
    out = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        out.append((f.name, _spec_for_default(default) or FLOAT, default))
    return out


class _IntegratorParams(Spec):
    doc = "table"

    def convert(self, v, path, ctx):
        if not isinstance(v, dict):
            raise _Invalid(path, f"expected a table, got {_kind(v)}")
        return v  # checked against the chosen integrator in _build_analysis


def _build_analysis(c, path, ctx):
    p = (path + ".") if path else ""
    cls = INTEGRATORS[c["integrator"]]
    fields = {n: (s, d) for n, s, d in integrator_fields(cls)}
    params = {}
    errors = []
    for k, x in c["integrator_parameters"].items():
        if k not in fields:
            hint = _suggest(k, fields) or (f"; {c['integrator']} takes {', '.join(fields)}" if fields
                                           else f"; {c['integrator']} takes no parameters")
            errors.append((f"{p}integrator_parameters.{k}", "unknown parameter" + hint))
            continue
        try:
            params[k] = fields[k][0].convert(x, f"{p}integrator_parameters.{k}", ctx)
        except _Invalid as e:
            errors.append((e.path, e.what))
    if errors:
        ctx.errors.extend(errors)
        raise _Skip()
    try:
        integrator = cls(**params)
    except (ValueError, TypeError) as e:
        raise _Invalid(f"{p}integrator_parameters", str(e)) from None
    if c["kind"] == "dynamic":
        n_steps = math.ceil(c["t_end"] / c["dt"] - 1e-9)
        if n_steps > MAX_STEPS:
            raise _Invalid(path or "analysis", f"t_end = {c['t_end']:g} with dt = {c['dt']:g} would take "
                           f"{n_steps:.3g} time steps; at most {MAX_STEPS:.0e} (a larger dt or an earlier t_end)")
    extra = {"max_cuts": c["max_cuts"]} if "max_cuts" in c else {}
    return Analysis(kind=c["kind"], t_end=c["t_end"], dt=c["dt"], integrator=integrator, newton=c["newton"],
                    static=c["static"], **extra)


_NEWTON_DEFAULT = NewtonSettings()
_ANALYSIS_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Analysis)}
_STATIC_DEFAULT = Static()
ANALYSIS = TableSpec("analysis", [
    Key("kind", _Str(["static", "dynamic"]), "dynamic", "static load stepping or dynamic time stepping"),
    Key("t_end", FLOAT, 1.0, "end time (dynamic)", "time", positive),
    Key("dt", FLOAT, 0.01, "time step (the last one is shortened to land on t_end)", "time", positive),
    Key("integrator", _Str(lambda: list(INTEGRATORS)), "newmark", "time integrator, by name"),
    Key("integrator_parameters", _IntegratorParams(), {}, "parameters of the integrator (see below)",
        default_doc="the integrator's defaults"),
    Key("newton", NEWTON, _NEWTON_DEFAULT, "Newton-Raphson controls", default_doc="see [analysis.newton]"),
    Key("static", STATIC, _STATIC_DEFAULT, "static load stepping", default_doc="see [analysis.static]"),
    *([Key("max_cuts", INT, _ANALYSIS_DEFAULTS["max_cuts"], "a time step (or static load step) whose Newton "
           "iteration fails is halved and retried up to this many times (down to dt / 2**max_cuts); "
           "0: no step cutting", "-",
           in_range(0, MAX_CUTS))] if "max_cuts" in _ANALYSIS_DEFAULTS else []),
], "What to solve and how.", build=_build_analysis)

OUTPUT = TableSpec("output", [
    Key("every", INT, 1, "store every k-th time step (the last step is always stored)", "-", at_least(1)),
    Key("sections", BOOL, True, "store strains and stress resultants at the Gauss points"),
], "What to store.")


def _version_check(v):
    return None if v == SCHEMA_VERSION else (
        f"unsupported schema version {v}; this gebeam reads version {SCHEMA_VERSION}")


TOP = TableSpec("top level", [
    Key("schema_version", INT, REQUIRED, f"version of this format; must be {SCHEMA_VERSION}", "-",
        _version_check),
    Key("lumped_mass", BOOL, False, "lump the translational mass (row sums) instead of the consistent mass"),
    Key("sections", _SectionsSpec(SECTION), {}, "named sections, `[sections.NAME]`"),
    Key("beams", ArrayOf(BEAM), REQUIRED, "the beams, `[[beams]]` (at least one)", "-",
        lambda v: None if v else "a model needs at least one beam"),
    Key("node_sets", ArrayOf(NODE_SET), [], "user node sets, `[[node_sets]]`"),
    Key("supports", ArrayOf(SUPPORT), [], "supports, `[[supports]]`"),
    Key("prescribed", ArrayOf(PRESCRIBED), [], "prescribed motions, `[[prescribed]]`"),
    Key("loads", ArrayOf(LOAD), [], "loads, `[[loads]]`"),
    Key("damping", ArrayOf(DAMPING), [], "velocity damping, `[[damping]]`"),
    Key("initial_velocity", ArrayOf(INITIAL_VELOCITY), [], "initial velocities, `[[initial_velocity]]`"),
    Key("analysis", ANALYSIS, None, "analysis settings, `[analysis]`", default_doc="all defaults"),
    Key("output", OUTPUT, None, "what to store, `[output]`", default_doc="all defaults"),
], "Keys at the top of the file.")

SCHEMA = TOP


# ==============================================================================================
# loading
# ==============================================================================================
def _validate(data: dict, source: str):
    """Validate ``data`` (a parsed TOML document) and build (Model, Analysis)."""
    ctx = _Context()
    # the version first: a file of another version is not checked key by key
    if "schema_version" not in data:
        raise ModelFileError(source, [("schema_version", f"missing key (this gebeam reads version "
                                                          f"{SCHEMA_VERSION}; add schema_version = 1)")])
    try:
        v = INT.convert(data["schema_version"], "schema_version", ctx)
        if _version_check(v):
            raise _Invalid("schema_version", _version_check(v))
    except _Invalid as e:
        raise ModelFileError(source, [(e.path, e.what)]) from None
    if "analysis" not in data:
        data = dict(data, analysis={})
    if "output" not in data:
        data = dict(data, output={})
    c = _convert(TOP, data, "", ctx)
    if c is None or ctx.errors:
        raise ModelFileError(source, ctx.errors)
    _check_references(c, ctx)
    if ctx.errors:
        raise ModelFileError(source, ctx.errors)
    analysis = c["analysis"]
    analysis.output_every = c["output"]["every"]
    analysis.sections = c["output"]["sections"]
    try:
        model = Model(beams=c["beams"], sections=c["sections"], node_sets=c["node_sets"],
                      supports=c["supports"], loads=c["loads"], damping=c["damping"],
                      initial=c["initial_velocity"], prescribed=c["prescribed"], lumped_mass=c["lumped_mass"])
    except (ValueError, TypeError) as e:  # pragma: no cover - the checks above come first
        raise ModelFileError(source, [("", str(e))]) from None
    _check_mesh(model, ctx)
    if ctx.errors:
        raise ModelFileError(source, ctx.errors)
    return model, analysis


def _check_references(c, ctx):
    err = ctx.errors.append
    beams = c["beams"]
    first = {}
    for i, b in enumerate(beams):
        if b.name in first:
            err((f"beams[{i}].name", f"duplicate beam name {b.name!r} (also beams[{first[b.name]}])"))
        first.setdefault(b.name, i)
        if not b.name:
            err((f"beams[{i}].name", "must not be empty"))
    sections = c["sections"]
    for i, b in enumerate(beams):
        refs = [("section", b.section)] + [(f"section_ranges[{j}].section", r[2])
                                           for j, r in enumerate(b.section_ranges)]
        for key, s in refs:
            if isinstance(s, str) and s not in sections:
                known = f"; defined: {', '.join(sections)}" if sections else "; no [sections] defined"
                err((f"beams[{i}].{key}", f"undefined section {s!r}" + (_suggest(s, sections) or known)))
        for j, (a, z, _) in enumerate(b.section_ranges):
            if z >= b.n_elements:
                err((f"beams[{i}].section_ranges[{j}].last",
                     f"must be < n_elements ({b.n_elements}), got {z}"))
            if a > z:
                err((f"beams[{i}].section_ranges[{j}].first", f"must be <= last ({z}), got {a}"))
    auto = ["all"]
    for b in beams:
        auto += [b.name, b.name + ".start", b.name + ".end"]
    if len(beams) == 1:
        auto += ["start", "end"]
    names = list(auto)
    for i, ns in enumerate(c["node_sets"]):
        if ns.name in names:
            what = "an automatic node set" if ns.name in auto else "a node set defined before"
            err((f"node_sets[{i}].name", f"duplicate node set name {ns.name!r} ({what})"))
        names.append(ns.name)

    def ref(path, name):
        if name not in names:
            err((path, f"undefined node set {name!r}" + (_suggest(name, names)
                                                         or f"; defined: {', '.join(names)}")))

    for key, label in (("supports", "nodes"), ("prescribed", "nodes"), ("initial_velocity", "nodes")):
        for i, item in enumerate(c[key]):
            ref(f"{key}[{i}].{label}", item.nodes)
    bnames = [b.name for b in beams]
    for i, ld in enumerate(c["loads"]):
        if isinstance(ld, PointLoad):
            ref(f"loads[{i}].nodes", ld.nodes)
        elif isinstance(ld, DistributedLoad) and ld.beam != "all" and ld.beam not in bnames:
            err((f"loads[{i}].beam", f"undefined beam {ld.beam!r}" + (_suggest(ld.beam, bnames)
                                                                       or f"; beams: {', '.join(bnames)}")))


def _check_mesh(model: Model, ctx):
    """Checks that need the mesh: node indices, and DOFs claimed by two supports/prescribed motions."""
    from ..mesh import discretize

    disc = discretize(dataclasses.replace(model, node_sets=[]))
    n = disc.n_nodes
    sets = dict(disc.node_sets)
    for i, ns in enumerate(model.node_sets):
        if ns.nodes is not None:
            bad = [k for k in ns.nodes if k >= n]
            if bad:
                ctx.errors.append((f"node_sets[{i}].nodes", f"node {bad[0]} does not exist; the mesh has "
                                                            f"nodes 0..{n - 1}"))
                continue
            sets[ns.name] = np.unique(np.asarray(ns.nodes, dtype=np.int64))
        else:
            from scipy.spatial import cKDTree

            sets[ns.name] = np.unique(cKDTree(disc.X).query(np.asarray(ns.near, float).reshape(-1, 3))[1])
    if ctx.errors:
        return
    owner = {}
    for i, s in enumerate(model.supports):
        for node in sets[s.nodes]:
            for d in s.dofs:
                owner.setdefault((int(node), d), (f"supports[{i}]", s.nodes))
    for i, p in enumerate(model.prescribed):
        dofs = [p.dof] if isinstance(p, PrescribedDisplacement) else ["rx", "ry", "rz"]
        for node in sets[p.nodes]:
            for d in dofs:
                key = (int(node), d)
                if key in owner:
                    other, oset = owner[key]
                    how = "fixed by" if other.startswith("supports") else "also prescribed by"
                    ctx.errors.append((f"prescribed[{i}].nodes",
                                       f"DOF {d} of node {node} (node set {p.nodes!r}) is {how} {other} "
                                       f"(node set {oset!r})"))
                    return
                owner[key] = (f"prescribed[{i}]", p.nodes)


def _parse(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ModelFileError(source, [("", f"not valid TOML: {e}")]) from None


def loads_model(text: str, source: str = "<string>", overrides: list[str] | None = None):
    """Read a model file from a string; returns ``(Model, Analysis)``.

    ``overrides`` are ``"key.path=value"`` strings (values in TOML syntax; a bare word is taken as a
    string), applied before validation.
    """
    data = _parse(text, source)
    if overrides:
        data = apply_overrides(data, overrides, source)
    return _validate(data, source)


def load_model(path, overrides: list[str] | None = None):
    """Read the model file ``path``; returns ``(Model, Analysis)``; raises :class:`ModelFileError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelFileError(str(p), [("", "no such file")]) from None
    except (OSError, UnicodeDecodeError) as e:
        raise ModelFileError(str(p), [("", f"cannot read: {e}")]) from None
    return loads_model(text, str(p), overrides)


# ---- overrides -------------------------------------------------------------------------------
_SEGMENT = re.compile(r"^([A-Za-z0-9_\-]+)((?:\[\d+\])*)$")


def _split_path(path: str):
    parts = []
    for seg in path.split("."):
        m = _SEGMENT.match(seg)
        if not m:
            return None
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


def _parse_value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string (integrator=newmark)


def apply_overrides(data: dict, overrides: list[str], source: str = "<string>") -> dict:
    """Apply ``"key.path=value"`` overrides to a parsed TOML document (a copy is returned).

    >>> apply_overrides({"analysis": {"dt": 0.1}}, ["analysis.dt=0.005", "beams[0].n_elements=20"])
    Traceback (most recent call last):
    ...
    gebeam.io.model_file.ModelFileError: <string>: --set beams[0].n_elements=20: the file has no beams
    >>> apply_overrides({"analysis": {"dt": 0.1}}, ["analysis.dt=0.005", "analysis.integrator=newmark"])
    {'analysis': {'dt': 0.005, 'integrator': 'newmark'}}

    Choosing another integrator drops the parameters of the old one (from the file or from
    earlier overrides): the new one starts from its defaults, and the
    ``analysis.integrator_parameters.*`` overrides after it apply to it:

    >>> apply_overrides({"analysis": {"integrator": "newmark", "integrator_parameters": {"beta": 0.3}}},
    ...                 ["analysis.integrator=generalized_alpha", "analysis.integrator_parameters.rho_inf=0.5"])
    {'analysis': {'integrator': 'generalized_alpha', 'integrator_parameters': {'rho_inf': 0.5}}}
    """
    data = copy.deepcopy(data)
    for ov in overrides:
        key, _, text = ov.partition("=")
        if key.strip() == "analysis.integrator" and isinstance(data.get("analysis"), dict):
            if _parse_value(text.strip()) != data["analysis"].get("integrator", "newmark"):
                data["analysis"].pop("integrator_parameters", None)
        where = f"--set {ov}"
        if "=" not in ov:
            raise ModelFileError(source, [(where, "expected KEY.PATH=VALUE")])
        path, text = ov.split("=", 1)
        parts = _split_path(path.strip())
        if not parts or isinstance(parts[0], int):
            raise ModelFileError(source, [(where, f"bad key path {path!r} (e.g. analysis.dt, "
                                                  "beams[0].n_elements)")])
        value = _parse_value(text.strip())
        node = data
        for k, (part, nxt) in enumerate(zip(parts, parts[1:] + [None])):
            here = _path_text(parts[:k + 1])
            last = nxt is None
            if isinstance(part, int):
                if not isinstance(node, list):
                    raise ModelFileError(source, [(where, f"{_path_text(parts[:k])} is not an array")])
                if part >= len(node):
                    what = f"{here} does not exist; {_path_text(parts[:k])} has {len(node)} entries"
                    raise ModelFileError(source, [(where, what)])
                if last:
                    node[part] = value
                else:
                    node = node[part]
                continue
            if not isinstance(node, dict):
                raise ModelFileError(source, [(where, f"{_path_text(parts[:k])} is not a table")])
            if last:
                node[part] = value
            elif part not in node:
                if isinstance(nxt, int):
                    raise ModelFileError(source, [(where, f"the file has no {here}")])
                node[part] = {}
                node = node[part]
            else:
                node = node[part]
    return data


def _path_text(parts):
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + p)
    return out


# ==============================================================================================
# saving
# ==============================================================================================
class _Inline(dict):
    """A table written inline: ``{a = 1, b = 2}``."""


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_\-]+", k) else _quote(k)


def _quote(s: str) -> str:
    out = ['"']
    for ch in s:
        o = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _emit_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return _quote(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_emit_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_emit_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table(v):
    return isinstance(v, dict) and not isinstance(v, _Inline)


def _is_aot(v):
    return isinstance(v, list) and v and all(_is_table(x) for x in v)


def _emit_table(lines, path, d, header=None):
    # a plain table holding only sub-tables needs no header of its own ([sections] before [sections.x])
    only_tables = bool(d) and all(_is_table(v) or _is_aot(v) for v in d.values())
    if header is not None and not (only_tables and not header.startswith("[[")):
        if lines:
            lines.append("")
        lines.append(header)
    for k, v in d.items():
        if not _is_table(v) and not _is_aot(v):
            lines.append(f"{_key(k)} = {_emit_value(v)}")
    for k, v in d.items():
        sub = f"{path}.{_key(k)}" if path else _key(k)
        if _is_table(v):
            _emit_table(lines, sub, v, f"[{sub}]")
        elif _is_aot(v):
            for item in v:
                _emit_table(lines, sub, item, f"[[{sub}]]")


def dumps_toml(d: dict) -> str:
    """A small TOML writer for nested dicts of numbers, strings, booleans and arrays.

    >>> print(dumps_toml({"a": 1, "t": {"x": [1.0, 2.5]}, "items": [{"n": "p"}]}), end="")
    a = 1
    <BLANKLINE>
    [t]
    x = [1.0, 2.5]
    <BLANKLINE>
    [[items]]
    n = "p"
    """
    lines = []
    _emit_table(lines, "", d)
    return "\n".join(lines) + "\n"


def _nondefault(obj, skip=()):
    """Dataclass fields of ``obj`` that differ from their defaults."""
    out = {}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        v = getattr(obj, f.name)
        d = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING)
        if d is dataclasses.MISSING or not _same(v, d):
            out[f.name] = v
    return out


def _same(a, b):
    seq = (list, tuple, np.ndarray)
    try:
        if isinstance(a, seq) or isinstance(b, seq):
            return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object)))
        return bool(a == b)
    except (ValueError, TypeError):
        return False


def _tolist(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [_tolist(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


class _SaveError(Exception):
    def __init__(self, path, what):
        super().__init__(what)
        self.path, self.what = path, what


def _amp_dict(a, path):
    if isinstance(a, Constant):
        return float(a.value)
    if not isinstance(a, Amplitude) or type(a) not in AMPLITUDES.values():
        what = ("a Python function amplitude (gebeam.amplitudes.Function) cannot be saved to a model file"
                if isinstance(a, Amplitude) and a.kind == "function" else
                f"amplitude of type {type(a).__name__} cannot be saved to a model file")
        raise _SaveError(path, what + "; use Constant, Ramp, Table, Sine, Rectangular or Hat")
    out = _Inline(type=a.kind)
    for f in dataclasses.fields(a):
        v = getattr(a, f.name)
        if isinstance(a, Sine) and f.name == "t1" and math.isinf(v):
            continue  # no end
        out[f.name] = _tolist(v)
    return out


def _section_dict(s, path, key_name=None, inline=False):
    if not isinstance(s, Section):
        raise _SaveError(path, f"a section must be a Section or a name, not {type(s).__name__}")
    out = _Inline() if inline else {}
    for name, _, _ in _STIFF:
        v = getattr(s, name)
        if s.C_full is None or v != 0.0:
            out[name] = float(v)
    out["rhoA"] = float(s.rhoA)
    out["rhoI"] = _tolist(s.rhoI)
    if s.C_full is not None:
        out["C"] = np.asarray(s.C_full, float).reshape(6, 6).tolist()
    if s.name != (key_name if key_name is not None else ""):
        out["name"] = s.name
    return out


def _section_ref(s, path, inline=False):
    return s if isinstance(s, str) else _section_dict(s, path, inline=inline)


def _beam_dict(b, path):
    if isinstance(b, Line):
        out = {"name": b.name, "type": "line", "start": list(b.start), "end": list(b.end),
               "n_elements": int(b.n_elements)}
    elif isinstance(b, Polyline):
        se = getattr(b, "segment_elements", None) or [b.n_elements]
        ne = se[0] if len(set(se)) == 1 else list(se)
        out = {"name": b.name, "type": "polyline", "points": [list(p) for p in b.points], "n_elements": ne}
    elif isinstance(b, Arc):
        out = {"name": b.name, "type": "arc", "start": list(b.start), "center": list(b.center),
               "angle": float(b.angle), "normal": list(b.normal), "n_elements": int(b.n_elements)}
    else:
        raise _SaveError(path, f"beam of type {type(b).__name__} cannot be saved")
    out["order"] = int(b.order)
    if b.orientation is not None:
        out["orientation"] = _tolist(b.orientation)
    if b.section_ranges:
        out["section_ranges"] = [_Inline(first=int(a), last=int(z),
                                         section=_section_ref(s, f"{path}.section_ranges[{j}].section", True))
                                 for j, (a, z, s) in enumerate(b.section_ranges)]
    out["section"] = _section_ref(b.section, f"{path}.section")
    return out


def _item_dicts(model, path, items, kinds):
    out = []
    for i, it in enumerate(items):
        p = f"{path}[{i}]"
        for cls, tag in kinds:  # noqa: B007 - tag is used after the loop
            if type(it) is cls:
                break
        else:
            raise _SaveError(p, f"{type(it).__name__} cannot be saved in {path}")
        d = {} if tag is None else {"type": tag}
        for f in dataclasses.fields(it):
            k, v = f.name, getattr(it, f.name)
            if k == "amplitude":
                d[k] = _amp_dict(v, f"{p}.amplitude")
            elif k == "dofs":
                d[k] = "all" if tuple(v) == DOF_NAMES else list(v)
            else:
                if v is None:
                    continue
                d[k] = _tolist(v)
        out.append(d)
    return out


def _model_dict(model: Model, analysis: Analysis) -> dict:
    d = {"schema_version": SCHEMA_VERSION}
    if model.lumped_mass:
        d["lumped_mass"] = True
    if model.sections:
        d["sections"] = {name: _section_dict(s, f"sections.{_key(name)}", key_name=name)
                         for name, s in model.sections.items()}
    d["beams"] = [_beam_dict(b, f"beams[{i}]") for i, b in enumerate(model.beams)]
    lists = [
        ("node_sets", model.node_sets, [(NodeSet, None)]),
        ("supports", model.supports, [(Support, None)]),
        ("prescribed", model.prescribed, [(PrescribedDisplacement, "displacement"),
                                          (PrescribedRotation, "rotation")]),
        ("loads", model.loads, [(PointLoad, "point"), (DistributedLoad, "distributed"),
                                (Gravity, "gravity")]),
        ("damping", model.damping, [(Damping, None)]),
        ("initial_velocity", model.initial, [(InitialVelocity, None)]),
    ]
    for key, items, kinds in lists:
        if items:
            d[key] = _item_dicts(model, key, items, kinds)
    if analysis is not None:
        integ = analysis.integrator
        names = [n for n, c in INTEGRATORS.items() if type(integ) is c]
        if not names:
            raise _SaveError("analysis.integrator", f"integrator {type(integ).__name__} is not registered in "
                                                    "gebeam.integrators.INTEGRATORS")
        a = {"kind": analysis.kind, "t_end": float(analysis.t_end), "dt": float(analysis.dt),
             "integrator": names[0]}
        params = {f.name: _tolist(getattr(integ, f.name)) for f in dataclasses.fields(integ)}
        if params:
            a["integrator_parameters"] = params
        a["newton"] = {f.name: getattr(analysis.newton, f.name) for f in dataclasses.fields(analysis.newton)}
        if hasattr(analysis, "max_cuts"):
            a["max_cuts"] = int(analysis.max_cuts)
        st = _nondefault(analysis.static)
        if st:
            a["static"] = {k: _tolist(v) for k, v in st.items()}
        d["analysis"] = a
        d["output"] = {"every": int(analysis.output_every), "sections": bool(analysis.sections)}
    return d


def dumps_model(model: Model, analysis: Analysis | None = None) -> str:
    """The model file text of ``model`` and ``analysis``; raises :class:`ModelFileError` for what a
    file cannot express (a Python function amplitude, an unregistered integrator)."""
    try:
        d = _model_dict(model, analysis if analysis is not None else Analysis())
    except _SaveError as e:
        raise ModelFileError("<model>", [(e.path, e.what)]) from None
    head = "# gebeam model file (format: docs/model-format.md)\n"
    return head + dumps_toml(d)


def save_model(model: Model, analysis: Analysis | None, path) -> None:
    """Write ``model`` and ``analysis`` to the model file ``path`` (nothing is written on error)."""
    text = dumps_model(model, analysis)
    Path(path).write_text(text, encoding="utf-8")


# ==============================================================================================
# documentation
# ==============================================================================================
def _doc_table(title, spec: TableSpec, heading="###", tag=None):
    lines = [f"{heading} {title}", ""]
    if spec.table_doc:
        lines += [spec.table_doc, ""]
    lines += ["| key | type | default | units | meaning |", "|---|---|---|---|---|"]
    if tag is not None:
        lines.append(f'| `type` | string | required | - | `"{tag}"` |')
    for k in spec.keys:
        t = k.spec.doc
        meaning = k.doc.replace("|", "\\|")
        lines.append(f"| `{k.name}` | {t.replace('|', '/')} | {k.default_text()} | {k.units} | {meaning} |")
    return lines + [""]


_DOC_HEAD = """# gebeam model file format

<!-- Generated by `python -m gebeam.io.model_file --write-doc docs/model-format.md` from the schema in
src/gebeam/io/model_file.py; do not edit by hand (a test checks that it is up to date). -->

A model file is a [TOML](https://toml.io) document describing one beam model and its analysis. It is
read with `gebeam.io.model_file.load_model(path)` (returns `(Model, Analysis)`) and written with
`save_model(model, analysis, path)`; any model built in Python from the public classes saves and loads
back equal (except Python-function amplitudes, which a file cannot hold).

## Using it

```
gebeam run model.toml                       # results in model.h5 next to the model
gebeam run model.toml -o out.h5 --overwrite
gebeam run model.toml --set analysis.dt=0.005 --set beams[0].n_elements=20
gebeam run --resume model.h5 --t-end 20     # continue a stored run
gebeam plot model.h5 --node beam.end --quantity ux,uy -o tip.png
gebeam snapshots model.h5 --every 0.5 -o shapes.png
gebeam animate model.h5 -o anim.gif
gebeam export model.h5 --vtk vtk/           # or: --csv --node beam.end -o tip.csv
gebeam examples                             # built-in examples; gebeam example NAME [--run]
```

`--set KEY.PATH=VALUE` changes any key before validation; the value is TOML (`2.5`, `true`,
`[0, 1, 0]`, `{type = "ramp", t1 = 2.0}`, `"text"`); a bare word such as `newmark` is taken as a string.
Array entries are addressed by index (`loads[1].amplitude.t1`). `--t-end T` is short for
`--set analysis.t_end=T`.

`gebeam run` validates the whole file first. A bad file, option or path prints one line
`FILE: KEY.PATH: what is wrong` to stderr and exits with status 2; nothing is written. A run that fails
(Newton does not converge) keeps the steps computed so far in the results file (status `failed`) and
exits with status 1; success is status 0. Existing results are never overwritten without `--overwrite`.
While running, a progress line (simulated time, step, Newton iterations) is shown on stderr when stderr
is a terminal and the run takes longer than about a second (`--quiet` turns it and the summary off); at
the end a summary gives the steps, Newton iterations, wall time, the energy balance
(kinetic + strain - initial = external work - damping work) and the linear and angular momentum.

## Units

gebeam has no built-in units: use any consistent set. With length L, mass M and time T, a force is
M L / T^2; the units column below states each key's dimension in these terms ("force*length^2" for EI,
"mass/length" for rhoA, "mass*length" for rhoI, rotational inertia per unit length). SI (m, kg, s, N)
and (mm, t, s, N) are consistent sets; mixing, e.g., mm with kg is not. Angles are in radians.
Amplitudes are dimensionless factors on loads, and carry the units of the prescribed value (length or rad)
on prescribed motions.

## Example

```toml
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
n_elements = 5
order = 2
section = "steel"

[[supports]]
nodes = "arm.start"
dofs = ["ux", "uy", "uz", "rx", "ry"]   # a hinge about z

[[loads]]
type = "point"
nodes = "arm.start"
moment = [0.0, 0.0, 80.0]
amplitude = {type = "rectangular", t0 = 0.0, t1 = 2.5}

[analysis]
kind = "dynamic"
t_end = 15.0
dt = 0.005

[output]
every = 10
```

## Keys
"""


def format_doc() -> str:
    """The text of ``docs/model-format.md``, generated from the schema."""
    lines = [_DOC_HEAD]
    lines += _doc_table("Top level", TOP)
    lines += _doc_table("`[sections.NAME]`", SECTION)
    lines += ["### `[[beams]]`", "", BEAM.table_doc, ""]
    for t, spec in BEAM.variants.items():
        lines += _doc_table(f'`[[beams]]` with `type = "{t}"`', spec, "####", t)
    lines += _doc_table("Section ranges (`section_ranges` entries of a beam)", SECTION_RANGE, "####")
    lines += _doc_table("`[[node_sets]]`", NODE_SET)
    lines += _doc_table("`[[supports]]`", SUPPORT)
    lines += ["### `[[prescribed]]`", "", PRESCRIBED.table_doc, ""]
    for t, spec in PRESCRIBED.variants.items():
        lines += _doc_table(f'`[[prescribed]]` with `type = "{t}"`', spec, "####", t)
    lines += ["### `[[loads]]`", "", LOAD.table_doc, ""]
    for t, spec in LOAD.variants.items():
        lines += _doc_table(f'`[[loads]]` with `type = "{t}"`', spec, "####", t)
    lines += ["### Amplitudes", "", AMPLITUDE_TABLE.table_doc, ""]
    for t, spec in AMPLITUDE_TABLE.variants.items():
        lines += _doc_table(f'amplitude `type = "{t}"`', spec, "####", t)
    lines += _doc_table("`[[damping]]`", DAMPING)
    lines += _doc_table("`[[initial_velocity]]`", INITIAL_VELOCITY)
    lines += _doc_table("`[analysis]`", ANALYSIS)
    lines += _doc_table("`[analysis.newton]`", NEWTON)
    lines += _doc_table("`[analysis.static]`", STATIC)
    lines += ["### `[analysis.integrator_parameters]`", "",
              "Keys are the parameters of the integrator named by `analysis.integrator`; omitted ones take "
              "the integrator's defaults.", ""]
    for name, cls in INTEGRATORS.items():
        doc = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
        lines += [f"#### `integrator = \"{name}\"`", "", doc, ""]
        fields = integrator_fields(cls)
        if fields:
            lines += ["| key | type | default |", "|---|---|---|"]
            lines += [f"| `{n}` | {s.doc} | `{_fmt(d)}` |" for n, s, d in fields]
        else:
            lines += ["No parameters."]
        lines += [""]
    lines += _doc_table("`[output]`", OUTPUT)
    return "\n".join(lines).rstrip() + "\n"


def write_doc(path) -> None:
    Path(path).write_text(format_doc(), encoding="utf-8")


if __name__ == "__main__":  # pragma: no cover
    import argparse

    ap = argparse.ArgumentParser(description="Write the model-format documentation from the schema.")
    ap.add_argument("--write-doc", metavar="PATH", required=True)
    write_doc(ap.parse_args().write_doc)
