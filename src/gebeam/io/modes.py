"""Modal results in HDF5 (and sweeps in CSV): what :func:`gebeam.run` returns for
``analysis.kind = "modal"``.

One file per analysis, written under a temporary name and renamed when complete (a file that
exists is whole).  The layout (``docs/results-format.md``, "Modal results"):

* attributes ``format = "gebeam-modes"``, ``schema_version``, ``kind`` ("modes" or "sweep");
  ``model_text`` (the model file), ``meta`` (attributes ``gebeam_version``, ``time``, ``meta``
  and ``info``, JSON);
* ``mesh``: as in a results file (``X``, ``Q0``, ``conn_K``, ``node_sets/NAME``);
* ``modes`` (kind "modes"): ``eigenvalues`` (m, 2: real and imaginary parts of s),
  ``omega``, ``omega_damped`` (rad/s), ``frequency_hz``, ``damping_ratio``, ``rigid``,
  ``shapes`` (m, n, 6) and, for complex shapes, ``shapes_imag``; ``effective_mass`` (m, 6),
  ``total_mass`` (6), ``reference_point`` (3); the state the modes are about, ``x`` (n, 3) and
  ``q`` (n, 4);
* ``sweep`` (kind "sweep"): attribute ``parameter_name``; ``parameter`` (p,), ``eigenvalues``
  (p, m, 2), ``frequency_hz``, ``omega``, ``damping_ratio``, ``mac`` (p, m), ``shapes`` and
  ``shapes_imag`` (p, m, n, 6), the attribute ``instability`` (JSON, null if none); for a
  Campbell diagram ``per_rev`` (k, p): the 1P, 2P, ... lines in Hz; ``x``, ``q`` of the first
  point's state.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["write_modes", "load_modes", "is_modes_file", "FORMAT"]

FORMAT = "gebeam-modes"
SCHEMA_VERSION = 1


def _h5py():
    from .hdf5 import _h5py

    return _h5py()


def _json(obj):
    from .hdf5 import _json

    return _json(obj)


def _mesh(f, X, Q0, conn, node_sets):
    from .hdf5 import _key

    g = f.create_group("mesh")
    g.create_dataset("X", data=X)
    g.create_dataset("Q0", data=Q0)
    for k, c in enumerate(conn):
        g.create_dataset(f"conn_{k}", data=np.asarray(c))
    g.attrs["n_groups"] = len(conn)
    ns = g.create_group("node_sets")
    for name, nodes in node_sets.items():
        ns.create_dataset(_key(name), data=np.asarray(nodes, dtype=np.int64))


def _complex(g, name, a):
    a = np.asarray(a)
    g.create_dataset(name, data=np.real(a))
    if np.iscomplexobj(a) and np.any(a.imag):
        g.create_dataset(name + "_imag", data=np.imag(a))


def write_modes(path, result, *, model_text: str = "", meta: dict | None = None, overwrite: bool = False) -> Path:
    """Write a :class:`~gebeam.modal.ModalResult` or :class:`~gebeam.modal_sweep.ModalSweep` to
    ``path``; ``FileExistsError`` if it exists and not ``overwrite``."""
    from ..modal_sweep import ModalSweep

    h5py = _h5py()
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists (use overwrite to replace it)")
    sweep = isinstance(result, ModalSweep)
    base = result.points[0] if sweep else result
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".h5", dir=path.parent or ".")
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            from .. import __version__
            from .hdf5 import _now

            f.attrs["format"] = FORMAT
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["kind"] = "sweep" if sweep else "modes"
            f.create_dataset("model_text", data=model_text, dtype=h5py.string_dtype("utf-8"))
            m = f.create_group("meta")
            m.attrs["gebeam_version"] = __version__
            m.attrs["time"] = _now()
            m.attrs["meta"] = _json(meta or {})
            info = {k: v for k, v in result.info.items() if k != "steady_state"}
            m.attrs["info"] = _json(info)
            _mesh(f, base.X, base.Q0, base.conn, base.node_sets)
            if sweep:
                g = f.create_group("sweep")
                g.attrs["parameter_name"] = result.parameter_name
                g.attrs["instability"] = json.dumps(result.instability)
                g.create_dataset("parameter", data=result.parameter)
                s = result.eigenvalues
                g.create_dataset("eigenvalues", data=np.stack([s.real, s.imag], axis=-1))
                for k in ("omega", "frequency_hz", "damping_ratio", "mac"):
                    g.create_dataset(k, data=getattr(result, k))
                _complex(g, "shapes", result.shapes)
                if result.parameter_name == "rotation_speed":
                    from ..rotating import per_rev_lines

                    lines = per_rev_lines(result.parameter)
                    g.create_dataset("per_rev", data=np.array(list(lines.values())))
                g.create_dataset("x", data=base.x)
                g.create_dataset("q", data=base.q)
            else:
                g = f.create_group("modes")
                s = result.eigenvalues
                g.create_dataset("eigenvalues", data=np.stack([s.real, s.imag], axis=-1))
                for k in ("omega", "omega_damped", "frequency_hz", "damping_ratio", "rigid", "effective_mass",
                          "total_mass", "reference_point", "x", "q"):
                    g.create_dataset(k, data=np.asarray(getattr(result, k)))
                _complex(g, "shapes", result.shapes)
        if overwrite:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)
            except FileExistsError:
                raise FileExistsError(f"{path}: exists (use overwrite to replace it)") from None
            os.unlink(tmp)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def is_modes_file(path) -> bool:
    """Whether ``path`` is an HDF5 file written by :func:`write_modes`."""
    try:
        with open(path, "rb") as fh:
            if fh.read(8) != b"\x89HDF\r\n\x1a\n":
                return False
        with _h5py().File(path, "r") as f:
            return str(f.attrs.get("format", "")) == FORMAT
    except OSError:
        return False


def load_modes(path):
    """Read a file of :func:`write_modes` back: a :class:`~gebeam.modal.ModalResult` or a
    :class:`~gebeam.modal_sweep.ModalSweep` (its ``points`` are not stored: empty)."""
    from ..modal import ModalResult
    from ..modal_sweep import ModalSweep
    from .hdf5 import ResultsFileError, _unkey

    path = Path(path)
    if not is_modes_file(path):
        raise ResultsFileError(f"{path}: not a gebeam modal results file")
    with _h5py().File(path, "r") as f:
        ver = int(f.attrs.get("schema_version", -1))
        if ver != SCHEMA_VERSION:
            raise ResultsFileError(f"{path}: modal results schema version {ver}; this gebeam reads {SCHEMA_VERSION}")
        mesh = f["mesh"]
        conn = [mesh[f"conn_{k}"][()] for k in range(int(mesh.attrs["n_groups"]))]
        node_sets = {_unkey(k): v[()] for k, v in mesh["node_sets"].items()}
        info = json.loads(str(f["meta"].attrs.get("info", "{}")))
        info["model_text"] = f["model_text"][()].decode() if isinstance(f["model_text"][()], bytes) \
            else str(f["model_text"][()])

        def cplx(g, name):
            a = g[name][()]
            return a + 1j * g[name + "_imag"][()] if name + "_imag" in g else a

        if str(f.attrs["kind"]) == "sweep":
            g = f["sweep"]
            e = g["eigenvalues"][()]
            sw = ModalSweep(str(g.attrs["parameter_name"]), g["parameter"][()], e[..., 0] + 1j * e[..., 1],
                            cplx(g, "shapes"), g["mac"][()], [], json.loads(str(g.attrs["instability"])), info)
            sw.X, sw.Q0, sw.conn, sw.node_sets = mesh["X"][()], mesh["Q0"][()], conn, node_sets
            sw.x, sw.q = g["x"][()], g["q"][()]
            return sw
        g = f["modes"]
        e = g["eigenvalues"][()]
        return ModalResult(e[:, 0] + 1j * e[:, 1], cplx(g, "shapes"), g["effective_mass"][()], g["total_mass"][()],
                           g["reference_point"][()], g["rigid"][()].astype(bool), mesh["X"][()], mesh["Q0"][()],
                           conn, node_sets, g["x"][()], g["q"][()], info)
