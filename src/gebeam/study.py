"""Parameter studies: the study file, its design (the cases) and the outputs computed per case.

A study names a base model (a model file or a built-in example), parameters -- each any key path
that ``gebeam run --set`` accepts -- a design that turns them into cases, and the outputs computed
from each case's :class:`~gebeam.results.Result`.  This module is pure NumPy/SciPy: it knows what
to compute, :mod:`gebeam.parameter_sweep` runs it (Dask) and stores it (xarray/zarr).  The format is in
docs/sweeps.md.

>>> study = loads_study('''
... example = "p4_flying_beam"
... set = ["analysis.t_end=0.5"]
... [design]
... type = "grid"
... [[parameters]]
... name = "EI"
... key = ["sections.spaghetti.EI1", "sections.spaghetti.EI2"]
... values = [250.0, 500.0]
... [[parameters]]
... key = "loads[0].amplitude.t1"
... range = {start = 1.0, stop = 2.5, num = 3}
... [[outputs]]
... name = "x_final"
... quantity = "x"
... node = "beam.end"
... stat = "final"
... ''')
>>> study.dims, study.shape, study.n_cases
(('EI', 't1'), (2, 3), 6)
>>> study.overrides(5)[-3:]
['sections.spaghetti.EI1=500.0', 'sections.spaghetti.EI2=500.0', 'loads[0].amplitude.t1=2.5']
>>> loads_study('example = "p4_flying_beam"\\n[[parameters]]\\nkey = "analysis.dt"\\n'
...             'range = {start = 0.1, stop = 0.2, num = 0}\\n[[outputs]]\\nname = "E"\\n'
...             'quantity = "total_energy"\\nstat = "final"')
Traceback (most recent call last):
...
gebeam.study.StudyFileError: <string>: parameters[0].range.num: empty range: num must be >= 1, got 0
"""

from __future__ import annotations

import difflib
import math
import re
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["StudyFileError", "Study", "Parameter", "Output", "load_study", "loads_study", "DESIGNS",
           "DISTRIBUTIONS", "STATS", "GLOBAL_QUANTITIES", "SPECTRAL_QUANTITIES", "STATUS", "run_case", "toml_value"]

DESIGNS = ("grid", "zip", "random", "latin_hypercube", "sobol")
SAMPLED = ("random", "latin_hypercube", "sobol")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("mu", "sigma")}
STATS = ("final", "max", "min", "absmax", "mean", "at", "history")
# whole-model quantities: name -> (Result.data key, component or None)
GLOBAL_QUANTITIES = {
    "kinetic_energy": ("kinetic_energy", None), "strain_energy": ("strain_energy", None),
    "total_energy": ("total_energy", None), "external_work": ("external_work", None),
    "damping_work": ("damping_work", None),
    "linear_momentum_x": ("linear_momentum", 0), "linear_momentum_y": ("linear_momentum", 1),
    "linear_momentum_z": ("linear_momentum", 2),
    "angular_momentum_x": ("angular_momentum", 0), "angular_momentum_y": ("angular_momentum", 1),
    "angular_momentum_z": ("angular_momentum", 2),
}
# one number per mode and case: name -> the analysis kinds of the base model that give it
SPECTRAL_QUANTITIES = {
    "frequency": ("modal", "static", "dynamic"),  # modal: its modes; static, dynamic: modes about the final state
    "critical_load": ("buckling",),  # linearised buckling: the critical load factors
}
FREQUENCY_UNITS = ("Hz", "rad/s")
# a case's status in the store (CF flag_values / flag_meanings)
STATUS = {"pending": 0, "completed": 1, "failed": 2, "invalid": 3}
RESERVED = ("case", "time", "status", "message", "seconds", "newton_iterations", "settings")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
TOP_KEYS = ("title", "model", "example", "set", "design", "parameters", "outputs", "time_grid")


class StudyFileError(ValueError):
    """A study file is not valid: ``str(error)`` is ``<file>: <key path>: <what is wrong>``."""

    def __init__(self, source: str, path: str, what: str):
        self.source, self.path, self.what = source, path, what
        super().__init__(f"{source}: {path}: {what}" if path else f"{source}: {what}")


