"""The kernels compiled ahead of time (``gebeam.aot``) are the JIT's: on the arguments of real runs
every entry point returns and writes what numba's JIT of the same function does, a whole run gives
the same motion, and a build that does not match the sources or the CPU is not used."""

from __future__ import annotations

import copy
import importlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import gebeam as gb
from gebeam import aot, compiled
from gebeam.integrators import INTEGRATORS
from gebeam.system import System

SEC = gb.Section(EA=1e4, GA1=5e3, GA2=5e3, EI1=10.0, EI2=12.0, GJ=8.0, rhoA=1.0, rhoI=(0.01, 0.012, 0.02))
NAMESPACES = {module: getattr(compiled, module) for module in aot.SIGNATURES}

needs_build = pytest.mark.skipif(compiled.AOT is None, reason=f"ahead-of-time kernels {compiled.AOT_STATUS}")


def test_build_is_in_use():
    """An installation builds the kernels ahead of time (unless told not to): a first run does not
    compile them.  After an edit of the kernels in an editable install: ``gebeam compile``."""
    if os.environ.get("GEBEAM_NO_AOT") or os.environ.get("GEBEAM_JIT"):
        pytest.skip("the ahead-of-time build is switched off")
    assert compiled.AOT is not None, compiled.AOT_STATUS


def _model():
    """A frame through every compiled path: a quadratic arm and a cubic tip (condensed when
    ``System.CONDENSE_MIN_ELEMENTS`` allows), a linear mast, dead and follower loads, damping."""
    arm = gb.Line("arm", (0, 0, 0), (1, 0, 0), n_elements=3, order=2, section=SEC)
    tip = gb.Line("tip", (1, 0, 0), (1.4, 0, 0), n_elements=2, order=3, section=SEC)
    mast = gb.Line("mast", (1, 0, 0), (1, 0.5, 0), n_elements=2, order=1, section=SEC)
    return gb.Model(beams=[arm, tip, mast], supports=[gb.Clamped("arm.start")],
                    loads=[gb.PointLoad("mast.end", force=(0, 0, 3.0), moment=(0.2, 0, 0), follower=True),
                           gb.PointLoad("tip.end", force=(0, 2.0, 0.5))],
                    damping=[gb.Damping(mu=0.1, kind="linear"), gb.Damping(mu=0.1, kind="angular")])


def _one_group():
    """A beam of one element order (the compiled step loop's models, gebeam.fast_march)."""
    arm = gb.Line("arm", (0, 0, 0), (1, 0, 0), n_elements=3, order=2, section=SEC)
    return gb.Model(beams=[arm], supports=[gb.Clamped("arm.start")],
                    loads=[gb.PointLoad("arm.end", force=(0, 0, 3.0), moment=(0.2, 0, 0), follower=True),
                           gb.PointLoad("arm.end", force=(0, 2.0, 0.5))],
                    damping=[gb.Damping(mu=0.1, kind="linear"), gb.Damping(mu=0.1, kind="angular")])


def _runs(model):
    """The static solution and a short run of each integrator; Newmark and generalised-alpha also
    through the compiled step loop (a model of one element group)."""
    out = [gb.solve_static(model, n_steps=2)]
    for integrator in INTEGRATORS.values():
        out.append(gb.solve_dynamic(model, t_end=0.1, dt=0.02, integrator=integrator()))
    for name in ("newmark", "generalized_alpha"):
        run = gb.solve_dynamic(_one_group(), t_end=0.1, dt=0.02, integrator=INTEGRATORS[name]())
        assert run.info["compiled_steps"] == 5
        out.append(run)
    # a plane model (uz rx ry fixed at every node): the band solve over the free DOFs
    # (blockband.solve_compact), on the Python path and in the compiled loop
    plane = replace(_one_group(), supports=[gb.Clamped("arm.start"), gb.Support("all", ["uz", "rx", "ry"])],
                    loads=[gb.PointLoad("arm.end", force=(0, 2.0, 0), moment=(0, 0, 0.2), follower=True)])
    out.append(gb.solve_static(plane, n_steps=2))
    out.append(gb.solve_dynamic(plane, t_end=0.1, dt=0.02))
    # strain-rate damping (gebeam.kernels_damping) in a rotating frame (gebeam.kernels_frame)
    from gebeam.rotating import Rotation
    from gebeam.rotating import solve_dynamic as solve_rotating

    damped = replace(model, damping=[gb.Damping(mu=1e-3, kind="stiffness")])
    out.append(solve_rotating(damped, Rotation(speed=1.0), t_end=0.04, dt=0.02))
    # the operators apart and a factorisation kept for two right-hand sides (gebeam.linalg)
    system = System(model.discretize())
    K, M = system.stiffness(out[0].final_state), system.mass(out[0].final_state)
    KM = K + M
    KM.factor().solve(np.ones((system.ndof, 2)))
    # the Cholesky factor of a kept block LU (Factorization.cholesky: the unstressed stiffness is
    # symmetric positive definite) and the band's symmetric part in place (buckling's Arnoldi path)
    assert system.stiffness(system.initial_state(), loads=False).factor().cholesky() is not None
    KM.symmetrize()
    K.is_symmetric()  # the band's symmetry test, and the CSR that the eigensolvers' products use
    M @ np.ones(system.ndof)
    # buckling under an axial dead load: the symmetric standard form (the Cholesky factor's
    # kernels, gebeam.buckling eq. 4)
    axial = replace(model, loads=[gb.PointLoad("tip.end", force=(-1.0, 0, 0))], damping=[])
    res = gb.solve_buckling(axial, n_modes=2)
    assert res.info["eigensolver"] == "Lanczos (standard form)"
    out.append(res)
    return out


