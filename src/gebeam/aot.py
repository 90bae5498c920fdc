"""Ahead-of-time build of the compiled kernels, so that a first run does not wait for numba's JIT.

Numba compiles a kernel the first time it is called and caches the result (``cache=True``): a
first run on a machine spends 8 to 9 s compiling about 600 lines of kernels, every later one
loads them in a few tenths of a second.  To spare the first run too, installing gebeam builds the
kernels that Python calls (:data:`SIGNATURES`) ahead of time with ``numba.pycc``, from the same
source, for the CPU of the machine (the build hook ``hatch_build.py`` at the project's root runs
:func:`build`): an extension module ``gebeam._aot_kernels`` and a stamp next to it, the SHA-256
of the kernels' sources and signatures and the CPU it was built for.  :mod:`gebeam.compiled`
calls its entry points when :func:`load` accepts it (the stamp matches the sources and CPU
found at run time) and numba's JIT of the same functions otherwise: when the build was skipped
(``GEBEAM_NO_AOT=1`` at install) or failed (no C compiler: the install then warns and goes on),
after the sources changed (an editable install: run ``gebeam compile`` to build again), on
another CPU, or when ``GEBEAM_JIT=1`` is set.  Both are the same code, compiled by LLVM for the
same CPU; ``tests/test_aot.py`` checks that they give the same results (bitwise, where the build
environment's LLVM is the one numba runs with).

The entry points of a pycc module do not check their arguments' types, as numba's dispatcher
does: an array of another dtype, rank or memory layout than the signature's would be read as if
it had them.  Every array that reaches a kernel is made by :class:`~gebeam.system.System`, its
:class:`~gebeam.system.State` (``State.copy``, which the solvers apply to a user's initial state,
converts to C-contiguous float64) or the discretisation, with the types of :data:`SIGNATURES`;
with ``GEBEAM_CHECK_KERNELS=1`` (which the test suite sets) every call is checked against them,
whichever build runs.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["SIGNATURES", "MODULE", "build", "load", "stamp"]

MODULE = "_aot_kernels"  # gebeam._aot_kernels, with its stamp _aot_kernels.json
PACKAGE_DIR = Path(__file__).resolve().parent  # where the build is looked for
# the modules whose source the kernels are compiled from (kernels_em uses so3's helpers; the
# damping and frame kernels use kernels' quaternion and skew helpers)
_SOURCES = ("kernels.py", "kernels_em.py", "blockband.py", "so3.py", "kernels_step.py", "kernels_damping.py",
            "kernels_frame.py")

# the arguments of kernels_step.newmark_march, by role (see its docstring)
_F1, _F2, _F3, _F4, _I1, _I2 = "f8[::1]", "f8[:, ::1]", "f8[:, :, ::1]", "f8[:, :, :, ::1]", "i8[::1]", "i8[:, ::1]"
_MARCH_ARGS = ", ".join(
    [_I1, _F1, _F1, _F2, _F1, _F1, _I1]  # ip, fp, times, amp, mu_v, mu_w, store_slot
    + [_F2] * 6 + [_F3] * 2 + [_F2] * 2  # the state
    + [_I2, _F3, _F3, _F2, _F3, _F2, _F3, _F3, _F3, _F2, "b1[:, ::1]", "b1[:, :, ::1]", _F3, _F3, _F2, _I1]  # group
    + [_I1, _I1, "b1[::1]", "b1[:, ::1]", _I1, _F1, _F4, _F4, _I2, _F1, _F3]  # the system's arrays
    + [_I1, _F4, _F4, _I2, _F1]  # the compact solve's (System.compact_solve)
    + [_I1, _I1, _F1]  # the mass matrix (CSR)
    + [_I1, _I1, _I1, _F2, _I2, _F2, _F2]  # the loads
    + [_F2, _F2]  # forces at the start
    + [_F1] + [_F3] * 6 + [_F1] * 4 + [_F2] * 2 + [_F4] * 3 + [_F3, _I1, _F1])  # the recorder's arrays

# The kernels Python calls, per module, with the one signature each is called with (numba's
# syntax: f8[:, ::1] a C-contiguous 2-D float64 array).  Their arguments are documented in the
# kernels' docstrings.
SIGNATURES = {
    "kernels": {
        "beam_internal": "UniTuple(f8, 4)(f8[:, ::1], i8[:, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], "
                         "f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], i8[::1], b1[::1], "
                         "f8[::1], f8[:, :, :, ::1], i8, b1, f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1], f8, "
                         "f8[:, :, ::1], b1[:, ::1], b1[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1])",
        "update_gauss": "void(i8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1])",
        "update_nodes": "void(f8[:, ::1], f8[:, ::1], f8[:, ::1])",
        "newmark_kinematics": "void(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], "
                              "f8[:, ::1], f8[:, ::1], f8, f8, f8, f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], "
                              "f8[:, ::1], f8[:, :, ::1])",
        "mass_apply": "f8(i8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8, i8[::1], b1[::1], f8[::1], f8[:, :, :, ::1], "
                      "i8, b1, f8[:, :, ::1], f8[:, :, ::1])",
        "rot_inertia": "f8(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, :, ::1], f8, f8, f8, i8[::1], "
                       "b1[::1], f8[::1], f8[:, :, :, ::1], i8, b1, f8[:, :, ::1], b1)",
        "nodal_outputs": "UniTuple(f8, 4)(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], "
                         "f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1])",
        "follower_loads": "UniTuple(f8, 2)(i8[::1], f8[:, ::1], f8, f8[:, ::1], i8[::1], b1[::1], f8[::1], "
                          "f8[:, :, :, ::1], i8, b1)",
        "condense": "i8(i8[:, ::1], i8[::1], f8[:, :, :, ::1], i8, f8[:, :, ::1], f8[:, :, ::1], f8[::1], "
                    "f8[:, :, ::1], f8[:, ::1], f8[::1])",
        "expand": "void(i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, ::1], f8[::1])",
        "condense_columns": "void(i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1])",
        "expand_columns": "void(i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, ::1])",
        "condense_cholesky": "void(i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1])",
        "expand_cholesky": "void(i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1])",
    },
    "kernels_em": {
        "cayley_increments": "void(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1])",
        "em_internal": "UniTuple(f8, 3)(f8[:, ::1], f8[:, ::1], i8[:, ::1], f8[:, :, ::1], f8[:, :, ::1], "
                       "f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], "
                       "f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], i8[::1], b1[::1], f8[::1], "
                       "f8[:, :, :, ::1], i8, b1, f8[:, :, ::1], f8[:, :, ::1])",
        "em_rot_inertia": "f8(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], f8, f8, "
                          "f8, i8[::1], b1[::1], f8[::1], f8[:, :, :, ::1], i8, b1, f8[:, ::1])",
    },
    "blockband": {
        "solve": "f8(f8[:, :, :, ::1], i8, f8[::1], f8[:, :, :, ::1], i8[:, ::1], f8[::1])",
        "solve_compact": "f8(f8[:, :, :, ::1], i8, f8[::1], i8[::1], f8[:, :, :, ::1], f8[:, :, :, ::1], "
                         "i8[:, ::1], f8[::1], f8[::1])",
        "factor": "i8(f8[:, :, :, ::1], i8, f8[:, :, :, ::1], i8[:, ::1], f8[:, :, ::1])",
        "solve_factored": "void(f8[:, :, :, ::1], i8[:, ::1], i8, f8[:, :, ::1])",
        "backward_error": "f8(f8[:, :, :, ::1], i8, f8[:, :, ::1], f8[:, :, ::1])",
        "band_asymmetry": "UniTuple(f8, 2)(f8[:, :, :, ::1], i8)",
        "inverse_logdet": "UniTuple(f8, 2)(f8[:, :, ::1], f8[:, :, ::1])",
        "csr_arrays": "void(f8[:, :, :, ::1], i8, i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, :, ::1], i8[::1], "
                      "i8[::1], f8[::1])",
        "cholesky_blocks": "i8(f8[:, :, ::1], f8[:, :, ::1])",
        "band_cholesky": "i8(f8[:, :, ::1], f8[:, :, :, ::1], i8, f8[:, :, ::1], f8[:, :, :, ::1])",
        "cholesky_condense": "void(i8[:, ::1], i8[::1], f8[:, :, :, ::1], i8, f8[:, :, ::1], f8[:, :, ::1], "
                             "f8[:, :, ::1], f8[:, :, ::1])",
        "band_cholesky_factor": "i8(f8[:, :, :, ::1], i8, i8, f8[:, :, ::1], f8[:, :, :, ::1])",
        "standard_form_interior": "void(i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, :, ::1], i4[::1], i4[::1], f8[::1], "
                                  "f8[::1], f8[::1])",
        "symmetric_difference_entries": "Tuple((f8, f8, i8))(f8[:, :, :, ::1], f8[:, :, :, ::1], i8, i8[:, ::1], "
                                        "i8[::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], f8, "
                                        "i8[::1], i8[::1], i8[::1], f8[::1], i8)",
        "csr_fill": "void(i8[::1], i8[::1], f8[::1], i8, i8[::1], i8[::1], f8[::1])",
        "cholesky_forward": "void(f8[:, :, ::1], f8[:, :, :, ::1], i8, f8[:, :, ::1])",
        "cholesky_back": "void(f8[:, :, ::1], f8[:, :, :, ::1], i8, f8[:, :, ::1])",
        "band_symmetrize": "void(f8[:, :, :, ::1], i8)",
        "coupling_asymmetry": "UniTuple(f8, 2)(f8[:, :, ::1], f8[:, :, ::1])",
    },
    "kernels_step": {
        "newton_converged": "b1(f8, f8, i8, f8, f8, f8)",
        "newton_converges_next": "b1(f8, f8, i8, f8, f8, f8, f8)",
        "relative_residual": "UniTuple(f8, 2)(f8[::1], f8, f8, f8, f8, f8)",
        "increment_norm": "f8(f8[:, ::1], f8)",
        "alpha_kinematics": "void(" + ", ".join([_F2] * 10 + ["f8"] * 5 + [_F2] * 6 + [_F2, _F3]) + ")",
        "predict_into": "void(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8, f8, b1[:, ::1], "
                        "f8[:, ::1])",
        "newmark_march": f"UniTuple(i8, 2)({_MARCH_ARGS})",
    },
    "kernels_damping": {  # strain-rate damping: run only where mu_k != 0
        "node_rates": "void(f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8, f8, f8[:, ::1], f8[:, :, ::1])",
        "strain_rate_damping": "UniTuple(f8, 3)(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], i8[:, ::1], "
                               "f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], f8, f8, f8, "
                               "i8[::1], b1[::1], f8[::1], f8[:, :, :, ::1], i8, b1, f8[:, :, ::1], f8[:, :, ::1])",
    },
    "kernels_frame": {  # the rotating frame's inertial terms (gebeam.rotating)
        "frame_nodal": "void(f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[::1], f8[:, :, ::1], f8, f8, b1, f8[:, ::1], "
                       "f8[:, :, ::1])",
        "add_translational": "void(f8[:, ::1], f8[:, ::1], b1[::1], f8[:, :, :, ::1], i8)",
        "add_translational_couplings": "void(i8[:, ::1], i8[::1], f8[:, :, ::1], f8[:, :, ::1], f8[:, ::1], b1[::1], "
                                       "f8[:, :, ::1], f8[:, :, ::1])",
    },
}


def export_name(module: str, name: str) -> str:
    """The name of a kernel's entry point in the extension module."""
    return f"{module}__{name}"


