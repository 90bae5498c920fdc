"""Results: NumPy arrays with time first, queried by node-set name.

Fields (``nt`` stored steps, ``n`` nodes, ``ne`` elements, ``nq`` Gauss points per element):

=====================  ==================  ====================================================
name                   shape               meaning
=====================  ==================  ====================================================
``t``                  (nt,)               time (static: load factor)
``x``                  (nt, n, 3)          node positions
``q``                  (nt, n, 4)          section-frame quaternions (w, x, y, z), t_i = R(q) e_i
``v``, ``a``           (nt, n, 3)          linear velocity and acceleration
``omega``, ``alpha``   (nt, n, 3)          spatial angular velocity and acceleration
``strain``             (nt, ne, nq, 6)     material strains Gamma (3) and curvature K - K0 (3)
``stress``             (nt, ne, nq, 6)     material resultants N (3), M (3)
``stress_spatial``     (nt, ne, nq, 6)     spatial resultants n, m
``kinetic_energy``     (nt,)
``strain_energy``      (nt,)
``external_work``      (nt,)               work of the applied loads since t0 (trapezoidal)
``damping_work``       (nt,)               energy dissipated by velocity damping (linear and angular) since t0
``linear_momentum``    (nt, 3)
``angular_momentum``   (nt, 3)             about the origin
``newton_iterations``  (nsteps,)           per computed step (stored or not)
``newton_residual``    (nsteps,)           relative residual at convergence, per step
``step_time``          (nsteps,)           time reached by each computed step
``load_factor``        (nt,)               path-following only: the load factor (also in ``t``)
``arc_length``         (nt,)               path-following only: the path length so far
``n_negative``         (nt,)               path-following only: negative eigenvalues of the tangent (-1: unknown)
``det_sign``           (nt,)               path-following only: the sign of the tangent's determinant
``point_kind``         (nt,)               path-following only: 0 regular, 1 limit point, 2 bifurcation
``buckling_factors``   (n,)                buckling only: critical load factors, nearest the shift first
``buckling_modes``     (n, nodes, 6)       buckling only: the modes (ux uy uz rx ry rz per node)
=====================  ==================  ====================================================

:meth:`Result.to_xarray` gives the same arrays as an :class:`xarray.Dataset` with named dimensions
(``time``, ``node``, ``element``, ``qp``, components), units and long names (the ``xarray`` extra).

Path-following and buckling results also hold ``info["critical_points"]``: the located limit
points and bifurcations (or the buckling modes), :class:`gebeam.stability.CriticalPoint` objects
in a fresh result, dicts with the same keys in a stored one (docs/results-format.md).
"""

from __future__ import annotations

import numpy as np

from . import so3

__all__ = ["Result", "QUANTITIES", "XARRAY_VARIABLES"]

QUANTITIES = {
    "x": ("x", 0), "y": ("x", 1), "z": ("x", 2),
    "ux": ("u", 0), "uy": ("u", 1), "uz": ("u", 2),
    "vx": ("v", 0), "vy": ("v", 1), "vz": ("v", 2),
    "ax": ("a", 0), "ay": ("a", 1), "az": ("a", 2),
    "wx": ("omega", 0), "wy": ("omega", 1), "wz": ("omega", 2),
    "rx": ("rotvec", 0), "ry": ("rotvec", 1), "rz": ("rotvec", 2),
    "angle_z": ("angle_z", 0),
}