def _same(a, b, what):
    """Equal to round-off.  Both are the same source compiled by LLVM for this CPU (here they are
    bitwise equal); the build environment's LLVM may differ from the one numba runs with, which can
    change instruction choices such as fused multiply-adds: round-off of the sums of at most a few
    hundred products a kernel forms, so 1e-12 of each result's magnitude."""
    if isinstance(a, np.ndarray):
        assert a.shape == b.shape and a.dtype == b.dtype, what
        if np.array_equal(a, b, equal_nan=True):
            return
        # work arrays the solver allocates with np.empty can hold NaN or infinite garbage where the
        # kernel never writes: it must be the same garbage in both, and the rest equal to round-off
        finite = np.isfinite(b)
        assert np.array_equal(np.isfinite(a), finite) and np.array_equal(a[~finite], b[~finite], equal_nan=True), what
        scale = max(np.abs(b[finite]).max(initial=0.0), 1e-300)
        assert np.allclose(a[finite], b[finite], rtol=1e-12, atol=1e-12 * scale), what
    elif isinstance(a, tuple):
        assert len(a) == len(b), what
        for k, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{what}[{k}]")
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-300), what
    else:
        assert a == b, what


@needs_build
def test_every_entry_point_equals_the_jit(monkeypatch):
    """Record the arguments of each kernel's first calls in real runs (every kernel of
    ``gebeam.aot.SIGNATURES`` is called), then call the ahead-of-time entry point and the JIT on
    copies of them: same return values, same arrays written."""
    calls = {}
    for module, namespace in NAMESPACES.items():
        for name in aot.SIGNATURES[module]:
            function = getattr(namespace, name)

            def record(*args, _f=function, _key=(module, name)):
                if len(calls.setdefault(_key, [])) < 3:
                    calls[_key].append(copy.deepcopy(args))
                return _f(*args)

            monkeypatch.setattr(namespace, name, record)
    monkeypatch.setattr(System, "CONDENSE_MIN_ELEMENTS", 1)  # condensed (quadratic and cubic) ...
    _runs(_model())
    monkeypatch.setattr(System, "CONDENSE_MIN_ELEMENTS", 10**9)  # ... and not
    _runs(_model())
    assert set(calls) == {(m, n) for m, kernels in aot.SIGNATURES.items() for n in kernels}
    for (module, name), recorded in calls.items():
        ahead = getattr(compiled.AOT, aot.export_name(module, name))
        jit = getattr(importlib.import_module(f"gebeam.{module}"), name)
        for args in recorded:
            a, b = copy.deepcopy(args), copy.deepcopy(args)
            _same(ahead(*a), jit(*b), f"{module}.{name}: returned")
            for k, (x, y) in enumerate(zip(a, b)):
                _same(x, y, f"{module}.{name}: argument {k} after the call")


@needs_build
def test_a_run_is_the_same_with_either_build(monkeypatch):
    """The whole motion of each integrator, ahead-of-time kernels against the JIT's."""
    ahead = _runs(_model())
    for module, namespace in NAMESPACES.items():
        for name in aot.SIGNATURES[module]:
            monkeypatch.setattr(namespace, name, getattr(importlib.import_module(f"gebeam.{module}"), name))
    jit = _runs(_model())
    for a, b in zip(ahead, jit):
        for key in ("x", "q"):
            _same(a.data[key], b.data[key], key)


