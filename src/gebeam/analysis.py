"""Analysis settings and the single entry point :func:`run` (static, dynamic, path or buckling).

>>> import gebeam as gb
>>> a = gb.Analysis(kind="dynamic", t_end=1.0, dt=0.01)
>>> a.integrator
Newmark(beta=0.25, gamma=0.5)
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .buckling import BucklingSettings
from .integrators import INTEGRATORS, Newmark, Static
from .newton import NewtonSettings
from .stability import PathSettings

__all__ = ["Analysis", "run"]


@dataclass
class Analysis:
    """What to solve and how.

    kind: "static" (load stepping, ``static``), "dynamic" (time stepping from 0 to ``t_end``
    with step ``dt`` and ``integrator``), "path" (arc-length continuation with critical points,
    ``path``: :class:`~gebeam.stability.PathSettings`), "buckling" (linearised buckling,
    ``buckling``: :class:`~gebeam.buckling.BucklingSettings`) or "modal" (natural frequencies and
    mode shapes, ``modal``: :class:`~gebeam.modal.ModalSettings`).  ``output_every``: store every k-th step.
    ``max_cuts``: a time step (or static load step) whose Newton iteration fails is halved and
    retried up to this many times (down to ``dt / 2**max_cuts``); 0 disables step cutting.
    ``tolerance``: error control of a dynamic run (None: fixed steps; see
    :func:`~gebeam.solver.solve_dynamic`): each step's local error estimate, displacements relative
    to the model size and rotations in rad, below it; ``dt`` is then the largest step.
    ``rotation``: a :class:`~gebeam.rotating.Rotation` (or its fields as a dict): the dynamic run in
    that rotating frame, from its steady state (:func:`gebeam.rotating.solve_dynamic`).
    """

    kind: str = "dynamic"
    t_end: float = 1.0
    dt: float = 0.01
    integrator: object = field(default_factory=Newmark)
    newton: NewtonSettings = field(default_factory=NewtonSettings)
    output_every: int = 1
    static: Static = field(default_factory=Static)
    sections: bool = True
    max_cuts: int = 8
    tolerance: float | None = None
    path: PathSettings = field(default_factory=PathSettings)
    buckling: BucklingSettings = field(default_factory=BucklingSettings)
    modal: object = None  # ModalSettings (gebeam.modal) for kind = "modal"
    rotation: object = None  # gebeam.rotating.Rotation: a dynamic run in that rotating frame

    KINDS = ("static", "dynamic", "path", "buckling", "modal")

    def __post_init__(self):
        if self.kind not in self.KINDS:
            raise ValueError(f"analysis kind must be one of {', '.join(map(repr, self.KINDS))}, not {self.kind!r}")
        if isinstance(self.path, dict):
            self.path = PathSettings(**self.path)
        if isinstance(self.buckling, dict):
            self.buckling = BucklingSettings(**self.buckling)
        if self.kind == "modal" or self.modal is not None:
            from .modal import ModalSettings

            if self.modal is None:
                self.modal = ModalSettings()
            elif isinstance(self.modal, dict):
                self.modal = ModalSettings(**self.modal)
        if self.rotation is not None:
            from .rotating import Rotation

            if isinstance(self.rotation, dict):
                self.rotation = Rotation(**self.rotation)
            if self.kind != "dynamic":
                raise ValueError(f"analysis rotation is for kind 'dynamic' (a run in a rotating frame), "
                                 f"not {self.kind!r}")
        if isinstance(self.integrator, str):
            if self.integrator not in INTEGRATORS:
                raise ValueError(f"unknown integrator {self.integrator!r}; choose from {', '.join(INTEGRATORS)}")
            self.integrator = INTEGRATORS[self.integrator]()
        if isinstance(self.newton, dict):
            self.newton = NewtonSettings(**self.newton)
        if isinstance(self.static, dict):
            self.static = Static(**self.static)


def run(model, analysis: Analysis, *, initial_state=None, progress=None, observer=None, keep_history=True,
        system=None):
    """Run ``analysis`` on ``model`` and return the :class:`~gebeam.results.Result`
    (``keep_history=False``: a dynamic run's stored steps go to ``observer`` only, see
    :func:`~gebeam.solver.solve_dynamic`; ``system``: a :class:`~gebeam.system.System` of a
    variant of ``model`` to re-use in a static or dynamic analysis, see
    :meth:`~gebeam.system.System.update_model`); a modal analysis returns a
    :class:`~gebeam.modal.ModalResult` or, for a sweep, a :class:`~gebeam.modal_sweep.ModalSweep`."""
    from .buckling import solve_buckling
    from .solver import solve_dynamic, solve_static
    from .stability import solve_path

    if analysis.kind == "path":
        return solve_path(model, analysis.path, newton=analysis.newton, observer=observer,
                          sections=analysis.sections, keep_history=keep_history)
    if analysis.kind == "buckling":
        return solve_buckling(model, analysis.buckling, newton=analysis.newton, observer=observer)
    if analysis.kind == "modal":
        from .modal import run_modal

        return run_modal(model, analysis)
    if analysis.kind == "static":
        return solve_static(model, analysis.static, newton=analysis.newton, observer=observer,
                            max_cuts=analysis.max_cuts, system=system)
    if analysis.rotation is not None:  # in a rotating frame, from its steady state
        from . import rotating

        return rotating.solve_dynamic(model, analysis.rotation, analysis.t_end, analysis.dt, analysis.integrator,
                                      initial_state=initial_state, newton=analysis.newton,
                                      output_every=analysis.output_every, sections=analysis.sections,
                                      progress=progress, observer=observer, max_cuts=analysis.max_cuts,
                                      keep_history=keep_history, tolerance=analysis.tolerance)
    return solve_dynamic(model, analysis.t_end, analysis.dt, analysis.integrator, analysis.newton,
                         analysis.output_every, initial_state=initial_state,
                         sections=analysis.sections, progress=progress, observer=observer,
                         max_cuts=analysis.max_cuts, keep_history=keep_history,
                         tolerance=analysis.tolerance, system=system)