_XYZ = ("x", "y", "z")
# name in Result.data -> (variable name, dimensions after time, long name, units); units in the
# model's consistent system: L length, T time, F force (gebeam has no unit of its own)
XARRAY_VARIABLES = {
    "x": ("position", ("node", "xyz"), "node position", "L"),
    "q": ("quaternion", ("node", "wxyz"), "section frame as a unit quaternion (w, x, y, z), t_i = R(q) e_i",
          "1"),
    "v": ("velocity", ("node", "xyz"), "linear velocity", "L T-1"),
    "a": ("acceleration", ("node", "xyz"), "linear acceleration", "L T-2"),
    "omega": ("angular_velocity", ("node", "xyz"), "spatial angular velocity", "rad T-1"),
    "alpha": ("angular_acceleration", ("node", "xyz"), "spatial angular acceleration", "rad T-2"),
    "strain": ("strain", ("element", "qp", "strain_component"),
               "material strains Gamma (shear 1, shear 2, axial) and curvatures K - K0 (bending 1, 2, torsion)",
               "1 (Gamma), L-1 (K)"),
    "stress": ("stress", ("element", "qp", "resultant"),
               "material stress resultants: forces N (section frame), moments M", "F (N), F L (M)"),
    "stress_spatial": ("stress_spatial", ("element", "qp", "resultant"),
                       "spatial stress resultants: forces n, moments m", "F (n), F L (m)"),
    "kinetic_energy": ("kinetic_energy", (), "kinetic energy", "F L"),
    "strain_energy": ("strain_energy", (), "strain energy", "F L"),
    "external_work": ("external_work", (), "work of the applied loads since t0", "F L"),
    "damping_work": ("damping_work", (), "energy dissipated by velocity damping since t0", "F L"),
    "linear_momentum": ("linear_momentum", ("xyz",), "linear momentum", "F T"),
    "angular_momentum": ("angular_momentum", ("xyz",), "angular momentum about the origin", "F L T"),
}
_PATH_VARIABLES = {  # path-following results only (gebeam.stability), on the dimension "time"
    "load_factor": ("load_factor", (), "load factor of the path's point", "1"),
    "arc_length": ("arc_length", (), "path length so far (displacements / model size, rotations in rad)", "1"),
    "n_negative": ("n_negative", (), "negative eigenvalues of the tangent (-1: loads not conservative)", "1"),
    "det_sign": ("det_sign", (), "sign of the tangent's determinant", "1"),
    "point_kind": ("point_kind", (), "0 regular, 1 limit point, 2 bifurcation", "1"),
}
_PER_STEP = {  # per computed step, on the dimension "step"
    "newton_iterations": ("Newton iterations of the step", "1"),
    "newton_residual": ("relative residual at convergence", "1"),
    "step_time": ("time reached by the step", "T"),
    "step_cuts": ("step cuts of the step", "1"),
    "substeps": ("substeps of the step", "1"),
    "min_step": ("smallest substep of the step", "T"),
}