PACKAGE_DIR = aot.PACKAGE_DIR


def _copy_of_package(tmp_path):
    """The kernels' sources and a stamp of them, in a directory of their own."""
    for name in aot._SOURCES:
        shutil.copyfile(PACKAGE_DIR / name, tmp_path / name)
    (tmp_path / f"{aot.MODULE}.json").write_text(json.dumps(aot.stamp()))
    return tmp_path


def test_stale_or_foreign_build_is_not_used(tmp_path, monkeypatch):
    """The JIT runs instead of a build whose stamp does not match: sources edited since, another
    CPU, an unreadable stamp, no build at all (the reason the install's build failed, when it
    did), or GEBEAM_JIT set (the module is never imported in those cases)."""
    monkeypatch.setattr(aot, "PACKAGE_DIR", tmp_path)
    _copy_of_package(tmp_path)
    stamp = json.loads((tmp_path / f"{aot.MODULE}.json").read_text())

    with open(tmp_path / "kernels.py", "a") as f:
        f.write("\n# an edit\n")
    module, why = aot.load()
    assert module is None and why.startswith("stale")

    _copy_of_package(tmp_path)
    (tmp_path / f"{aot.MODULE}.json").write_text(json.dumps(dict(stamp, cpu="another-cpu")))
    module, why = aot.load()
    assert module is None and "another CPU" in why

    for garbled in ("{", "[]"):
        (tmp_path / f"{aot.MODULE}.json").write_text(garbled)
        module, why = aot.load()
        assert module is None and "unreadable" in why

    (tmp_path / f"{aot.MODULE}.json").unlink()
    module, why = aot.load()
    assert module is None and why.startswith("not built")
    (tmp_path / f"{aot.MODULE}.failed").write_text("RuntimeError: no C compiler\n")  # as the build hook leaves it
    module, why = aot.load()
    assert module is None and why == "not built: the build at install failed (RuntimeError: no C compiler)"

    _copy_of_package(tmp_path)
    monkeypatch.setenv("GEBEAM_JIT", "1")
    module, why = aot.load()
    assert module is None and "GEBEAM_JIT" in why


def test_calls_are_checked_against_the_signatures():
    """With GEBEAM_CHECK_KERNELS (set for the whole suite) a call with an array of another dtype,
    rank or layout is refused before it reaches an entry point that would misread it."""
    assert compiled.CHECK
    x, q, dx = np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)), np.zeros((3, 6))
    compiled.kernels.update_nodes(x, q, dx)
    for bad in (x.astype(np.float32), np.zeros(9), np.zeros((3, 6))[:, :3]):
        with pytest.raises(TypeError, match="update_nodes: argument 0"):
            compiled.kernels.update_nodes(bad, q, dx)
    with pytest.raises(AttributeError, match="not in gebeam.aot.SIGNATURES"):
        compiled.kernels.scatter_tangent  # noqa: B018 -- a compiled helper, not an entry point


@needs_build
def test_compile_command_reports_the_build_in_use():
    """``gebeam compile`` builds nothing when the build in place is valid, and says so."""
    done = subprocess.run([sys.executable, "-m", "gebeam", "compile"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "in use" in done.stdout and "building" not in done.stdout


def test_a_users_initial_state_is_converted_for_the_kernels():
    """An initial state of float32 and Fortran-ordered arrays (what a user might build) reaches the
    kernels as C-contiguous float64 (State.copy, which the solver makes first; the signature check
    refuses anything else, and an ahead-of-time entry point would misread it): the run is the one
    from the same values given in float64."""
    model = _model()
    odd = System(model.discretize()).initial_state()
    odd.x = np.asfortranarray(odd.x.astype(np.float32))
    odd.q = odd.q.astype(np.float32)
    odd.gauss = [(Q.astype(np.float32), np.asfortranarray(K)) for Q, K in odd.gauss]
    same = odd.copy()
    assert all(v.dtype == np.float64 and v.flags.c_contiguous for v in (same.x, same.q, *same.gauss[0]))
    plain = replace(odd, x=odd.x.astype(np.float64), q=odd.q.astype(np.float64),
                    gauss=[(np.ascontiguousarray(Q, dtype=np.float64), np.ascontiguousarray(K)) for Q, K in odd.gauss])
    a = gb.solve_dynamic(model, t_end=0.04, dt=0.02, initial_state=odd)
    b = gb.solve_dynamic(model, t_end=0.04, dt=0.02, initial_state=plain)
    assert np.array_equal(a.data["x"], b.data["x"]) and np.array_equal(a.data["q"], b.data["q"])
