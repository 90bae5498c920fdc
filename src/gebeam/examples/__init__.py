"""Built-in examples: the seed's four problems, two spatial classics and three stability problems, as
shipped model files.

Each :class:`Example` has one or more *cases* -- a model file (``<stem>.toml`` in this package) and
the overrides that make the case (P1 runs its file at h = 0.05 and at h = 0.25) -- and the code of
its figures.  :func:`run_example` runs every case, writes its results (HDF5, if h5py is there), the
figures and an animation into a directory, and returns the paths written.

>>> sorted(EXAMPLES)[:4]
['buckled_column', 'deep_arch', 'flying_spaghetti_3d', 'lees_frame']
>>> EXAMPLES["p2_robot_arm"].model_file.name
'p2_robot_arm.toml'
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import figures as _figures
from .builders import BUILDERS

__all__ = ["Example", "Case", "EXAMPLES", "STUDIES", "run_example", "run_cases", "load_case", "MODEL_DIR"]

MODEL_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Case:
    """One run of an example: the model file ``<stem>.toml`` with ``overrides`` ("key=value")."""

    label: str
    stem: str
    overrides: tuple[str, ...] = ()
    tag: str = ""  # suffix of the results file of a case that is not the plain model file

    @property
    def model_file(self) -> Path:
        return MODEL_DIR / f"{self.stem}.toml"

    @property
    def results_name(self) -> str:
        return f"{self.stem}_{self.tag}.h5" if self.tag else f"{self.stem}.h5"


@dataclass(frozen=True)
class Example:
    """A built-in example: ``name``, one-line ``description``, its ``cases`` and figure code."""

    name: str
    description: str
    cases: tuple[Case, ...]
    figure_function: Callable = field(repr=False, compare=False)
    animate_cases: tuple[int, ...] = (0,)  # the cases drawn together in the animation
    animation_every: float | None = None
    animation_options: dict = field(default_factory=dict, repr=False, compare=False)  # for plot.animate

    @property
    def model_file(self) -> Path:
        """The model file of the first case (the one ``gebeam example NAME`` copies)."""
        return self.cases[0].model_file

    @property
    def model_files(self) -> list[Path]:
        return list(dict.fromkeys(c.model_file for c in self.cases))

    def figures(self, cases: dict, directory) -> list[Path]:
        """Write the figures of the runs ``cases`` (label -> (model, analysis, result)) into
        ``directory``; returns their paths."""
        return self.figure_function(cases, directory)

    def animate(self, cases: dict, path) -> Path:
        """Write the animation of the example's main case, or of its cases drawn together (P3's
        follower and dead load), of the runs ``cases`` to ``path``."""
        from .. import plot

        runs = list(cases.items())
        chosen = [runs[k] for k in self.animate_cases if k < len(runs)]
        results = [c[1][2] for c in chosen]
        labels = [c[0] for c in chosen] if len(chosen) > 1 else None
        return plot.animate(results if labels else results[0], path, every=self.animation_every,
                            title=self.name, labels=labels, **self.animation_options)


def _ex(name, description, cases, figure_function, **kw):
    return Example(name, description, tuple(cases), figure_function, **kw)


EXAMPLES: dict[str, Example] = {e.name: e for e in (
    _ex("p1_damped_cantilever",
        "Seed P1: cantilever, tip load pulse, velocity damping on part of the free vibration (h 0.05, 0.25)",
        [Case("h = 0.05", "p1_damped_cantilever"),
         Case("h = 0.25", "p1_damped_cantilever", ("analysis.dt=0.25",), tag="h0.25"),
         Case("h = 0.25, generalised-alpha (rho_inf = 0.5)", "p1_damped_cantilever",
              ("analysis.dt=0.25", "analysis.integrator=generalized_alpha",
               "analysis.integrator_parameters.rho_inf=0.5"), tag="h0.25_galpha")], _figures.p1_figures),
    _ex("p2_robot_arm",
        "Seed P2: arm pinned at one end, spun up by a hinge moment pulse M = 80 on [0, 2.5]",
        [Case("M = 80 on [0, 2.5]", "p2_robot_arm")], _figures.p2_figures, animation_every=0.1),
    _ex("p3_follower_vs_dead",
        "Seed P3: cantilever under a tip load F0 sin(2t), follower against dead",
        [Case("follower load", "p3_follower"), Case("dead load", "p3_dead")], _figures.p3_figures,
        animate_cases=(0, 1), animation_every=0.05),
    _ex("p4_flying_beam",
        "Seed P4: free-flying beam, force and moment pulse, EI = 500, h = 0.1 (seed Fig. 9a)",
        [Case("EI = 500, h = 0.1", "p4_flying_beam")], _figures.p4_figures, animation_every=0.1),
    _ex("p4_flying_beam_flexible",
        "Seed P4 variant: free-flying beam with EI = 250, h = 0.5 (seed Fig. 9b)",
        [Case("EI = 250, h = 0.5", "p4_flying_beam_flexible")], _figures.p4_flexible_figures),
    _ex("flying_spaghetti_3d",
        "Simo & Vu-Quoc 1988: free beam in space under a hat pulse of force and two moments",
        [Case("3D", "flying_spaghetti_3d")], _figures.spaghetti_3d_figures, animation_every=0.1),
    _ex("spin_up",
        "Kane-Ryan-Banerjee spin-up: hub angle prescribed, 0 to 4 rad/s in 15 s",
        [Case("spin-up", "spin_up")], _figures.spin_up_figures, animation_every=0.2,
        animation_options={"t_to": 18.0, "fps": 20}),  # the spin-up and 3 s at full speed, 0.4 rad a frame
    _ex("lees_frame",
        "Lee's frame: arc-length through both limit points and the snap-back (limit load 18.5 EI/L^2)",
        [Case("dead load", "lees_frame")], _figures.lees_frame_figures),
    _ex("buckled_column",
        "Perfect cantilever column: bifurcation at the Euler load, branch switching onto the elastica",
        [Case("Euler column", "buckled_column")], _figures.buckled_column_figures),
    _ex("deep_arch",
        "DaDeppo & Schmidt's deep arch: snap-through past the limit load 8.97 EI/R^2, to the second limit point",
        [Case("apex load", "deep_arch")], _figures.deep_arch_figures),
)}


# parameter studies of the examples (gebeam sweep; docs/sweeps.md): name -> (description, study file)
STUDIES: dict[str, tuple[str, Path]] = {
    "p4_ei_pulse": ("Study: P4's final position and energy against EI and pulse length (5 x 5 grid)",
                    MODEL_DIR / "studies" / "p4_ei_pulse.toml"),
    "p1_monte_carlo": ("Study: Monte Carlo of P1's peak tip deflection, random section properties (Latin "
                       "hypercube, 64 cases)", MODEL_DIR / "studies" / "p1_monte_carlo.toml"),
}


def _get(name) -> Example:
    if name not in EXAMPLES:
        close = difflib.get_close_matches(name, list(EXAMPLES), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else f"; examples: {', '.join(EXAMPLES)}"
        raise KeyError(f"unknown example {name!r}{hint}")
    return EXAMPLES[name]


def load_case(case: Case, overrides=None, source: str = "file"):
    """(Model, Analysis) of ``case``: from its shipped model file (``source="file"``) or from the
    Python builder it was generated from (``source="builder"``), with the case's overrides and
    then ``overrides`` applied (same "key=value" syntax as ``gebeam run --set``)."""
    from ..io.model_file import dumps_model, load_model, loads_model

    ov = list(case.overrides) + list(overrides or [])
    if source == "file":
        return load_model(case.model_file, ov)
    if source == "builder":
        model, analysis = BUILDERS[case.stem]()
        return loads_model(dumps_model(model, analysis), f"<builder {case.stem}>", ov)
    raise ValueError(f"source must be 'file' or 'builder', not {source!r}")


def run_cases(name: str, overrides=None, *, source: str = "file", progress=None) -> dict:
    """Run every case of the example ``name`` in memory (no files): returns
    ``{label: (model, analysis, result)}``, what :meth:`Example.figures` takes."""
    from .. import analysis as _analysis

    ex = _get(name)
    out = {}
    for case in ex.cases:
        model, analysis = load_case(case, overrides, source)
        out[case.label] = (model, analysis, _analysis.run(model, analysis, progress=progress))
    return out


def run_example(name: str, directory, overrides=None, *, animation: bool = True, results: bool = True,
                source: str = "file", progress=None, on_case=None) -> list[Path]:
    """Run the example ``name``: every case's results (``<case>.h5``, if h5py is installed and
    ``results``), the figures and an animation (``<name>.gif``) are written into ``directory``
    (created if missing); returns the paths written.

    ``on_case(label, result, seconds)`` is called after each case's run, with its wall time (the
    command prints the run summary of ``gebeam run`` there).

    ``overrides``: "key=value" strings applied to every case (e.g. ``["analysis.t_end=3"]`` for a
    short run).  Raises FileExistsError before running anything if a results file or the animation
    is already there (results are never overwritten); a ConvergenceError of a case propagates
    after its results file has been closed as "failed", with the converged steps in it.
    """
    import time

    from .. import analysis as _analysis
    from ..io.model_file import dumps_model

    ex = _get(name)
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise NotADirectoryError(f"{directory}: exists and is not a directory")
    loaded = [(c, *load_case(c, overrides, source)) for c in ex.cases]
    directory.mkdir(parents=True, exist_ok=True)
    hdf5 = None
    if results:
        try:
            from ..io import hdf5
        except ImportError:  # pragma: no cover - h5py missing: figures only
            hdf5 = None
    results_paths = [directory / c.results_name for c in ex.cases] if hdf5 is not None else []
    gif = directory / f"{ex.name}.gif"
    for p in results_paths + ([gif] if animation else []):
        if p.exists():
            raise FileExistsError(f"{p}: exists (results are never overwritten)")
    written: list[Path] = []
    cases = {}
    for k, (case, model, analysis) in enumerate(loaded):
        writer = None
        if hdf5 is not None:
            writer = hdf5.ResultsWriter(results_paths[k], model_text=dumps_model(model, analysis),
                                        meta={"example": ex.name, "case": case.label,
                                              "overrides": list(case.overrides) + list(overrides or [])})
        start = time.perf_counter()
        try:
            result = _analysis.run(model, analysis, observer=writer, progress=progress)
        except BaseException as err:
            if writer is not None:
                writer.close("failed", str(err)[:4000])
                if results_paths[k].exists():
                    written.append(results_paths[k])
            raise
        if writer is not None:
            writer.close("completed")
            written.append(results_paths[k])
        cases[case.label] = (model, analysis, result)
        if on_case is not None:
            on_case(case.label, result, time.perf_counter() - start)
    written += ex.figures(cases, directory)
    if animation:
        written.append(ex.animate(cases, gif))
    return written
