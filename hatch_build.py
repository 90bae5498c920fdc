"""Build hook: gebeam's kernels compiled ahead of time for this machine go into the installation.

``pip install`` (a wheel, or an editable install) runs it: :func:`gebeam.aot.build` compiles the
kernels with ``numba.pycc`` for this CPU (about 35 s) into ``gebeam/_aot_kernels.*`` and its
stamp, so that a first run loads them instead of waiting for numba's JIT (see gebeam/aot.py).  It
needs a C compiler; without one it leaves ``gebeam/_aot_kernels.failed`` with the build's error
instead, and with ``GEBEAM_NO_AOT=1`` it builds nothing: gebeam then uses the JIT (the same
kernels, compiled at their first call).  A wheel with the build is specific to
the platform (and to the CPU: on another one the JIT is used).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

# run in a fresh interpreter: the kernels' modules only, without the package's __init__ (which
# imports SciPy, not needed for the build)
_BUILD = """
import sys, types
package = types.ModuleType("gebeam")
package.__path__ = [sys.argv[1]]
sys.modules["gebeam"] = package
from gebeam import aot
aot.build(sys.argv[2])
"""


class AheadOfTimeKernels(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version, build_data):
        source = Path(self.root) / "src" / "gebeam"
        if version == "editable":  # the installation imports from src/gebeam: no earlier build there
            for old in source.glob("_aot_kernels*"):
                old.unlink()
        if os.environ.get("GEBEAM_NO_AOT"):
            self.app.display_info("gebeam: GEBEAM_NO_AOT is set, the kernels are not compiled ahead of time")
            return
        self._tmp = tempfile.mkdtemp(prefix="gebeam-aot-")
        self.app.display_info("gebeam: compiling the kernels ahead of time for this CPU (about 35 s)")
        done = subprocess.run([sys.executable, "-c", _BUILD, str(source), self._tmp],
                              capture_output=True, text=True)
        if done.returncode != 0:
            said = (done.stderr.strip() or done.stdout.strip() or "no message").splitlines()
            self.app.display_warning("gebeam: the ahead-of-time build of the kernels failed, so numba will "
                                     "compile them at their first call (8 to 9 s, once). The build said:\n"
                                     + "\n".join(said[-20:]))
            # what gebeam.aot.load reports (gebeam compile shows it): the build's error, or last line
            error = next((line for line in reversed(said) if re.match(r"[\w.]*(Error|Exception): ", line)), said[-1])
            (Path(self._tmp) / "_aot_kernels.failed").write_text(error + "\n")
        files = sorted(Path(self._tmp).iterdir())
        if version == "editable":
            for f in files:
                shutil.copyfile(f, source / f.name)
            return
        for f in files:
            build_data["force_include"][str(f)] = f"gebeam/{f.name}"
        if done.returncode == 0:  # an extension module: a wheel for this platform
            build_data["pure_python"] = False
            build_data["infer_tag"] = True

    def finalize(self, version, build_data, artifact_path):
        if getattr(self, "_tmp", None):
            shutil.rmtree(self._tmp, ignore_errors=True)