def _suggest(name, valid):
    close = difflib.get_close_matches(str(name), list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else f"; choose from {', '.join(valid)}"


def toml_value(v) -> str:
    """A value in TOML syntax, as ``--set`` takes it; floats by ``repr`` (read back to the bit)."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {v!r} as a TOML value")


# ----------------------------------------------------------------------------------------------
# parameters and outputs
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Parameter:
    """A study parameter: ``keys`` (key paths set to the same value), and either explicit
    ``values``, a ``range`` (start, stop, num, scale) or a ``distribution`` (type and its two
    parameters, :data:`DISTRIBUTIONS`)."""

    name: str
    keys: tuple[str, ...]
    values: tuple | None = None
    range: dict | None = None
    distribution: dict | None = None

    def grid(self) -> np.ndarray | list:
        """The parameter's values on a grid (explicit values, or the range's points)."""
        if self.values is not None:
            vals = list(self.values)
            if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
                return np.asarray(vals, dtype=np.int64)  # integers stay integers (n_elements, max_iter)
            return np.asarray(vals, dtype=float) if all(_is_number(v) for v in vals) else vals
        r = self.range
        if r["scale"] == "log":
            return np.geomspace(r["start"], r["stop"], r["num"])
        return np.linspace(r["start"], r["stop"], r["num"])

    def sample(self, u: np.ndarray):
        """Values at the uniform samples ``u`` in [0, 1): the inverse CDF of the distribution; a
        range is sampled uniformly (log-uniformly for ``scale = "log"``), explicit values with
        equal probability."""
        from scipy import stats

        if self.values is not None:
            vals = self.grid()
            idx = np.minimum((u * len(vals)).astype(np.int64), len(vals) - 1)
            return vals[idx] if isinstance(vals, np.ndarray) else [vals[i] for i in idx]
        if self.range is not None:
            a, b = self.range["start"], self.range["stop"]
            if self.range["scale"] == "log":
                return np.exp(np.log(a) + u * (np.log(b) - np.log(a)))
            return a + u * (b - a)
        d = self.distribution
        if d["type"] == "uniform":
            return stats.uniform.ppf(u, loc=d["low"], scale=d["high"] - d["low"])
        if d["type"] == "normal":
            return stats.norm.ppf(u, loc=d["mean"], scale=d["std"])
        return stats.lognorm.ppf(u, s=d["sigma"], scale=math.exp(d["mu"]))  # log X ~ N(mu, sigma)

    def describe(self) -> str:
        if self.values is not None:
            return f"values {list(self.values)}"
        if self.range is not None:
            r = self.range
            return f"{r['scale']} range {r['start']:g} .. {r['stop']:g} ({r['num']} values)"
        d = self.distribution
        return d["type"] + "(" + ", ".join(f"{k} = {d[k]:g}" for k in DISTRIBUTIONS[d["type"]]) + ")"


def _is_number(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


@dataclass(frozen=True)
class Output:
    """A quantity computed per case: ``quantity`` (a :data:`~gebeam.results.QUANTITIES` name at
    ``node``, or one of :data:`GLOBAL_QUANTITIES`) reduced by ``stat`` (final, max, min, absmax,
    mean, ``at`` a ``time``, or the whole ``history`` resampled on the study's time grid); or one
    of :data:`SPECTRAL_QUANTITIES` at ``mode`` (1: the first): the natural ``frequency`` in
    ``unit`` (Hz or rad/s), the ``critical_load`` factor of linearised buckling."""

    name: str
    quantity: str
    stat: str | None
    node: str | None = None
    time: float | None = None
    mode: int | None = None
    unit: str | None = None

    @property
    def spectral(self) -> bool:
        return self.quantity in SPECTRAL_QUANTITIES

    def series(self, result) -> tuple[np.ndarray, np.ndarray]:
        """(t, values) of the quantity over the stored steps of ``result``."""
        if self.quantity in GLOBAL_QUANTITIES:
            key, comp = GLOBAL_QUANTITIES[self.quantity]
            arr = result.total_energy if key == "total_energy" else result.data[key]
            return result.t, (arr if comp is None else arr[:, comp])
        return result.t, result.history(self.node, self.quantity)

    def evaluate(self, result, time_grid=None, modes=None):
        """The output of the case's ``result`` (``modes``: the case's
        :class:`~gebeam.modal.ModalResult`, for a frequency)."""
        if self.quantity == "frequency":
            if modes is None:
                raise ValueError(f"output {self.name}: this run gives no modes")
            if self.mode > modes.n_modes:
                raise ValueError(f"output {self.name}: mode {self.mode}, but the modal analysis gave {modes.n_modes}")
            w = modes.frequency_hz if self.unit == "Hz" else modes.omega
            return float(w[self.mode - 1])
        if self.quantity == "critical_load":
            f = result.data.get("buckling_factors") if hasattr(result, "data") else None
            if f is None:
                raise ValueError(f"output {self.name}: this run is not a linearised buckling analysis")
            if self.mode > len(f):
                raise ValueError(f"output {self.name}: mode {self.mode}, but the buckling analysis gave {len(f)}")
            lam = complex(f[self.mode - 1])
            if lam.imag != 0.0:  # a follower load's flutter: no static critical load
                raise ValueError(f"output {self.name}: critical load factor {lam:.6g} is complex (flutter)")
            return lam.real
        t, y = self.series(result)
        s = self.stat
        if s == "final":
            return float(y[-1])
        if s == "max":
            return float(np.max(y))
        if s == "min":
            return float(np.min(y))
        if s == "absmax":
            return float(np.max(np.abs(y)))
        if s == "mean":  # time average (trapezoidal)
            return float(np.trapezoid(y, t) / (t[-1] - t[0])) if t[-1] > t[0] else float(y[-1])
        if s == "at":
            if not t[0] - 1e-12 * abs(t[-1]) <= self.time <= t[-1] * (1 + 1e-12) + 1e-300:
                raise ValueError(f"output {self.name}: time {self.time:g} is outside the run "
                                 f"({t[0]:g} .. {t[-1]:g})")
            return float(np.interp(self.time, t, y))
        # history: linear interpolation on the common grid; NaN outside the run
        return np.interp(time_grid, t, y, left=np.nan, right=np.nan)


# ----------------------------------------------------------------------------------------------
# the study
# ----------------------------------------------------------------------------------------------
@dataclass
class Study:
    """A validated study: the base model's text, the parameters and their design, the outputs.

    ``points`` holds one tuple of parameter values per case (flat, C order over ``shape``);
    ``dims`` are the parameters' names for a grid, ``("case",)`` for the other designs."""

    source: str
    text: str
    model_label: str  # the model file or "example NAME"
    model_source: str  # the source name the model file's errors carry
    model_text: str
    fixed: list[str]
    design: str
    parameters: list[Parameter]
    outputs: list[Output]
    samples: int | None = None
    seed: int | None = None
    time_grid: np.ndarray | None = None
    title: str = ""
    points: list = field(default_factory=list)
    columns: dict = field(default_factory=dict)  # parameter name -> values per case, or grid axis

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters) if self.design == "grid" else ("case",)

    @property
    def shape(self) -> tuple[int, ...]:
        if self.design == "grid":
            return tuple(len(self.columns[p.name]) for p in self.parameters)
        return (len(self.points),)

    @property
    def n_cases(self) -> int:
        return len(self.points)

    def overrides(self, case: int) -> list[str]:
        """The ``--set`` strings of case ``case`` (flat index): the study's fixed ones first."""
        return list(self.fixed) + self.case_overrides(case)

    def case_overrides(self, case: int) -> list[str]:
        """The ``--set`` strings of the parameters' values in case ``case``."""
        return [f"{k}={toml_value(v)}" for p, v in zip(self.parameters, self.points[case]) for k in p.keys]

    @property
    def parts(self) -> tuple:
        """What a worker needs to run the cases: (model text, its source name, the outputs, the
        time grid, the fixed ``--set`` strings)."""
        return (self.model_text, self.model_source, self.outputs, self.time_grid, tuple(self.fixed))

    def case_values(self, case: int) -> dict:
        return {p.name: v for p, v in zip(self.parameters, self.points[case])}

    def describe(self) -> str:
        lines = [f"study {self.source}: {self.n_cases} cases ({self.design}"
                 + (f", {self.samples} samples, seed {self.seed}" if self.design in SAMPLED else "")
                 + f") of {self.model_label}"]
        for p in self.parameters:
            lines.append(f"  {p.name}: {', '.join(p.keys)} <- {p.describe()}")
        for o in self.outputs:
            if o.spectral:
                lines.append(f"  output {o.name}: {o.quantity} of mode {o.mode}" + (f" ({o.unit})" if o.unit else ""))
                continue
            what = o.quantity + (f" at {o.node}" if o.node else "")
            lines.append(f"  output {o.name}: {o.stat} of {what}" + (f" (t = {o.time:g})" if o.stat == "at" else ""))
        return "\n".join(lines)