class Result:
    """Stored results of a static or dynamic analysis.

    >>> # res = gb.solve_dynamic(model, t_end=1.0, dt=0.1)
    >>> # res.history("beam.end", "uy")  -> (nt,) tip deflection
    """

    def __init__(self, X, Q0, conn, node_sets, data, info=None, final_state=None):
        self.X = np.asarray(X)
        self.Q0 = np.asarray(Q0)
        self.conn = [np.asarray(c) for c in conn]  # per element group
        self.node_sets = {k: np.asarray(v) for k, v in node_sets.items()}
        self.data = data
        self.info = dict(info or {})
        self.final_state = final_state

    def __getattr__(self, name):
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def __repr__(self):
        return (f"<Result {self.info.get('analysis', '')}: {len(self.t)} stored steps, t = "
                f"{self.t[0]:g} .. {self.t[-1]:g}, {self.X.shape[0]} nodes>")

    @property
    def n_steps(self):
        return int(len(self.data["t"]))

    def nodes(self, name) -> np.ndarray:
        """Node indices of a node set (or a node index)."""
        if isinstance(name, (int, np.integer)):
            return np.array([int(name)])
        try:
            return self.node_sets[name]
        except KeyError:
            raise KeyError(f"unknown node set {name!r}; defined: {', '.join(sorted(self.node_sets))}") from None

    @property
    def u(self):
        """Displacements (nt, n, 3)."""
        return self.data["x"] - self.X[None]

    @property
    def rotation_matrices(self):
        """Section frames as matrices (nt, n, 3, 3), columns t1, t2, t3."""
        return so3.quat_to_matrix(self.data["q"])

    def _field(self, kind, nodes):
        if kind == "u":
            return self.data["x"][:, nodes] - self.X[None, nodes]
        if kind == "rotvec":  # rotation from the reference, angle in [0, pi]
            qr = so3.quat_mul(self.data["q"][:, nodes], so3.quat_conj(self.Q0[None, nodes]))
            return so3.rotvec_from_quat(qr)
        if kind == "angle_z":  # unwrapped rotation about z (plane problems), from the frame's t3
            t3 = so3.quat_to_matrix(self.data["q"][:, nodes])[..., 2]
            t30 = so3.quat_to_matrix(self.Q0[nodes])[:, :, 2]
            ang = np.arctan2(t3[..., 1], t3[..., 0]) - np.arctan2(t30[:, 1], t30[:, 0])[None]
            return np.unwrap(ang, axis=0)[..., None]
        return self.data[kind][:, nodes]

    def history(self, name, quantity):
        """Time history of ``quantity`` (x y z ux uy uz vx vy vz ax ay az wx wy wz rx ry rz angle_z)
        at the node set ``name``: (nt,) for a single node, (nt, k) for k nodes."""
        if quantity not in QUANTITIES:
            raise KeyError(f"unknown quantity {quantity!r}; choose from {', '.join(QUANTITIES)}")
        kind, comp = QUANTITIES[quantity]
        nodes = self.nodes(name)
        out = self._field(kind, nodes)[..., comp]
        return out[:, 0] if nodes.size == 1 else out

    @property
    def total_energy(self):
        return self.data["kinetic_energy"] + self.data["strain_energy"]

    def at(self, time):
        """Index of the stored step nearest to ``time``."""
        return int(np.argmin(np.abs(self.data["t"] - time)))

    def to_xarray(self):
        """The results as an :class:`xarray.Dataset` (needs the ``xarray`` extra; imported here).

        Dimensions ``time`` (stored steps; a static run's load factor), ``node``, ``element``,
        ``qp`` (Gauss points of an element), ``step`` (computed steps, stored or not) and the
        components ``xyz``, ``quaternion`` (w x y z), ``strain_component`` (Gamma1 Gamma2 Gamma3
        K1 K2 K3) and ``resultant`` (F1 F2 F3 M1 M2 M3).  Variables: the fields of
        :class:`Result` under descriptive names (``position``, ``velocity``, ``angular_velocity``,
        ``stress``, ``kinetic_energy``, ... see :data:`XARRAY_VARIABLES`), with ``displacement``
        added, each with ``long_name`` and ``units`` attributes (the model's consistent units, L T
        F).  Coordinates: ``reference_position`` (node, xyz) and, for one element group,
        ``connectivity`` (element, element_node).  Node sets are attributes ``node_set_<name>``
        (node indices): ``ds.isel(node=ds.attrs["node_set_beam.end"])``.

        >>> import gebeam as gb
        >>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
        >>> m = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=sec)],
        ...              supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
        >>> ds = gb.run(m, gb.Analysis(t_end=0.2, dt=0.05)).to_xarray()
        >>> dict(ds["position"].sizes)
        {'time': 5, 'node': 5, 'xyz': 3}
        >>> float(ds["displacement"].sel(xyz="y").isel(node=ds.attrs["node_set_b.end"]).isel(time=0)[0])
        0.0
        """
        try:
            import xarray as xr
        except ImportError as exc:
            raise ImportError("Result.to_xarray needs xarray: pip install 'gebeam[xarray]'") from exc
        d = self.data
        static = self.info.get("analysis") == "static"
        t = np.asarray(d["t"])
        coords = {
            "time": ("time", t, {"long_name": "load factor" if static else "time",
                                 "units": "1" if static else "T"}),
            "node": ("node", np.arange(self.X.shape[0]), {"long_name": "node index"}),
            "xyz": ("xyz", list(_XYZ)),
            "wxyz": ("wxyz", ["w", "x", "y", "z"]),
            "reference_position": (("node", "xyz"), np.asarray(self.X),
                                   {"long_name": "node position in the reference configuration", "units": "L"}),
        }
        variables = {}
        for key, (name, dims, long_name, units) in {**XARRAY_VARIABLES, **_PATH_VARIABLES}.items():
            if key not in d:
                continue
            variables[name] = (("time",) + dims, np.asarray(d[key]), {"long_name": long_name, "units": units})
        if "x" in d:
            variables["displacement"] = (("time", "node", "xyz"), np.asarray(d["x"]) - self.X[None],
                                         {"long_name": "displacement from the reference", "units": "L"})
        for key, (long_name, units) in _PER_STEP.items():
            if key in d:
                variables[key] = (("step",), np.asarray(d[key]), {"long_name": long_name, "units": units})
        if "strain" in d:
            ne, nq = np.asarray(d["strain"]).shape[1:3]
            coords["element"] = ("element", np.arange(ne), {"long_name": "element index"})
            coords["qp"] = ("qp", np.arange(nq), {"long_name": "Gauss point of the element (reduced integration)"})
            coords["strain_component"] = ("strain_component", ["Gamma1", "Gamma2", "Gamma3", "K1", "K2", "K3"])
            coords["resultant"] = ("resultant", ["F1", "F2", "F3", "M1", "M2", "M3"])
        if len(self.conn) == 1:
            coords["connectivity"] = (("element", "element_node"), np.asarray(self.conn[0]),
                                      {"long_name": "nodes of each element, along the element"})
        attrs = {"title": "gebeam results", "analysis": str(self.info.get("analysis", "")),
                 "integrator": str(self.info.get("integrator", "")),
                 "unit_system": "the model's consistent units: L length, T time, F force"}
        for name, nodes in self.node_sets.items():
            attrs[f"node_set_{name}"] = np.asarray(nodes, dtype=np.int64)
        return xr.Dataset(variables, coords=coords, attrs=attrs)
