"""The ``gebeam`` command: run model files, plot and export results, built-in examples.

Exit status: 0 success, 1 the analysis failed (Newton did not converge; the steps computed so far are
kept in the results file), 2 a user error (bad model file, option or path; existing results without
``--overwrite``), reported as one line on stderr without a traceback.

>>> main(["--version"])  # doctest: +ELLIPSIS
gebeam ...
0
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import math
import os
import shutil
import sys
import time
from pathlib import Path

from gebeam.progress import RunProgress

__all__ = ["main", "build_parser", "UserError"]


def _print(*args, **kwargs):
    """``print`` to stdout that a closed pipe does not break (``gebeam run m.toml | head -1``):
    once the reader has gone, stdout goes to /dev/null (also for the interpreter's last flush) and
    the command goes on to its own exit status."""
    try:
        print(*args, **kwargs)
        if kwargs.get("flush"):
            sys.stdout.flush()
    except BrokenPipeError:
        _stdout_gone()


def _stdout_gone():
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # no file descriptor behind sys.stdout (a test's capture)
        pass


class UserError(Exception):
    """A problem with the user's input: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _need(module: str, extra: str | None = None):
    """Import a gebeam module that needs an optional dependency, or explain what to install."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name and not e.name.startswith("gebeam"):
            hint = f": pip install 'gebeam[{extra}]'" if extra else ""
            raise UserError(f"this command needs the package {e.name}{hint}") from None
        raise UserError(f"{module} is not available in this installation of gebeam") from None


def _existing(path, what="file") -> Path:
    p = Path(path)
    if not p.exists():
        raise UserError(f"{p}: no such {what}")
    return p


# ----------------------------------------------------------------------------------------------
# progress (gebeam.progress: tqdm's bars) and summary
# ----------------------------------------------------------------------------------------------
def _vec(v):
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"


def summary(result, wall_time=None, status="completed", info=None) -> str:
    """The closing summary of a run: steps, Newton iterations, wall time, where the time stepping's
    time went (``info``: the run's, by default the result's), energy and momentum balance."""
    import numpy as np

    d = result.data
    its = np.asarray(d.get("newton_iterations", []))
    n = int(its.size)
    t = d["t"]
    kind = (info or {}).get("analysis") or result.info.get("analysis", "dynamic")
    lines = []
    what = {"static": "load steps", "path": "path steps", "buckling": "base state"}.get(kind, "time steps")
    head = f"{status}: {n} {what}" if kind != "buckling" else f"{status}: linearised buckling"
    if len(t) and kind != "buckling":
        head += f" to {'t =' if kind == 'dynamic' else 'load factor'} {t[-1]:.6g}"
    if n:
        head += f", {int(its.sum())} Newton iterations (mean {its.mean():.2f}, max {int(its.max())} per step)"
    cuts = int(result.info.get("step_cuts", 0) or 0)
    if cuts:
        head += f", {cuts} step cut{'s' if cuts > 1 else ''}"
    info = result.info if info is None else info
    rejected = int(info.get("rejected_steps", 0) or 0)
    if rejected:
        head += (f", {rejected} converged step{'s' if rejected > 1 else ''} rejected as spurious roots and "
                 "cut (first: " + str(info.get("first_rejection", "")) + ")")
    if wall_time is not None:
        head += f", wall time {wall_time:.2f} s"
    lines.append(head)
    if kind == "path" and info.get("stop"):
        lines[-1] += f" (stopped: {info['stop']})"
    for k, cp in enumerate(result.info.get("critical_points") or info.get("critical_points") or []):
        cp = cp if isinstance(cp, dict) else cp.as_dict()
        if kind == "buckling":
            lines.append(f"buckling mode {k + 1}: critical load factor {cp['load_factor']:.8g}")
        else:
            lines.append(f"{cp['kind']} point at load factor {cp['load_factor']:.8g} (arc length "
                         f"{cp['arc_length']:.6g}, stored step {cp['step']})")
    if info.get("no_load"):
        lines.append(f"warning: no load applied: {info['no_load']}")
    tm, march = info.get("timings"), info.get("wall_time")
    if tm and march:
        rest = max(float(march) - sum(tm.values()), 0.0)
        stage = {"path": "path-following", "buckling": "buckling analysis", "static": "load stepping"}.get(
            kind, "time stepping")
        loop = f"the compiled step loop {tm['compiled_loop']:.3g} s, " if tm.get("compiled_loop") else ""
        lines.append(f"{stage} {march:.3g} s: {loop}assembly {tm['assembly']:.3g} s, residuals alone "
                     f"{tm['residual']:.3g} s, linear solves {tm['solve']:.3g} s, updates {tm['update']:.3g} s, "
                     f"the rest (predictors, work of the loads, storing results) {rest:.3g} s")
    if len(t) and kind == "static":
        # no energy balance: the work of the loads along a static load path is only approximated by
        # the load steps (trapezoidal in the load factor, exact for a linear response alone)
        lines.append(f"strain energy at load factor {t[-1]:.6g}: {float(d['strain_energy'][-1]):.6g}")
    elif len(t) and kind != "buckling":
        E = d["kinetic_energy"] + d["strain_energy"]
        left = float(E[-1] - E[0])
        right = float(d["external_work"][-1] - d["damping_work"][-1])
        scale = max(float(np.max(np.abs(E))), float(np.max(np.abs(d["external_work"]))),
                    float(np.max(np.abs(d["damping_work"]))), 1e-300)
        lines.append(f"energy: kinetic + strain - initial = {left:.6g}; external work - damping work = "
                     f"{right:.6g}; difference {left - right:.3g} ({abs(left - right) / scale:.2e} of the "
                     f"largest energy)")
        if kind == "dynamic":
            lines.append(f"linear momentum: {_vec(d['linear_momentum'][0])} -> "
                         f"{_vec(d['linear_momentum'][-1])}")
            lines.append(f"angular momentum (about the origin): {_vec(d['angular_momentum'][0])} -> "
                         f"{_vec(d['angular_momentum'][-1])}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# commands
# ----------------------------------------------------------------------------------------------
def _fmt_float(x: float) -> str:
    return repr(float(x))


def cmd_run(args) -> int:
    import gebeam as gb
    from gebeam.io.model_file import dumps_model, load_model
    from gebeam.resources import ResourceError
    from gebeam.solver import ConvergenceError, SingularModelError

    if args.resume:
        return _resume(args)
    if not args.model:
        raise UserError("give a model file (gebeam run MODEL.toml) or --resume RESULTS.h5")
    overrides = list(args.set or [])
    if args.t_end is not None:
        overrides.append(f"analysis.t_end={_fmt_float(args.t_end)}")
    model_path = _existing(args.model)
    model, analysis = load_model(model_path, overrides)
    out = Path(args.output) if args.output else model_path.with_suffix(".h5")
    if out.resolve() == model_path.resolve():
        raise UserError(f"{out}: the results file would replace the model file; choose another -o")
    if out.is_dir():
        raise UserError(f"{out}: is a directory; give a results file name (e.g. {out / model_path.stem}.h5)")
    if not out.parent.is_dir():
        raise UserError(f"{out.parent}: no such directory (for the results file {out.name})")
    if out.exists() and not args.overwrite:
        raise UserError(f"{out}: results file exists; use --overwrite to replace it or -o for another name")
    hdf5 = _need("gebeam.io.hdf5", "io")
    meta = {"model_file": str(model_path), "overrides": " ".join(overrides), "gebeam_version": gb.__version__}
    if analysis.kind == "modal":
        return _run_modal(args, model, analysis, out, meta, dumps_model(model, analysis))
    try:
        writer = hdf5.ResultsWriter(out, model_text=dumps_model(model, analysis), meta=meta,
                                    overwrite=args.overwrite)
    except FileExistsError:
        raise UserError(f"{out}: results file exists; use --overwrite to replace it") from None
    except (OSError, hdf5.ResultsFileError) as e:
        raise UserError(f"{out}: cannot write results: {e}") from None
    progress = RunProgress(analysis.t_end, analysis.dt, enabled=not args.quiet)
    t0 = time.perf_counter()
    try:
        # the file keeps the history: memory holds one stored step, however long the run
        run = gb.run(model, analysis, observer=writer, progress=progress, keep_history=False)
        writer.close("completed")
    except hdf5.ResultsWriteError as e:
        progress.clear()
        _close_quietly(writer, "failed", str(e))
        return _write_failed(hdf5, out, e)
    except (SingularModelError, ResourceError) as e:  # found before anything is written
        progress.clear()
        _close_quietly(writer, "failed", str(e))
        raise UserError(f"{model_path}: {e}") from None
    except ConvergenceError as e:
        progress.clear()
        try:
            writer.close("failed", str(e))
        except hdf5.ResultsWriteError as we:
            print(f"gebeam: analysis failed: {e}", file=sys.stderr)
            return _write_failed(hdf5, out, we)
        print(f"gebeam: analysis failed: {e}", file=sys.stderr)
        if e.result is not None and not args.quiet:
            with hdf5.load_results(out) as stored:
                _print(summary(stored, time.perf_counter() - t0, status="failed", info=e.result.info))
        print(f"results so far: {out}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        progress.clear()
        _close_quietly(writer, "interrupted", "interrupted by the user")
        print(f"gebeam: interrupted; results so far: {out}", file=sys.stderr)
        return 130
    except BaseException as e:
        progress.clear()
        try:
            writer.close("failed", f"{type(e).__name__}: {e}")
        except Exception:  # noqa: BLE001 - the original error is the one to report
            pass
        raise
    progress.clear()
    if not args.quiet:
        with hdf5.load_results(out) as stored:
            _print(summary(stored, time.perf_counter() - t0, info=run.info))
        _print(f"results: {out}")
    return 0


def _close_quietly(writer, status, message):
    """Close a results writer after another error, which is the one reported."""
    try:
        writer.close(status, message)
    except Exception:  # noqa: BLE001 - already failed: the first error is the one to report
        pass


def _write_failed(hdf5, path, err) -> int:
    """Report a results file that could not be written (exit 1): what is readable in it and how
    to go on."""
    try:
        with hdf5.load_results(path) as stored:
            kept = (f"the {stored.n_steps} stored steps up to t = {float(stored.t[-1]):.6g} are in {path} "
                    f"(status {stored.status!r})")
            resumable = stored.final_state is not None and stored.info.get("analysis") == "dynamic"
    except Exception:  # noqa: BLE001 - nothing readable was written
        kept, resumable = f"{path} holds no complete step", False
    how = f"; free space, then continue with: gebeam run --resume {path}" if resumable else ""
    print(f"gebeam run: error: {err}; {kept}{how}", file=sys.stderr)
    return 1
def _run_modal(args, model, analysis, out, meta, model_text) -> int:
    """``analysis.kind = "modal"``: the modes (or a sweep of them) into a modal results file."""
    import gebeam as gb
    from gebeam.io.modes import write_modes
    from gebeam.solver import ConvergenceError

    t0 = time.perf_counter()
    try:
        res = gb.run(model, analysis)
    except ConvergenceError as e:
        print(f"gebeam: analysis failed: {e}", file=sys.stderr)
        return 1
    try:
        write_modes(out, res, model_text=model_text, meta=meta, overwrite=args.overwrite)
    except FileExistsError:
        raise UserError(f"{out}: results file exists; use --overwrite to replace it") from None
    except OSError as e:
        raise UserError(f"{out}: cannot write results: {e}") from None
    if not args.quiet:
        print(modal_summary(res, time.perf_counter() - t0))
        print(f"results: {out}")
    return 0


def modal_summary(res, wall_time=None) -> str:
    """The text a modal run prints: the table of modes, or of a sweep's tracked frequencies."""
    from gebeam.modal_sweep import ModalSweep

    if not isinstance(res, ModalSweep):
        lines = [res.table()]
    else:
        name = "rotation speed [rad/s]" if res.parameter_name == "rotation_speed" else "load factor"
        m = res.eigenvalues.shape[1]
        lines = [f"{name:>24}  " + " ".join(f"{'f' + str(j + 1) + ' [Hz]':>11}" for j in range(m))]
        for p, f in zip(res.parameter, res.frequency_hz):
            lines.append(f"{p:24.6g}  " + " ".join(f"{v:11.5g}" for v in f))
        if res.instability:
            i = res.instability
            lines.append(f"{i['kind']} at {name} {i['parameter']:.6g} (stable at {i['parameter_stable']}), "
                         f"frequency {i['omega'] / (2 * math.pi):.5g} Hz")
        elif res.parameter_name == "load_factor":
            lines.append("no flutter or divergence in the sweep")
    if wall_time is not None:
        lines.append(f"wall time {wall_time:.2f} s")
    return "\n".join(lines)


def _load_modes(path):
    from gebeam.io.hdf5 import ResultsFileError
    from gebeam.io.modes import load_modes

    try:
        return load_modes(_existing(path))
    except ResultsFileError as e:
        raise UserError(str(e)) from None


def _is_modes(path) -> bool:
    from gebeam.io.modes import is_modes_file

    return Path(path).exists() and is_modes_file(path)


def _mode_of(path, k):
    """Mode k (counted from 1) of a modal results file, as a Result of one period."""
    from gebeam.modal_sweep import ModalSweep

    res = _load_modes(path)
    if isinstance(res, ModalSweep):
        raise UserError(f"{path}: holds a sweep (a Campbell diagram or a load sweep); --mode needs the modes "
                        "of one state (gebeam plot draws the sweep)")
    if not 1 <= k <= res.n_modes:
        raise UserError(f"--mode {k}: {path} holds modes 1 to {res.n_modes}")
    return res, res.animation(k - 1)


def _resume(args) -> int:
    from gebeam.io.model_file import loads_model
    from gebeam.solver import ConvergenceError

    if args.set:
        raise UserError("--set cannot be used with --resume (the stored model is continued); use --t-end")
    if args.output:
        raise UserError("-o cannot be used with --resume: the results file is extended in place")
    path = _existing(args.resume)
    hdf5 = _need("gebeam.io.hdf5", "io")
    if args.model:  # it must be the model the results were computed with
        from gebeam.io.model_file import load_model

        try:
            old = hdf5.load_results(path)
            text = old.model_text
            old.close()
        except hdf5.ResultsFileError as e:
            raise UserError(str(e)) from None
        stored = loads_model(text, f"{path} (stored model)")
        given = load_model(_existing(args.model))
        if stored is not None and given[0] != stored[0]:
            raise UserError(f"{args.model}: differs from the model stored in {path}; --resume continues the "
                            "stored model (leave MODEL out)")
    progress = RunProgress(args.t_end, None, enabled=not args.quiet)
    t0 = time.perf_counter()
    try:
        result = hdf5.resume(path, t_end=args.t_end, progress=progress)
    except hdf5.ResultsWriteError as e:
        progress.clear()
        if "file is unchanged" in str(e):  # the copy to continue in could not be written
            print(f"gebeam run: error: {e}", file=sys.stderr)
            return 1
        return _write_failed(hdf5, path, e)
    except hdf5.ResultsFileError as e:
        progress.clear()
        raise UserError(str(e)) from None
    except ValueError as e:  # e.g. t_end before the stored end
        progress.clear()
        raise UserError(f"{path}: cannot resume: {e}") from None
    except ConvergenceError as e:
        progress.clear()
        print(f"gebeam: analysis failed: {e}", file=sys.stderr)
        print(f"results so far: {path}", file=sys.stderr)
        return 1
    progress.clear()
    if not args.quiet:
        _print(summary(result, time.perf_counter() - t0))
        _print(f"results: {path}")
    return 0


def _load_results(path):
    hdf5 = _need("gebeam.io.hdf5", "io")
    p = _existing(path)
    try:
        return hdf5.load_results(p)
    except hdf5.ResultsFileError as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(f"{p}: not a gebeam results file ({e})") from None


def _check_node(result, node):
    try:
        result.nodes(node)
    except KeyError as e:
        names = sorted(result.node_sets)
        close = difflib.get_close_matches(node, names, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else f"; defined: {', '.join(names)}"
        raise UserError(f"unknown node set {node!r}{hint}") from e


def _default_out(results, suffix):
    p = Path(results)
    return p.with_name(p.stem + suffix)


def _writable(path: Path, overwrite: bool):
    if path.exists() and not overwrite:
        raise UserError(f"{path}: file exists; use --overwrite to replace it")
    if not path.parent.exists():
        raise UserError(f"{path.parent}: no such directory")


def cmd_plot(args) -> int:
    from gebeam.results import QUANTITIES

    if Path(args.results).suffix.lower() == ".zarr":
        if args.modes:
            raise UserError("--modes goes with a path or buckling results file (.h5), not a study store")
        return _plot_study(args)
    if _is_modes(args.results):
        res = _load_modes(args.results)
        out = Path(args.output) if args.output else _default_out(args.results, "_modes.png")
        _check_ext(out, (".png", ".svg", ".pdf"))
        _writable(out, args.overwrite)
        plot = _need("gebeam.plot", "plot")
        from gebeam.modal_sweep import ModalSweep

        if isinstance(res, ModalSweep):
            plot.plot_campbell(res, out)
        else:
            plot.plot_mode_shapes(res, out, range(min(res.n_modes, 6)))
        print(out)
        return 0
    result = None
    if args.modes or not (args.node or args.quantity):
        result = _load_results(args.results)
        if args.modes or result.info.get("analysis") == "buckling":
            if not result.info.get("critical_points"):
                raise UserError(f"{args.results}: no buckling modes or critical points to draw")
            out = Path(args.output) if args.output else _default_out(args.results, "_modes.png")
            _check_ext(out, (".png", ".svg", ".pdf"))
            _writable(out, args.overwrite)
            _need("gebeam.plot", "plot").plot_modes(result, out)
            _print(out)
            return 0
    if not args.node or not args.quantity:
        raise UserError("plot needs --node NAME and --quantity Q1,Q2 (or --modes)")
    quantities = [q.strip() for q in args.quantity.split(",") if q.strip()]
    if not quantities:
        raise UserError("--quantity needs at least one name, e.g. ux,uy")
    for q in quantities:
        if q not in QUANTITIES:
            close = difflib.get_close_matches(q, list(QUANTITIES), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; choose from {', '.join(QUANTITIES)}"
            raise UserError(f"unknown quantity {q!r}{hint}")
    out = Path(args.output) if args.output else _default_out(args.results, f"_{args.node}.png")
    _check_ext(out, (".png", ".svg", ".pdf"))
    _writable(out, args.overwrite)
    result = result or _load_results(args.results)
    _check_node(result, args.node)
    plot = _need("gebeam.plot", "plot")
    if result.info.get("analysis") == "path":
        if result.nodes(args.node).size != 1:
            raise UserError(f"a path plot needs a single node; {args.node!r} holds {result.nodes(args.node).size}")
        plot.plot_path(result, args.node, quantities, out)
    else:
        plot.plot_history(result, args.node, quantities, out)
    _print(out)
    return 0


def _plot_study(args) -> int:
    if args.node:
        raise UserError("--node goes with a results file (.h5); a study store's outputs are chosen by --quantity")
    path = _existing(args.results, "study store")
    out = Path(args.output) if args.output else _default_out(args.results, ".png")
    _check_ext(out, (".png", ".svg", ".pdf"))
    _writable(out, args.overwrite)
    ps = _need("gebeam.parameter_sweep", "sweep")
    _need("gebeam.plot", "plot")
    from gebeam.sweep_plot import plot_study, study_outputs

    try:
        ds = ps.open_study_store(path)
    except Exception as e:  # noqa: BLE001 - not a zarr store
        raise UserError(f"{path}: not a gebeam study store ({type(e).__name__}: {e})") from None
    with ds:
        if "status" not in ds or "study" not in ds.attrs:
            raise UserError(f"{path}: not a gebeam study store")
        names = [q.strip() for q in (args.quantity or "").split(",") if q.strip()] or None
        for n in names or []:
            if n not in study_outputs(ds):
                known = study_outputs(ds)
                close = difflib.get_close_matches(n, known, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else f"; the store has {', '.join(known)}"
                raise UserError(f"unknown output {n!r}{hint}")
        plot_study(ds.load(), out, names)
    _print(out)
    return 0


def cmd_sweep(args) -> int:
    from gebeam.study import StudyFileError, load_study

    ps = _need("gebeam.parameter_sweep", "sweep")
    for mod in ("xarray", "zarr", "distributed") if args.workers != 0 or args.scheduler else ("xarray", "zarr"):
        _need(mod, "sweep")
    if args.workers is not None and (args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")):
        raise UserError("--workers sets up a local cluster; with --scheduler (or DASK_SCHEDULER_ADDRESS) the "
                        "cluster's workers run the cases")
    if args.workers is not None and args.workers < 0:
        raise UserError(f"--workers must be >= 0 (0: serially in this process), got {args.workers}")
    if args.batch_size is not None and args.batch_size < 1:
        raise UserError(f"--batch-size must be >= 1, got {args.batch_size}")
    if args.resume and args.overwrite:
        raise UserError("--resume continues a store, --overwrite replaces it: give one of them")
    if args.retry_failed and (args.resume or args.overwrite):
        raise UserError("--retry-failed continues a store (its pending cases too): give it without "
                        + ("--resume" if args.resume else "--overwrite"))
    try:
        study = load_study(_existing(args.study), args.set)
    except StudyFileError as e:
        raise UserError(str(e)) from None
    store = Path(args.output) if args.output else Path(args.study).with_suffix(".zarr")
    if store.suffix.lower() != ".zarr":
        raise UserError(f"{store}: a study store's name ends in .zarr")
    if store.exists() and not (args.resume or args.retry_failed or args.overwrite or args.dry_run):
        raise UserError(f"{store}: exists; use --resume to complete it or --overwrite to replace it")
    if args.dry_run:
        _print(study.describe())
        _print(f"store: {store} (not written: --dry-run)")
        return 0
    if not args.quiet:
        print(study.describe().splitlines()[0], file=sys.stderr)
    progress = ps.SweepProgress(enabled=not args.quiet)
    try:
        report = ps.sweep(study, store, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                          retry_failed=args.retry_failed, overwrite=args.overwrite, batch_size=args.batch_size,
                          progress=progress)
    except ps.StoreError as e:
        progress.clear()
        raise UserError(str(e)) from None
    except KeyboardInterrupt:
        progress.clear()
        _print(f"gebeam sweep: interrupted; the cases done are in {store} (gebeam sweep {args.study} --resume "
              "runs the rest)", file=sys.stderr)
        return 130
    progress.clear()
    if not args.quiet:
        _print(report.summary())
    return 0


def _check_ext(path: Path, allowed):
    if path.suffix.lower() not in allowed:
        raise UserError(f"{path}: unsupported file type {path.suffix or '(none)'!r}; use "
                        + ", ".join(allowed))


def cmd_snapshots(args) -> int:
    if not (math.isfinite(args.every) and args.every > 0):
        raise UserError(f"--every must be a positive time, got {args.every:g}")
    out = Path(args.output) if args.output else _default_out(args.results, "_snapshots.png")
    _check_ext(out, (".png", ".svg", ".pdf"))
    _writable(out, args.overwrite)
    result = _load_results(args.results)
    plot = _need("gebeam.plot", "plot")
    plot.plot_snapshots(result, args.every, out)
    _print(out)
    return 0


def cmd_animate(args) -> int:
    if args.mode is not None:
        out = Path(args.output) if args.output else _default_out(args.results, f"_mode{args.mode}.gif")
        _check_ext(out, (".gif",))
        _writable(out, args.overwrite)
        if not _is_modes(args.results):
            raise UserError(f"{args.results}: --mode needs a modal results file (analysis.kind = \"modal\")")
        res, result = _mode_of(args.results, args.mode)
        plot = _need("gebeam.plot", "plot")
        plot.animate(result, out, fps=12, title=f"mode {args.mode}: {res.frequency_hz[args.mode - 1]:.5g} Hz")
        print(out)
        return 0
    out = Path(args.output) if args.output else _default_out(args.results, ".gif")
    _check_ext(out, (".gif", ".mp4"))
    _writable(out, args.overwrite)
    if _is_modes(args.results):
        raise UserError(f"{args.results}: a modal results file: choose a mode with --mode K")
    result = _load_results(args.results)
    plot = _need("gebeam.plot", "plot")
    plot.animate(result, out)
    _print(out)
    return 0


def cmd_view(args) -> int:
    out = Path(args.output) if args.output else _default_out(args.results, ".html")
    _check_ext(out, (".html", ".htm"))
    _writable(out, args.overwrite)
    for opt, value in (("--frames", args.frames), ("--nodes", args.nodes)):
        if value is not None and value < 2:
            raise UserError(f"{opt} must be at least 2, got {value}")
    result = _load_results(args.results)
    if args.node is not None:
        _check_node(result, args.node)
    view = _need("gebeam.view", "view")
    if args.color not in view.COLOR_QUANTITIES:
        close = difflib.get_close_matches(args.color, list(view.COLOR_QUANTITIES), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else f"; choose from {', '.join(view.COLOR_QUANTITIES)}"
        raise UserError(f"unknown colour quantity {args.color!r}{hint}")
    kw = {k: v for k, v in (("max_frames", args.frames), ("max_nodes", args.nodes)) if v is not None}
    try:
        page = view.write_view(result, out, node=args.node, color=args.color, title=Path(args.results).name, **kw)
    except ValueError as e:  # e.g. a section quantity of a run without section results
        raise UserError(f"{args.results}: {e}") from None
    _print(page)
    if args.open:
        import webbrowser

        webbrowser.open(page.resolve().as_uri())
    return 0


def cmd_export(args) -> int:
    result_path = args.results
    if args.vtk:
        if args.node or args.output:
            raise UserError("--node and -o go with --csv; --vtk takes a directory")
        d = Path(args.vtk)
        if d.exists() and not d.is_dir():
            raise UserError(f"{d}: exists and is not a directory")
        vtk = _need("gebeam.io.vtk")
        try:
            if _is_modes(result_path):  # one period of each mode asked for (default: all), a series each
                res = _load_modes(result_path)
                if not hasattr(res, "animation"):
                    raise UserError(f"{result_path}: a sweep has no single set of modes to export; use --csv")
                ks = [args.mode] if args.mode is not None else range(1, res.n_modes + 1)
                written = [vtk.export_vtk(_mode_of(result_path, k)[1], d, name=f"mode{k}", overwrite=args.overwrite,
                                          format=args.format) for k in ks]
            else:
                result = _load_results(result_path)
                written = vtk.export_vtk(result, d, name=Path(result_path).stem, overwrite=args.overwrite,
                                         format=args.format, progress=True)
        except FileExistsError as e:
            raise UserError(str(e).replace("use overwrite", "use --overwrite")) from None
        except ValueError as e:
            raise UserError(str(e)) from None
    elif _is_modes(result_path):  # a sweep's (or the modes') frequencies as CSV
        out = Path(args.output) if args.output else _default_out(result_path, ".csv")
        _writable(out, args.overwrite)
        res = _load_modes(result_path)
        res.to_csv(out)
        written = out
    else:
        if args.format != "xdmf":
            raise UserError("--format goes with --vtk")
        if not args.node:
            raise UserError("--csv needs --node NAME")
        out = Path(args.output) if args.output else _default_out(result_path, f"_{args.node}.csv")
        _writable(out, args.overwrite)
        result = _load_results(result_path)
        _check_node(result, args.node)
        csv = _need("gebeam.io.csv")
        written = csv.export_csv(result, args.node, out, overwrite=args.overwrite) or out
    for p in written if isinstance(written, (list, tuple)) else [written]:
        _print(p)
    return 0


def _examples():
    ex = _need("gebeam.examples")
    return ex


def _example(name):
    ex = _examples()
    if name not in ex.EXAMPLES:
        close = difflib.get_close_matches(name, list(ex.EXAMPLES) + list(ex.STUDIES), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else "; see 'gebeam examples'"
        raise UserError(f"unknown example {name!r}{hint}")
    return ex, ex.EXAMPLES[name]


def _model_source(example):
    src = example.model_file
    p = Path(str(src))
    if p.is_absolute() and p.exists():
        return p
    from importlib import resources

    cand = resources.files("gebeam.examples") / str(src)
    if cand.is_file():
        return cand
    if p.exists():
        return p
    raise UserError(f"example model file {src} is missing from the installation")


def cmd_examples(args) -> int:
    ex = _examples()
    width = max((len(n) for n in ex.EXAMPLES), default=0)
    width = max([width] + [len(n) for n in ex.STUDIES])
    for name, e in ex.EXAMPLES.items():
        desc = " ".join(str(e.description).split())
        _print(f"{name:<{width}}  {desc}")
    for name, (desc, _) in ex.STUDIES.items():
        _print(f"{name:<{width}}  {desc}")
    return 0


def cmd_schema(args) -> int:
    from gebeam.io import model_file

    text = model_file.format_doc() if args.markdown else model_file.dumps_json_schema()
    if not args.output:
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    if out.is_dir():
        raise UserError(f"{out}: is a directory")
    if out.exists() and not args.overwrite:
        raise UserError(f"{out}: exists; use --overwrite to replace it")
    if not out.parent.is_dir():
        raise UserError(f"{out.parent}: no such directory")
    out.write_text(text, encoding="utf-8")
    _print(out)
    return 0


def _copy_models(example, directory: Path, overwrite: bool, skip_existing=False) -> list[Path]:
    files = list(getattr(example, "model_files", None) or [example.model_file])
    sources = [_model_source(type("E", (), {"model_file": f})) for f in files]
    dests = [directory / Path(str(src.name)).name for src in sources]
    if not skip_existing:
        for d in dests:
            _writable(d, overwrite)
    out = []
    for src, dest in zip(sources, dests):
        if skip_existing and dest.exists():
            continue
        with src.open("rb") as f_in, open(dest, "wb") as f_out:
            shutil.copyfileobj(f_in, f_out)
        out.append(dest)
    return out


def _study_example(args, ex) -> int:
    """``gebeam example STUDY``: copy the study file; with --run, sweep it there and plot its store."""
    directory = Path(args.directory)
    if directory.exists() and not directory.is_dir():
        raise UserError(f"{directory}: exists and is not a directory")
    directory.mkdir(parents=True, exist_ok=True)
    src = ex.STUDIES[args.name][1]
    dest = directory / src.name
    store, figure = dest.with_suffix(".zarr"), dest.with_suffix(".png")
    if not args.run:
        _writable(dest, args.overwrite)
        shutil.copyfile(src, dest)
        _print(dest)
        return 0
    for p in (store, figure):
        if p.exists():
            raise UserError(f"{p}: exists (results are never overwritten); use another -o folder")
    if not dest.exists():
        shutil.copyfile(src, dest)
    ps = _need("gebeam.parameter_sweep", "sweep")
    _need("gebeam.plot", "plot")
    from gebeam.sweep_plot import plot_study

    progress = ps.SweepProgress(enabled=not args.quiet)
    report = ps.sweep(dest, store, extra_set=list(args.set or []), progress=progress)
    progress.clear()
    if not args.quiet:
        _print(report.summary())
    with report.dataset as ds:
        plot_study(ds.load(), figure)
    for p in (dest, store, figure):
        _print(p)
    return 0


def cmd_example(args) -> int:
    if args.name in _examples().STUDIES:
        return _study_example(args, _examples())
    ex, e = _example(args.name)
    directory = Path(args.directory)
    if directory.exists() and not directory.is_dir():
        raise UserError(f"{directory}: exists and is not a directory")
    directory.mkdir(parents=True, exist_ok=True)
    if not args.run:
        if args.set:
            raise UserError("--set goes with --run (edit the copied model file otherwise)")
        for p in _copy_models(e, directory, args.overwrite):
            _print(p)
        return 0
    from gebeam.io.errors import ModelFileError
    from gebeam.resources import ResourceError
    from gebeam.solver import ConvergenceError, SingularModelError

    progress = RunProgress(None, None, enabled=not args.quiet)
    several = len(e.cases) > 1

    def report(label, result, seconds):  # the summary of `gebeam run`, case by case
        progress.clear()
        if not args.quiet:
            _print((f"{label}: " if several else "") + summary(result, seconds), flush=True)

    try:
        written = ex.run_example(args.name, directory, overrides=list(args.set or []), progress=progress,
                                 on_case=report)
    except ConvergenceError as err:
        progress.clear()
        print(f"gebeam: example {args.name} failed: {err}", file=sys.stderr)
        return 1
    except FileExistsError as err:
        progress.clear()
        raise UserError(f"{err}; use another -o folder") from None
    except (SingularModelError, ResourceError) as err:
        progress.clear()
        raise UserError(str(err)) from None
    except OSError as err:  # gebeam.io.hdf5.ResultsWriteError: a full disk, an I/O error
        progress.clear()
        print(f"gebeam example: error: {err}", file=sys.stderr)
        return 1
    except ModelFileError:
        progress.clear()
        raise
    progress.clear()
    written = _copy_models(e, directory, False, skip_existing=True) + list(written)
    if not args.quiet:
        _print("files written:")
    for p in written:
        _print(p)
    return 0


# ----------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from gebeam import __version__

    p = _Parser(prog="gebeam", description=(
        "Nonlinear dynamics of very flexible beams (Simo's geometrically exact rod). Run a TOML model file, "
        "plot, animate, view (in the browser) and export (ParaView, CSV) its results, or start from a "
        "built-in example. The model format is described in docs/model-format.md."),
        epilog="Exit status: 0 success; 1 the analysis failed (the steps computed so far are kept); 2 bad "
               "input (model file, option, path, existing results without --overwrite).")
    p.add_argument("--version", action="version", version=f"gebeam {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", title="commands")

    r = sub.add_parser("run", help="run the analysis of a model file", description=(
        "Validate MODEL.toml, run its analysis and write the results (HDF5) next to it (MODEL.h5) or to -o. "
        "A progress bar (simulated time, step, Newton iterations; tqdm, the 'progress' extra) is shown on "
        "stderr when it is a terminal and the run takes more than a second; a summary (steps, Newton "
        "iterations, wall time, energy balance, momentum) is printed at the end."),
        epilog="Examples: gebeam run beam.toml --set analysis.dt=0.005 --set beams[0].n_elements=20; "
               "gebeam run --resume beam.h5 --t-end 20.  Exit status 0 success, 1 the analysis failed, 2 bad "
               "input.")
    r.add_argument("model", nargs="?", metavar="MODEL.toml", help="the model file")
    r.add_argument("-o", "--output", metavar="RESULTS.h5",
                   help="results file (default: MODEL.h5 next to the model)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="override a key of the model file before validation, e.g. analysis.dt=0.005 or "
                        "beams[0].n_elements=20 (value in TOML syntax; repeatable)")
    r.add_argument("--overwrite", action="store_true", help="replace an existing results file")
    r.add_argument("--resume", metavar="RESULTS.h5",
                   help="continue the run stored in RESULTS.h5 (to --t-end)")
    r.add_argument("--t-end", type=float, metavar="T", help="end time (same as --set analysis.t_end=T)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary")
    r.set_defaults(func=cmd_run)

    pl = sub.add_parser("plot", help="time histories, equilibrium paths, buckling modes, a study's outputs",
                        description=(
        "Plot time histories of quantities at a node set (PNG, or SVG/PDF by the extension of -o); "
        "for a path result (analysis kind 'path') the load factor against the quantities, limit "
        "points and bifurcations marked; for a buckling result the modes (--node and --quantity "
        "not needed), also with --modes for the critical modes of a path; for a modal results file "
        "(analysis kind 'modal') its mode shapes, or the Campbell diagram or load sweep of a sweep. Given a "
        "study store (STUDY.zarr, from gebeam sweep): its outputs against one grid parameter (lines), two "
        "(heat maps), or a scatter matrix of parameters and outputs for sampled designs."))
    pl.add_argument("results", metavar="RESULTS.h5|STUDY.zarr")
    pl.add_argument("--node", metavar="NAME", help="node set, e.g. beam.end (results files)")
    pl.add_argument("--modes", action="store_true", help="draw the buckling or critical modes")
    pl.add_argument("--quantity", metavar="Q1,Q2",
                    help="comma-separated: x y z ux uy uz vx vy vz ax ay az wx wy wz rx ry rz angle_z; for a study "
                         "store, its outputs (default: all)")
    pl.add_argument("-o", "--output", metavar="FIG",
                    help="figure file (default: RESULTS_NODE.png, or STUDY.png for a study store)")
    pl.add_argument("--overwrite", action="store_true", help="replace an existing figure")
    pl.set_defaults(func=cmd_plot)

    sn = sub.add_parser("snapshots", help="deformed shapes overlaid", description=(
        "Draw the deformed shapes every EVERY time units, overlaid in one figure."))
    sn.add_argument("results", metavar="RESULTS.h5")
    sn.add_argument("--every", type=float, default=0.5, metavar="DT",
                    help="time between shapes (default 0.5)")
    sn.add_argument("-o", "--output", metavar="FIG", help="figure file (default: RESULTS_snapshots.png)")
    sn.add_argument("--overwrite", action="store_true", help="replace an existing figure")
    sn.set_defaults(func=cmd_snapshots)

    an = sub.add_parser("animate", help="animation of the motion", description=(
        "Write an animation (GIF): a 2D view for plane problems, 3D with section triads for spatial ones, at "
        "one scale on every axis. Frames are close enough that no section turns more than 0.4 rad between "
        "two (where the stored steps allow); a beam that flies further than twice its size is followed, "
        "drawn about its centre."))
    an.add_argument("results", metavar="RESULTS.h5")
    an.add_argument("-o", "--output", metavar="ANIM.gif", help="animation file (default: RESULTS.gif)")
    an.add_argument("--mode", type=int, metavar="K", help="a modal results file: animate mode K (from 1)")
    an.add_argument("--overwrite", action="store_true", help="replace an existing file")
    an.set_defaults(func=cmd_animate)

    vw = sub.add_parser("view", help="interactive 3D viewer in the browser (one HTML file)", description=(
        "Write one self-contained HTML file (works offline: plotly's JavaScript is inside) showing the "
        "motion in 3D with the section triads, a time slider, play/pause, playback speed, the beam coloured "
        "by a chosen quantity and a node's history of it beside. Big results are subsampled (at most "
        "--frames stored steps and --nodes nodes; the page says so)."),
        epilog="Colour quantities: speed, angular_speed, displacement; with section results N1 N2 N3 (forces), "
               "M1 M2 M3 (moments), Gamma1 Gamma2 Gamma3 (strains), K1 K2 K3 (curvatures, twist).")
    vw.add_argument("results", metavar="RESULTS.h5")
    vw.add_argument("-o", "--output", metavar="FILE.html", help="page to write (default: RESULTS.html)")
    vw.add_argument("--open", action="store_true", help="open it in the web browser")
    vw.add_argument("--node", metavar="NAME", help="node set whose history is shown first")
    vw.add_argument("--color", default="speed", metavar="Q", help="colour quantity shown first (default speed)")
    vw.add_argument("--frames", type=int, metavar="N", help="at most N stored steps in the page (default 200)")
    vw.add_argument("--nodes", type=int, metavar="N", help="at most N nodes drawn (default 400)")
    vw.add_argument("--overwrite", action="store_true", help="replace an existing page")
    vw.set_defaults(func=cmd_view)

    ex = sub.add_parser("export", help="export results to VTK or CSV", description=(
        "Export results: --vtk DIR writes a time series for ParaView into DIR, named after RESULTS: "
        "by default (--format xdmf) RESULTS.xmf, which reads the arrays straight from RESULTS.h5 (nothing "
        "is copied; keep RESULTS.h5 where it is) and a small RESULTS.xdmf.h5 with the cells and section "
        "triads; open it with ParaView's XDMF Reader. --format vtu writes RESULTS.pvd and one binary, "
        "zlib-compressed .vtu per stored step (self-contained, slower); --format ascii the same in ASCII. "
        "--csv --node NAME writes the node's time histories as CSV."))
    ex.add_argument("results", metavar="RESULTS.h5")
    g = ex.add_mutually_exclusive_group(required=True)
    g.add_argument("--vtk", metavar="DIR", help="directory for the VTK files")
    g.add_argument("--csv", action="store_true", help="CSV of a node set's histories")
    ex.add_argument("--format", choices=("xdmf", "vtu", "ascii"), default="xdmf",
                    help="with --vtk: xdmf (default: points into RESULTS.h5), vtu (binary, compressed .pvd "
                         "series) or ascii (.pvd series in ASCII)")
    ex.add_argument("--node", metavar="NAME", help="node set for --csv")
    ex.add_argument("--mode", type=int, metavar="K", help="a modal results file: export mode K only (--vtk)")
    ex.add_argument("-o", "--output", metavar="FILE.csv", help="CSV file (default: RESULTS_NODE.csv)")
    ex.add_argument("--overwrite", action="store_true", help="replace existing files")
    ex.set_defaults(func=cmd_export)

    sw = sub.add_parser("sweep", help="parameter study: many runs of a model, on Dask", description=(
        "Run every case of a study file (a base model, parameters on key paths that --set accepts, a design: "
        "grid, zip, random, latin_hypercube or sobol; outputs per case; docs/sweeps.md) and write the outputs "
        "into one zarr store (STUDY.zarr next to the study file, or -o) as cases complete. By default on a "
        "LocalCluster of worker processes, one per core; --scheduler (or DASK_SCHEDULER_ADDRESS) uses an "
        "existing Dask cluster; --workers 0 runs serially in this process with the same results. A case that "
        "fails is stored with NaN outputs, its status and message, and the sweep goes on. Needs the sweep "
        "extra: pip install 'gebeam[sweep]'."),
        epilog="Examples: gebeam sweep study.toml; gebeam sweep study.toml --resume; gebeam sweep study.toml "
               "--scheduler tcp://host:8786; gebeam plot study.zarr.  Exit status 0 done (failed cases are "
               "in the store), 2 bad input (nothing written).")
    sw.add_argument("study", metavar="STUDY.toml", help="the study file")
    sw.add_argument("-o", "--output", metavar="STUDY.zarr", help="the store (default: STUDY.zarr next to the file)")
    sw.add_argument("--workers", type=int, metavar="N",
                    help="worker processes of the local cluster (default: one per core; 0: serially here)")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="an existing Dask scheduler, e.g. tcp://10.0.0.1:8786 (default: $DASK_SCHEDULER_ADDRESS)")
    sw.add_argument("--resume", action="store_true", help="complete an existing store: run its pending cases")
    sw.add_argument("--retry-failed", action="store_true",
                    help="complete an existing store and run its failed and rejected cases again, with this "
                         "command's --set values (e.g. --set analysis.dt=0.05; recorded in the store)")
    sw.add_argument("--overwrite", action="store_true", help="replace an existing store")
    sw.add_argument("--batch-size", type=int, metavar="N",
                    help="cases per task (default: adaptive, tasks of about a quarter of a second)")
    sw.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                    help="override a key of the base model for every case (after the study's set)")
    sw.add_argument("--dry-run", action="store_true", help="validate the study and describe it; run nothing")
    sw.add_argument("-q", "--quiet", action="store_true", help="no progress line and no summary")
    sw.set_defaults(func=cmd_sweep)

    ls = sub.add_parser("examples", help="list the built-in examples", description="List the built-in "
                        "examples, one line each.")
    ls.set_defaults(func=cmd_examples)

    e1 = sub.add_parser("example", help="copy (or run) a built-in example", description=(
        "Copy the model file of a built-in example into DIR (default: the current folder; created if "
        "missing); with --run, run it there, print the run summary of each case (as 'gebeam run' does) and "
        "write its results, figures and animation."),
        epilog="Example: gebeam example p4_flying_beam --run -o p4   (everything into the folder p4/)")
    e1.add_argument("name", metavar="NAME", help="example name (see 'gebeam examples')")
    e1.add_argument("--run", action="store_true", help="run it and write its figures and animation")
    e1.add_argument("-o", "--output", "-C", dest="directory", default=".", metavar="DIR",
                    help="folder for the files, created if missing (default: the current folder)")
    e1.add_argument("--overwrite", action="store_true", help="replace an existing model file (without --run)")
    e1.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                    help="with --run: override a key of the example's model files, e.g. analysis.t_end=1")
    e1.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary: the files only")
    e1.set_defaults(func=cmd_example)

    sc = sub.add_parser("schema", help="the model file format as a JSON Schema (for editors) or as markdown",
                        description=(
        "Write the model file format as a JSON Schema (draft 2020-12) to stdout or -o FILE, for editors that "
        "check and complete TOML files against it (VS Code's Even Better TOML, Taplo): put '#:schema "
        "./gebeam-model.schema.json' on the first line of a model file, or see docs/model-format.md, "
        "'Editors'. With --markdown, write the format's documentation instead (docs/model-format.md)."),
        epilog="Example: gebeam schema -o gebeam-model.schema.json")
    sc.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    sc.add_argument("--markdown", action="store_true", help="the documentation (markdown) instead of the schema")
    sc.add_argument("--overwrite", action="store_true", help="replace an existing FILE")
    sc.set_defaults(func=cmd_schema)

    co = sub.add_parser("compile", help="make the kernels ready: built ahead of time, or in numba's cache",
                        description=(
        "Without options: build gebeam's kernels ahead of time for this CPU into the installed package "
        "(what the installation does; needed again after the kernels' sources changed in an editable "
        "install), unless the build in place is in use; if it cannot be built (no C compiler), fill "
        "numba's cache instead. With --jit, or with GEBEAM_JIT=1 set: compile every kernel into numba's "
        "cache (NUMBA_CACHE_DIR, or __pycache__ next to gebeam's sources) by running two small models "
        "through every compiled path, "
        "for runs with GEBEAM_JIT=1, so that they and jobs started in parallel load the kernels instead "
        "of each compiling them (8 to 9 s for a Newmark run)."))
    co.add_argument("--jit", action="store_true", help="fill numba's cache (for GEBEAM_JIT=1 runs)")
    co.set_defaults(func=cmd_compile)
    return p


def cmd_compile(args):
    from gebeam import aot, compiled
    from gebeam.precompile import compile_kernels

    if not (args.jit or os.environ.get("GEBEAM_JIT")):  # JIT runs want numba's cache filled
        _print(f"gebeam's ahead-of-time kernels: {compiled.AOT_STATUS}")
        if compiled.AOT is not None:
            return 0
        _print("building them for this CPU (about 35 s) ...", flush=True)
        try:
            aot.build(aot.PACKAGE_DIR)
        except Exception as e:  # no C compiler, no setuptools, a read-only installation, ...
            _print(f"the build failed ({type(e).__name__}: {e}); filling numba's cache instead", flush=True)
        else:
            _print(f"built into {aot.PACKAGE_DIR}: in use from the next run on")
            return 0
    if compiled.AOT is not None:  # this process runs the ahead-of-time build: JIT runs are another's
        import subprocess

        code = "from gebeam.precompile import compile_kernels; print(compile_kernels())"
        env = {**os.environ, "GEBEAM_JIT": "1"}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        if out.returncode != 0:
            lines = out.stderr.strip().splitlines()
            print(f"gebeam compile: error: filling numba's cache failed: {lines[-1] if lines else out.returncode}",
                  file=sys.stderr)
            return 1
        seconds = float(out.stdout.split()[-1])
    else:
        seconds = compile_kernels()
    _print(f"gebeam's kernels compiled into numba's cache (or loaded from it) in {seconds:.1f} s")
    return 0


def main(argv=None) -> int:
    """Entry point of the ``gebeam`` command; returns the exit status.  Output to a pipe whose
    reader has gone (``| head -1``) ends quietly, with the command's own status."""
    try:
        status = _main(argv)
        sys.stdout.flush()
    except BrokenPipeError:  # --help or --version into a closed pipe, or the last flush
        _stdout_gone()
        return 0
    return status


def _main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version and usage errors
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from gebeam.io.errors import ModelFileError

    try:
        return int(args.func(args) or 0)
    except (UserError, ModelFileError) as e:
        msg = " ".join(str(e).split("\n"))
        print(f"gebeam {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout closed by its reader (a pipe to head): nothing more to say
        _stdout_gone()
        return 0
    except (FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError, PermissionError) as e:
        print(f"gebeam {args.command}: error: {e}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as e:  # an optional dependency: say which extra brings it
        extra = EXTRAS.get((e.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"gebeam {args.command}: error: this command needs the package {e.name}: "
              f"pip install 'gebeam[{extra}]'", file=sys.stderr)
        return 2


# the optional dependencies and the extras (pyproject.toml) that install them
EXTRAS = {"pydantic": "files", "pydantic_core": "files", "annotated_types": "files", "h5py": "io",
          "matplotlib": "plot", "PIL": "plot", "xarray": "xarray", "tqdm": "progress", "plotly": "view"}


if __name__ == "__main__":
    sys.exit(main())