def load_study(path, extra_set=None) -> Study:
    """Read and validate the study file ``path`` (``extra_set``: more fixed ``--set`` strings)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyFileError(str(p), "", "no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise StudyFileError(str(p), "", f"cannot read: {e}") from None
    return loads_study(text, str(p), base_dir=p.parent, extra_set=extra_set)


def loads_study(text: str, source: str = "<string>", base_dir=".", extra_set=None) -> Study:
    """Validate a study given as TOML text (a model file named in it is relative to ``base_dir``)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyFileError(source, "", f"not valid TOML: {e}") from None
    return _Checker(source, Path(base_dir)).study(data, text, list(extra_set or []))


class _Checker:
    def __init__(self, source, base_dir):
        self.source, self.base_dir = source, base_dir

    def fail(self, path, what):
        raise StudyFileError(self.source, path, what)

    def keys(self, d, allowed, path):
        for k in d:
            if k not in allowed:
                self.fail(f"{path}.{k}" if path else k, "unknown key" + _suggest(k, allowed))

    def number(self, v, path, positive=False):
        if not _is_number(v) or not math.isfinite(float(v)):
            self.fail(path, f"must be a finite number, got {v!r}")
        if positive and not v > 0:
            self.fail(path, f"must be > 0, got {v!r}")
        return float(v)

    def integer(self, v, path, minimum=None, what=""):
        if not isinstance(v, int) or isinstance(v, bool):
            self.fail(path, f"must be an integer, got {v!r}")
        if minimum is not None and v < minimum:
            self.fail(path, f"{what}must be >= {minimum}, got {v}")
        return v

    def table(self, d, path):
        if not isinstance(d, dict):
            self.fail(path, f"must be a table, got {type(d).__name__}")
        return d

    def name(self, v, path):
        if not isinstance(v, str) or not _NAME.match(v):
            self.fail(path, f"must be a name of letters, digits and _ (not starting with a digit), got {v!r}")
        if v in RESERVED:
            self.fail(path, f"{v!r} is reserved (the store uses it); choose another name")
        return v

    # ---- the whole file ----
    def study(self, data, text, extra_set) -> Study:
        from .io.model_file import ModelFileError, loads_model

        self.keys(data, TOP_KEYS, "")
        title = data.get("title", "")
        if not isinstance(title, str):
            self.fail("title", "must be a string")
        label, model_source, model_text, fixed = self.base(data)
        fixed = fixed + list(extra_set)
        try:
            model, analysis = loads_model(model_text, model_source, fixed)
        except ModelFileError as e:
            self.fail("set" if fixed else ("model" if "model" in data else "example"), str(e))
        if "parameters" not in data:
            self.fail("parameters", "missing (a study needs at least one parameter)")
        params = data["parameters"]
        if not isinstance(params, list) or not params or not all(isinstance(x, dict) for x in params):
            self.fail("parameters", "must be a non-empty array of tables ([[parameters]])")
        parameters = [self.parameter(d, f"parameters[{i}]") for i, d in enumerate(params)]
        seen = {}
        for i, prm in enumerate(parameters):
            if prm.name in seen:
                self.fail(f"parameters[{i}].name", f"duplicate parameter name {prm.name!r} (also "
                                                  f"parameters[{seen[prm.name]}]); give each a name")
            seen[prm.name] = i
        design = self.table(data.get("design", {}), "design")
        self.keys(design, ("type", "samples", "seed"), "design")
        kind = design.get("type", "grid")
        if kind not in DESIGNS:
            self.fail("design.type", f"unknown design {kind!r}" + _suggest(kind, DESIGNS))
        samples = seed = None
        if kind in SAMPLED:
            if "samples" not in design:
                self.fail("design.samples", f"missing (a {kind} design needs the number of samples)")
            samples = self.integer(design["samples"], "design.samples", 1)
            if kind == "sobol" and samples & (samples - 1):
                self.fail("design.samples", f"a Sobol design needs a power of 2 samples (its balance), got "
                                            f"{samples}; use {1 << samples.bit_length()}")
            seed = self.integer(design.get("seed", 0), "design.seed", 0)
        else:
            for k in ("samples", "seed"):
                if k in design:
                    self.fail(f"design.{k}", f"only for the sampled designs ({', '.join(SAMPLED)})")
            for i, prm in enumerate(parameters):
                if prm.distribution is not None:
                    self.fail(f"parameters[{i}].distribution",
                              f"a {kind} design takes values or a range; distributions need a sampled design "
                              f"({', '.join(SAMPLED)})")
        outputs = self.outputs(data, model, analysis)
        for i, o in enumerate(outputs):
            if o.name in seen:
                self.fail(f"outputs[{i}].name", f"{o.name!r} is also a parameter's name")
        study = Study(self.source, text, label, model_source, model_text, fixed, kind, parameters, outputs,
                      samples, seed, title=title)
        self.make_design(study)
        study.time_grid = self.time_grid(data, analysis, outputs)
        # every parameter's key path, at the first case's value, must give a valid model
        for i, prm in enumerate(parameters):
            v = study.points[0][i]
            sets = fixed + [f"{k}={toml_value(v)}" for k in prm.keys]
            try:
                loads_model(model_text, model_source, sets)
            except ModelFileError as e:
                self.fail(f"parameters[{i}].key", f"{', '.join(prm.keys)} = {toml_value(v)} does not make a "
                                                  f"valid model: {e}")
        return study

    def base(self, data):
        if ("model" in data) == ("example" in data):
            self.fail("model", "give either model = \"FILE.toml\" or example = \"NAME\" (the base model)")
        fixed = data.get("set", [])
        if not isinstance(fixed, list) or not all(isinstance(s, str) and "=" in s for s in fixed):
            self.fail("set", "must be an array of \"key.path=value\" strings, as gebeam run --set takes them")
        if "model" in data:
            m = data["model"]
            if not isinstance(m, str) or not m:
                self.fail("model", "must be the path of a model file")
            p = Path(m) if Path(m).is_absolute() else self.base_dir / m
            try:
                text = p.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as e:
                what = "no such file" if isinstance(e, FileNotFoundError) else f"cannot read: {e}"
                self.fail("model", f"{m}: {what}")
            return str(m), str(p), text, list(fixed)
        from .examples import EXAMPLES

        name = data["example"]
        if name not in EXAMPLES:
            self.fail("example", f"unknown example {name!r}" + _suggest(name, EXAMPLES))
        case = EXAMPLES[name].cases[0]
        return (f"example {name}", str(case.model_file.name), case.model_file.read_text(encoding="utf-8"),
                list(case.overrides) + list(fixed))

    def parameter(self, d, path) -> Parameter:
        self.keys(d, ("name", "key", "values", "range", "distribution"), path)
        if "key" not in d:
            self.fail(f"{path}.key", "missing (the key path the parameter sets, e.g. analysis.dt)")
        keys = d["key"] if isinstance(d["key"], list) else [d["key"]]
        if not keys or not all(isinstance(k, str) and k for k in keys):
            self.fail(f"{path}.key", "must be a key path, or an array of key paths given the same value")
        for k in keys:
            if "=" in k:
                self.fail(f"{path}.key", f"{k!r}: a key path only; the values come from values, range or "
                                         "distribution")
        given = [k for k in ("values", "range", "distribution") if k in d]
        if len(given) != 1:
            self.fail(path, "give exactly one of values, range, distribution" + (f" (got {', '.join(given)})"
                                                                                  if given else ""))
        name = d.get("name")
        if name is None:
            last = re.split(r"[.\[]", keys[0].rstrip("]"))[-1]
            name = last if _NAME.match(last) and last not in RESERVED else re.sub(r"\W+", "_", keys[0]).strip("_")
            if not _NAME.match(name) or name in RESERVED:
                name = "p_" + name
        else:
            self.name(name, f"{path}.name")
        if "values" in d:
            vals = d["values"]
            if not isinstance(vals, list) or not vals:
                self.fail(f"{path}.values", "must be a non-empty array of values")
            for j, v in enumerate(vals):
                if isinstance(v, (list, dict)):
                    self.fail(f"{path}.values[{j}]", "must be a number, a string or a boolean")
                if _is_number(v) and not math.isfinite(v):
                    self.fail(f"{path}.values[{j}]", f"must be finite, got {v}")
            return Parameter(name, tuple(keys), values=tuple(vals))
        if "range" in d:
            r = self.table(d["range"], f"{path}.range")
            self.keys(r, ("start", "stop", "num", "scale"), f"{path}.range")
            for k in ("start", "stop", "num"):
                if k not in r:
                    self.fail(f"{path}.range.{k}", "missing (a range is {start, stop, num, scale})")
            start = self.number(r["start"], f"{path}.range.start")
            stop = self.number(r["stop"], f"{path}.range.stop")
            num = self.integer(r["num"], f"{path}.range.num", 1, "empty range: num ")
            scale = r.get("scale", "linear")
            if scale not in ("linear", "log"):
                self.fail(f"{path}.range.scale", f"must be 'linear' or 'log', got {scale!r}")
            if scale == "log" and not (start > 0 and stop > 0):
                self.fail(f"{path}.range", f"a log range needs start and stop > 0, got {start:g}, {stop:g}")
            if num > 1 and start == stop:
                self.fail(f"{path}.range", f"empty range: start = stop = {start:g} with num = {num}")
            return Parameter(name, tuple(keys), range=dict(start=start, stop=stop, num=num, scale=scale))
        dist = self.table(d["distribution"], f"{path}.distribution")
        kind = dist.get("type")
        if kind not in DISTRIBUTIONS:
            self.fail(f"{path}.distribution.type", f"unknown distribution {kind!r}" + _suggest(kind, DISTRIBUTIONS))
        names = DISTRIBUTIONS[kind]
        self.keys(dist, ("type",) + names, f"{path}.distribution")
        out = {"type": kind}
        for k in names:
            if k not in dist:
                self.fail(f"{path}.distribution.{k}", f"missing (a {kind} distribution is {{{', '.join(names)}}})")
            out[k] = self.number(dist[k], f"{path}.distribution.{k}")
        if kind == "uniform" and not out["high"] > out["low"]:
            self.fail(f"{path}.distribution.high", f"must be > low ({out['low']:g}), got {out['high']:g}")
        for k in ("std", "sigma"):
            if k in out and not out[k] > 0:
                self.fail(f"{path}.distribution.{k}", f"must be > 0, got {out[k]:g}")
        return Parameter(name, tuple(keys), distribution=out)

    def outputs(self, data, model, analysis):
        from .mesh import discretize
        from .results import QUANTITIES

        if "outputs" not in data:
            self.fail("outputs", "missing (a study needs at least one [[outputs]])")
        outs = data["outputs"]
        if not isinstance(outs, list) or not outs or not all(isinstance(x, dict) for x in outs):
            self.fail("outputs", "must be a non-empty array of tables ([[outputs]])")
        disc = None
        result, seen = [], {}
        for i, d in enumerate(outs):
            path = f"outputs[{i}]"
            self.keys(d, ("name", "quantity", "node", "stat", "time", "mode", "unit"), path)
            for k in ("name", "quantity"):
                if k not in d:
                    self.fail(f"{path}.{k}", "missing")
            name = self.name(d["name"], f"{path}.name")
            if name in seen:
                self.fail(f"{path}.name", f"duplicate output name {name!r} (also outputs[{seen[name]}])")
            seen[name] = i
            q = d["quantity"]
            known = list(QUANTITIES) + list(GLOBAL_QUANTITIES) + list(SPECTRAL_QUANTITIES)
            if q not in known:
                self.fail(f"{path}.quantity", f"unknown quantity {q!r}" + _suggest(q, known))
            if q in SPECTRAL_QUANTITIES:
                result.append(self.spectral_output(d, path, name, q, analysis))
                continue
            if analysis.kind in ("modal", "buckling"):
                self.fail(f"{path}.quantity", f"the base model's analysis is {analysis.kind!r}, which has no time "
                                              f"history: its outputs are "
                                              + " or ".join(k for k, v in SPECTRAL_QUANTITIES.items()
                                                            if analysis.kind in v))
            for k in ("mode", "unit"):
                if k in d:
                    self.fail(f"{path}.{k}", f"only for the quantities {', '.join(SPECTRAL_QUANTITIES)}")
            if "stat" not in d:
                self.fail(f"{path}.stat", "missing")
            node = d.get("node")
            if q in QUANTITIES:
                if node is None:
                    self.fail(f"{path}.node", f"missing: {q} is a node quantity (e.g. node = \"beam.end\")")
                if disc is None:
                    disc = discretize(model)
                if node not in disc.node_sets:
                    self.fail(f"{path}.node", f"unknown node set {node!r}" + _suggest(node, sorted(disc.node_sets)))
                if len(disc.node_sets[node]) != 1:
                    self.fail(f"{path}.node", f"node set {node!r} has {len(disc.node_sets[node])} nodes; an output "
                                              "takes one node")
            elif node is not None:
                self.fail(f"{path}.node", f"{q} is a quantity of the whole model; leave node out")
            stat = d["stat"]
            if stat not in STATS:
                self.fail(f"{path}.stat", f"unknown stat {stat!r}" + _suggest(stat, STATS))
            t = None
            if stat == "at":
                if "time" not in d:
                    self.fail(f"{path}.time", "missing (stat = \"at\" needs the time)")
                t = self.number(d["time"], f"{path}.time")
            elif "time" in d:
                self.fail(f"{path}.time", "only for stat = \"at\"")
            result.append(Output(name, q, stat, node, t))
        return result

    def spectral_output(self, d, path, name, q, analysis) -> Output:
        """A frequency or critical load output: checked against the base model's analysis."""
        for k in ("stat", "node", "time"):
            if k in d:
                self.fail(f"{path}.{k}", f"{q} is one number per mode: give mode = K (1: the first), not {k}")
        if "mode" not in d:
            self.fail(f"{path}.mode", f"missing: which mode's {q} (1: the first)")
        mode = self.integer(d["mode"], f"{path}.mode", 1)
        kinds = SPECTRAL_QUANTITIES[q]
        if analysis.kind not in kinds:
            how = ('analysis.kind = "modal" (the modes of each case), "static" or "dynamic" (modes about the '
                   'final state)' if q == "frequency" else 'analysis.kind = "buckling" (linearised buckling)')
            self.fail(f"{path}.quantity", f"{q} needs a base model with {how}; its analysis kind is "
                                          f"{analysis.kind!r} (set = ['analysis.kind=...'] changes it)")
        if analysis.kind == "modal":
            ms = analysis.modal
            for k in ("campbell_speeds", "load_factors"):
                if getattr(ms, k) is not None:
                    self.fail(f"{path}.quantity", f"the base model's modal analysis is a sweep (analysis.modal.{k}): "
                                                  "it has no single set of modes")
            if mode > ms.n_modes:
                self.fail(f"{path}.mode", f"mode {mode}, but the base model's modal analysis computes "
                                          f"analysis.modal.n_modes = {ms.n_modes} modes (raise it)")
        if analysis.kind == "buckling" and mode > analysis.buckling.n_modes:
            self.fail(f"{path}.mode", f"mode {mode}, but the base model's buckling analysis computes "
                                      f"analysis.buckling.n_modes = {analysis.buckling.n_modes} modes (raise it)")
        unit = None
        if q == "frequency":
            unit = d.get("unit", "Hz")
            if unit not in FREQUENCY_UNITS:
                self.fail(f"{path}.unit", f"unknown unit {unit!r}; choose from {', '.join(FREQUENCY_UNITS)}")
        elif "unit" in d:
            self.fail(f"{path}.unit", f"{q} is a load factor (of the model's loads): it has no unit")
        return Output(name, q, None, mode=mode, unit=unit)

    def time_grid(self, data, analysis, outputs):
        if analysis.kind in ("modal", "buckling") and "time_grid" not in data:
            return None  # no time history
        if analysis.kind == "static" and any(o.stat == "history" for o in outputs):
            i = next(i for i, o in enumerate(outputs) if o.stat == "history")
            self.fail(f"outputs[{i}].stat", "a static analysis has no time history; use final, max, min, ...")
        if "time_grid" not in data:
            if analysis.kind == "static":
                return None
            from .solver import _grid

            # the base model's stored times, computed as its run computes them (so they match to the bit)
            steps = _grid(0.0, analysis.dt, 0.0, analysis.t_end)
            k = np.arange(1, steps.size + 1)
            stored = steps[(k % analysis.output_every == 0) | (k == steps.size)]
            return np.concatenate([[0.0], stored])
        g = self.table(data["time_grid"], "time_grid")
        self.keys(g, ("start", "stop", "num"), "time_grid")
        for k in ("start", "stop", "num"):
            if k not in g:
                self.fail(f"time_grid.{k}", "missing (the grid is {start, stop, num})")
        a, b = self.number(g["start"], "time_grid.start"), self.number(g["stop"], "time_grid.stop")
        num = self.integer(g["num"], "time_grid.num", 1, "empty grid: num ")
        if num > 1 and not b > a:
            self.fail("time_grid.stop", f"must be > start ({a:g}), got {b:g}")
        if not any(o.stat == "history" for o in outputs):
            self.fail("time_grid", "no output has stat = \"history\"")
        return np.linspace(a, b, num)

    def make_design(self, study: Study):
        params = study.parameters
        if study.design == "grid":
            axes = [p.grid() for p in params]
            study.columns = {p.name: a for p, a in zip(params, axes)}
            idx = np.indices([len(a) for a in axes]).reshape(len(axes), -1).T
            study.points = [tuple(_scalar(a[j]) for a, j in zip(axes, row)) for row in idx]
            return
        if study.design == "zip":
            axes = [p.grid() for p in params]
            lengths = {len(a) for a in axes}
            if len(lengths) > 1:
                i = next(i for i, a in enumerate(axes) if len(a) != len(axes[0]))
                self.fail(f"parameters[{i}]", f"a zip design needs parameters of equal length: {len(axes[i])} "
                                              f"values here, {len(axes[0])} in parameters[0]")
        else:
            from scipy.stats import qmc

            n, d = study.samples, len(params)
            if study.design == "random":
                u = np.random.default_rng(study.seed).random((n, d))
            elif study.design == "latin_hypercube":
                u = qmc.LatinHypercube(d=d, rng=np.random.default_rng(study.seed)).random(n)
            else:
                u = qmc.Sobol(d=d, scramble=True, rng=np.random.default_rng(study.seed)).random_base2(
                    int(round(math.log2(n))))
            axes = [p.sample(u[:, j]) for j, p in enumerate(params)]
        study.columns = {p.name: a for p, a in zip(params, axes)}
        study.points = [tuple(_scalar(a[k]) for a in axes) for k in range(len(axes[0]))]


