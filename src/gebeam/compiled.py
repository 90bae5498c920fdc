"""The kernels the solver calls: their ahead-of-time build where :func:`gebeam.aot.load` accepts it,
numba's JIT of the same functions otherwise.

``kernels``, ``kernels_em``, ``kernels_step``, ``kernels_damping``, ``kernels_frame`` and ``blockband`` here
stand for the modules of those names: they have
the modules' attributes, with the kernels of :data:`gebeam.aot.SIGNATURES` taken from the
ahead-of-time module when it is in use.  With ``GEBEAM_CHECK_KERNELS=1`` every call of those
kernels is checked against their signatures first (the test suite sets it: the ahead-of-time
entry points do not check types), and any other compiled function reached through them raises, so
that a kernel called from Python cannot be left out of the signatures.
"""

from __future__ import annotations

import os

import numpy as np

from . import aot
from . import blockband as _blockband
from . import kernels as _kernels
from . import kernels_damping as _kernels_damping
from . import kernels_em as _kernels_em
from . import kernels_frame as _kernels_frame
from . import kernels_step as _kernels_step

__all__ = ["AOT", "AOT_STATUS", "blockband", "kernels", "kernels_damping", "kernels_em", "kernels_frame",
           "kernels_step"]

AOT, AOT_STATUS = aot.load()
CHECK = bool(os.environ.get("GEBEAM_CHECK_KERNELS"))


def _accepts(t):
    """A test of one argument against the numba type ``t`` of a signature."""
    from numba.core import types

    if isinstance(t, types.Array):
        dtype, ndim = np.dtype(str(t.dtype)), t.ndim
        return lambda v: (isinstance(v, np.ndarray) and v.dtype == dtype and v.ndim == ndim
                          and v.flags.c_contiguous and v.flags.writeable)
    if t == types.boolean:
        return lambda v: isinstance(v, bool | np.bool_)
    if t == types.int64:
        return lambda v: isinstance(v, int | np.integer) and not isinstance(v, bool)
    if t == types.float64:
        return lambda v: isinstance(v, float | np.floating)
    raise TypeError(f"no check for the argument type {t}")


def _checked(qualname, function, signature):
    from numba.core.sigutils import normalize_signature

    args, _ = normalize_signature(signature)
    tests = [_accepts(t) for t in args]

    def call(*values):
        if len(values) != len(tests):
            raise TypeError(f"{qualname} takes {len(tests)} arguments, {len(values)} given")
        for i, (v, ok, t) in enumerate(zip(values, tests, args)):
            if not ok(v):
                got = (f"{v.dtype}, {v.ndim}-D, C-contiguous {v.flags.c_contiguous}, writeable {v.flags.writeable}"
                       if isinstance(v, np.ndarray) else type(v).__name__)
                raise TypeError(f"{qualname}: argument {i} is {got}; its signature says {t}")
        return function(*values)

    return call


class _Kernels:
    """A module's attributes, with its kernels of :data:`gebeam.aot.SIGNATURES` taken from the
    ahead-of-time build when it is in use (and checked when ``CHECK``)."""

    def __init__(self, module, name):
        self._module = module
        for kernel, signature in aot.SIGNATURES[name].items():
            function = getattr(AOT, aot.export_name(name, kernel)) if AOT is not None else getattr(module, kernel)
            if CHECK:
                function = _checked(f"{name}.{kernel}", function, signature)
            setattr(self, kernel, function)

    def __getattr__(self, attr):  # everything else: the module's own
        value = getattr(self._module, attr)
        if CHECK:
            from numba.core.registry import CPUDispatcher

            if isinstance(value, CPUDispatcher):
                raise AttributeError(f"{self._module.__name__}.{attr} is called from Python but is not in "
                                     "gebeam.aot.SIGNATURES (so it is neither built ahead of time nor checked)")
        return value


kernels = _Kernels(_kernels, "kernels")
kernels_em = _Kernels(_kernels_em, "kernels_em")
blockband = _Kernels(_blockband, "blockband")
kernels_step = _Kernels(_kernels_step, "kernels_step")
kernels_damping = _Kernels(_kernels_damping, "kernels_damping")
kernels_frame = _Kernels(_kernels_frame, "kernels_frame")