def stamp() -> dict:
    """What an ahead-of-time build is valid for: the kernels' sources and signatures (SHA-256) and
    the CPU (LLVM's name for it and the target triple; the code uses that CPU's instructions)."""
    from llvmlite import binding as ll  # numba's, already imported with it

    h = hashlib.sha256(json.dumps(SIGNATURES, sort_keys=True).encode())
    for name in _SOURCES:
        h.update((PACKAGE_DIR / name).read_bytes())
    return {"sources": h.hexdigest(), "cpu": ll.get_host_cpu_name(), "triple": ll.get_process_triple()}


def build(directory) -> list[Path]:
    """Compile the kernels of :data:`SIGNATURES` with ``numba.pycc`` for this machine's CPU into
    the extension module and its stamp in ``directory``; returns the two files.  Takes about 35 s."""
    import warnings

    from numba.core.errors import NumbaPendingDeprecationWarning

    with warnings.catch_warnings():  # pycc is pending deprecation (numba 0.57): it is what there is
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC

    directory = Path(directory)
    cc = CC(MODULE)
    cc.target_cpu = "host"  # as the JIT: this CPU's instruction set (the stamp names it)
    for module, kernels in SIGNATURES.items():
        mod = importlib.import_module(f"{__package__}.{module}")
        for name, signature in kernels.items():
            cc.export(export_name(module, name), signature)(getattr(mod, name).py_func)
    with tempfile.TemporaryDirectory() as tmp:  # nothing half-written in directory
        cc.output_dir = tmp
        cc.compile()
        (built,) = Path(tmp).glob(f"{MODULE}.*")
        (Path(tmp) / f"{MODULE}.json").write_text(json.dumps(stamp(), indent=1) + "\n")
        directory.mkdir(parents=True, exist_ok=True)
        files = []
        for path in (built, Path(tmp) / f"{MODULE}.json"):  # the module first, its stamp last
            # by a rename: a process that has the old module loaded keeps its file intact
            part = directory / f"{path.name}.part"
            shutil.copyfile(path, part)
            os.replace(part, directory / path.name)
            files.append(directory / path.name)
        (directory / f"{MODULE}.failed").unlink(missing_ok=True)
    return files