def _scalar(v):
    if isinstance(v, np.floating):
        return float(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.str_):
        return str(v)
    return v


# ----------------------------------------------------------------------------------------------
# one case
# ----------------------------------------------------------------------------------------------
_SYSTEMS: dict = {}  # this process's last System per base model, re-used by the cases of a study
_TEMPLATES: dict = {}  # this process's last parsed and checked base model (with the study's --set)


def _template(model_text, model_source, fixed):
    """The base model with the study's fixed ``--set`` values, parsed and checked once per process
    (:class:`~gebeam.io.model_file.ModelTemplate`): a case applies its own values to it."""
    from .io.model_file import ModelTemplate

    key = (model_source, model_text, tuple(fixed))
    t = _TEMPLATES.get(key)
    if t is None:
        _TEMPLATES.clear()
        t = _TEMPLATES[key] = ModelTemplate(model_text, model_source, list(fixed))
    return t


def _run_reusing(run, model_source, model, analysis):
    """Run with the System of this process's previous case of the same base model, which the solver
    updates to ``model`` (:meth:`~gebeam.system.System.update_model`: no new ordering, band or work
    arrays; the same motion to the bit), or with a new one where the mesh or the supports differ (a
    parameter like ``beams[0].n_elements``)."""
    from .system import System

    old = _SYSTEMS.get(model_source)
    if old is not None:
        try:
            return run(model, analysis, system=old)
        except ValueError as e:
            if not str(e).startswith("update_model needs"):
                raise
    _SYSTEMS.clear()
    system = _SYSTEMS[model_source] = System(model.discretize())
    return run(model, analysis, system=system)


