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
=====================  ==================  ====================================================
"""

from __future__ import annotations

import numpy as np

from . import so3

__all__ = ["Result", "QUANTITIES"]

QUANTITIES = {
    "x": ("x", 0), "y": ("x", 1), "z": ("x", 2),
    "ux": ("u", 0), "uy": ("u", 1), "uz": ("u", 2),
    "vx": ("v", 0), "vy": ("v", 1), "vz": ("v", 2),
    "ax": ("a", 0), "ay": ("a", 1), "az": ("a", 2),
    "wx": ("omega", 0), "wy": ("omega", 1), "wz": ("omega", 2),
    "rx": ("rotvec", 0), "ry": ("rotvec", 1), "rz": ("rotvec", 2),
    "angle_z": ("angle_z", 0),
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