def load():
    """The ahead-of-time module, or None, and why (a sentence for ``gebeam compile``)."""
    if os.environ.get("GEBEAM_JIT"):
        return None, "not used: GEBEAM_JIT is set"
    try:
        built_for = json.loads((PACKAGE_DIR / f"{MODULE}.json").read_text())
    except FileNotFoundError:
        failed = PACKAGE_DIR / f"{MODULE}.failed"  # left by the install's build hook
        if failed.exists():
            return None, f"not built: the build at install failed ({failed.read_text().strip()})"
        return None, "not built (installed with GEBEAM_NO_AOT=1)"
    except ValueError:
        built_for = None
    if not isinstance(built_for, dict):
        return None, f"not used: its stamp {MODULE}.json is unreadable"
    now = stamp()
    if built_for.get("sources") != now["sources"]:
        return None, "stale: the kernels' sources changed since it was built (gebeam compile builds it again)"
    if (built_for.get("cpu"), built_for.get("triple")) != (now["cpu"], now["triple"]):
        return None, f"built for another CPU ({built_for.get('cpu')}, this one is {now['cpu']})"
    try:
        module = importlib.import_module(f"{__package__}.{MODULE}")
    except ImportError as e:
        return None, f"cannot be imported: {e}"
    return module, f"in use (built for {now['cpu']})"