def _modes(model, analysis, result, outputs):
    """The case's modes for its frequency outputs: a modal analysis' own, or, after a static or
    dynamic run, those about its final state (:func:`gebeam.solve_modal` with ``about=result``,
    as many as the highest mode asked for)."""
    from .modal import ModalResult, solve_modal

    if isinstance(result, ModalResult):
        return result
    wanted = [o.mode for o in outputs if o.quantity == "frequency"]
    if not wanted:
        return None
    if analysis.kind not in ("static", "dynamic"):
        raise ValueError(f"a {analysis.kind} analysis with these parameters gives no single set of modes")
    return solve_modal(model, max(wanted), about=result)


FINAL_ONLY = 2**62  # analysis.output_every of a case whose outputs read its last step alone


def _final_only(outputs) -> bool:
    """The outputs read the run's last step alone, and read it the same whatever the steps stored
    before it: final values of the stored fields (positions, displacements -- one subtraction per
    entry --, velocities, accelerations, energies, momenta) or a frequency about the final state.
    Not the rotations: ``rx ry rz`` go through a matrix product over all stored steps (whose last
    bits depend on their number) and ``angle_z`` is unwrapped along the history."""
    from .results import QUANTITIES

    return all(o.spectral or (o.stat == "final" and QUANTITIES.get(o.quantity, ("",))[0] not in ("rotvec", "angle_z"))
               for o in outputs)


def run_case(study_or_parts, overrides) -> dict:
    """Run one case: the base model with the study's fixed ``--set`` values and the case's own
    ``overrides`` (:meth:`Study.case_overrides`; equal to ``loads_model`` with both, see
    :class:`~gebeam.io.model_file.ModelTemplate`), run its analysis, compute the outputs.  Never
    raises for the case's own problems: returns ``{"status", "message",
    "seconds", "newton_iterations", "outputs": {name: value}}`` with NaN outputs when the model
    rejects the parameters (status ``invalid``) or the run fails (``failed``)."""
    from .analysis import run
    from .io.model_file import ModelFileError
    from .solver import ConvergenceError

    model_text, model_source, outputs, time_grid, fixed = (study_or_parts.parts if isinstance(study_or_parts, Study)
                                                           else study_or_parts)
    t0 = time.perf_counter()
    status, message, iterations = "completed", "", 0
    values = {}
    try:
        model, analysis = _template(model_text, model_source, fixed).variant(overrides)
    except ModelFileError as e:
        status, message = "invalid", str(e)
    except Exception as e:  # noqa: BLE001 - a case's problem is stored, the sweep goes on
        status, message = "invalid", f"{type(e).__name__}: {e}"
    else:
        analysis.sections = False  # no output reads strains or stresses: not stored (the motion is the same)
        if analysis.kind == "dynamic" and _final_only(outputs):
            # outputs of the last step alone: the run stores its first and last steps (the last user
            # step is always stored) and marches as it does storing every step, to the bit
            analysis.output_every = FINAL_ONLY
        try:
            if analysis.kind in ("static", "dynamic"):
                result = _run_reusing(run, model_source, model, analysis)
            else:
                result = run(model, analysis)
            modes = _modes(model, analysis, result, outputs)
            data = getattr(result, "data", {})
            iterations = int(np.sum(data["newton_iterations"])) if "newton_iterations" in data else 0
            values = {o.name: o.evaluate(result, time_grid, modes) for o in outputs}
        except ConvergenceError as e:
            _SYSTEMS.clear()  # a fresh system for the next case
            status, message = "failed", str(e)
            if e.result is not None:
                iterations = int(np.sum(e.result.data["newton_iterations"]))
        except Exception as e:  # noqa: BLE001
            _SYSTEMS.clear()
            status, message = "failed", f"{type(e).__name__}: {e}"
    if status != "completed":
        values = {o.name: (np.full(len(time_grid), np.nan) if o.stat == "history" else math.nan) for o in outputs}
    return {"status": status, "message": message, "seconds": time.perf_counter() - t0,
            "newton_iterations": iterations, "outputs": values}
