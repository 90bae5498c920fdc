"""The discrete system: DOF numbering, state, assembly of residual and tangent, linear solves.

Knows nothing about time stepping: integrators ask it for internal, inertial, damping and external
forces with their tangents, and for the multiplicative state update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass, replace

import numpy as np
from scipy.linalg import lapack
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

from . import so3
from .compiled import blockband, kernels, kernels_damping
from .linalg import Factorization, SystemMatrix
from .mesh import Discretization
from .model import DOF_NAMES, DistributedLoad, Gravity, PointLoad, PrescribedDisplacement, PrescribedRotation

__all__ = ["State", "System"]


def _f8(a):
    """A C-contiguous float64 copy of ``a``."""
    return np.array(a, dtype=np.float64, order="C")


@dataclass
class State:
    """Everything that evolves: node positions ``x``, node rotations ``q`` (unit quaternions of the
    rotation from the reference frame), linear velocity ``v`` and acceleration ``a``, material
    angular velocity ``W`` and acceleration ``A`` (spatial: ``omega = R W``), and the Gauss-point
    rotations and curvatures ``gauss`` [(Qg, Kg) per element group]."""

    t: float
    x: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    W: np.ndarray
    A: np.ndarray
    gauss: list = field(default_factory=list)
    dynamic: bool = False  # accelerations are those of a dynamic solution (else computed at t0)
    aux: dict = field(default_factory=dict)  # integrator-specific arrays (e.g. algorithmic accelerations)

    def copy(self) -> State:
        """A deep copy, its arrays C-contiguous float64: what the compiled kernels take (a state a
        user made, e.g. an initial state, is copied so before a solver uses it)."""
        return replace(self, x=_f8(self.x), q=_f8(self.q), v=_f8(self.v), a=_f8(self.a), W=_f8(self.W),
                       A=_f8(self.A), gauss=[(_f8(Q), _f8(K)) for Q, K in self.gauss],
                       aux={k: np.array(v, copy=True) for k, v in self.aux.items()})

    def assign(self, other: State) -> None:
        """This state's arrays (configuration, rates, Gauss-point rotations and curvatures, the
        integrator's) set to ``other``'s in place: :meth:`copy` into a state of the same system,
        without new arrays."""
        for name in ("x", "q", "v", "a", "W", "A"):
            np.copyto(getattr(self, name), getattr(other, name))
        for (Qd, Kd), (Qs, Ks) in zip(self.gauss, other.gauss):
            np.copyto(Qd, Qs)
            np.copyto(Kd, Ks)
        for k, v in other.aux.items():
            np.copyto(self.aux[k], v)

    def is_finite(self) -> bool:
        # a sum is finite only if every term is (a NaN or infinity propagates; finite values of a
        # state never sum to an overflow)
        return bool(np.isfinite(self.x.sum() + self.q.sum() + self.v.sum() + self.a.sum() + self.W.sum()
                                + self.A.sum()))


def _first_occurrences(keys):
    """Per array of ``keys`` (one per element group, any shape, integers), a boolean mask of the
    entries that hold their key's first occurrence over all groups in turn, each array in C order.
    The first position of every key is the smallest, found by ``np.minimum.at`` over the keys'
    range (no sort: 4 times faster than ``np.unique``'s for the band blocks of 10,000 elements)."""
    flat = np.concatenate([k.reshape(-1) for k in keys])
    if flat.size == 0:
        return [np.zeros(k.shape, dtype=np.bool_) for k in keys]
    idx = flat - flat.min()
    at = np.arange(flat.size)
    first = np.full(int(idx.max()) + 1, flat.size, dtype=at.dtype)
    np.minimum.at(first, idx, at)
    flags = first[idx] == at
    ends = np.cumsum([k.size for k in keys])[:-1]
    return [f.reshape(k.shape) for f, k in zip(np.split(flags, ends), keys)]


def _tie_terms(disc: Discretization):
    """The ties of the model (:class:`gebeam.model.Tie`) as arrays of terms ``u[s, k] = c u[m, l]``:
    (slave nodes, slave DOFs, master nodes, master DOFs, coefficients)."""
    terms = []
    for tie in getattr(disc.model, "constraints", None) or []:
        a, b = disc.nodes(tie.nodes), disc.nodes(tie.to)
        if a.size != b.size:
            raise ValueError(f"tie of {tie.nodes!r} ({a.size} nodes) to {tie.to!r} ({b.size} nodes): "
                             "the node sets must be of one size")
        for d in tie.dofs:
            k = DOF_NAMES.index(d)
            terms += [(int(s), k, int(m), k, 1.0) for s, m in zip(a, b)]
    if not terms:
        e = np.zeros(0, dtype=np.int64)
        return e, e, e, e, np.zeros(0)
    sn, sk, mn, mk, c = (np.array(v) for v in zip(*terms))
    return sn.astype(np.int64), sk.astype(np.int64), mn.astype(np.int64), mk.astype(np.int64), c.astype(float)


def identical(a, b) -> bool:
    """Whether ``a`` and ``b`` hold the same values to the bit, so that whatever is computed from
    one is computed from the other: the same types throughout, numbers equal with the same sign
    of zero (a NaN only to itself: its payload is not compared), strings, containers and arrays equal element by
    element, dataclasses field by field; any other object only to itself.  Used where a variant
    of a model may keep what was computed for the last one (:meth:`System.update_model`); 10 to
    50 times faster than comparing pickles (a numpy scalar pickles in 3 us)."""
    if a is b:
        return True
    t = type(a)
    if t is not type(b):
        return False
    if t is float or t is np.float64:
        return a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))
    if t in (int, str, bool, bytes, np.int64, np.bool_) or a is None:
        return a == b
    if t is tuple or t is list:
        return len(a) == len(b) and all(identical(x, y) for x, y in zip(a, b))
    if t is dict:
        return list(a) == list(b) and all(identical(a[k], b[k]) for k in a)
    if t is np.ndarray:
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if is_dataclass(a):
        return all(identical(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    return False


def _inertia(model, disc: Discretization):
    """What a Discretization takes from ``model`` besides its mesh (its beams and points) and the
    sections' stiffness: the mass lumping, each element group's sections' mass and inertia, the
    point masses and the node sets."""
    return (model.lumped_mass, [(s.rhoA, s.rhoI) for sets in disc.section_sets for _, name in sets
                                for s in (model.section_of(name),)], model.masses, model.node_sets)


def _touched(shape):
    """A zero array whose pages are already mapped.  ``np.zeros`` maps them lazily, so the first
    writes fault them in one by one: for the work arrays of a large mesh (170 MB for 100,000
    quadratic elements) that took 0.6 s here and fell on the first time step instead of the
    set-up."""
    return np.full(shape, 0.0)


class System:
    """Assembly of one discretised model into a banded non-symmetric system."""

    # Groups of at least this many elements are condensed when ``condense`` is None.  With the
    # block band LU, condensing breaks even at 4 to 8 quadratic elements and gains 3 to 11% from 10
    # to 16 (the P3 bar to t = 3, whole / condensed time, best of 5: 1.01, 0.98, 0.99 at 4, 6, 8;
    # 1.11, 1.03, 1.07 at 10, 12, 16; the P3 example's 10 elements: 1.03), but its two kernels
    # cost a first run about 2 s of compilation (P3 example cold: 11.0 s condensed, 8.8 s whole).
    # Small meshes make short runs, where that dominates; from 32 elements on the gain is 8% and
    # more (100 elements) and the runs are long.  (With the kernels built ahead of time at install,
    # gebeam.aot, only runs with the JIT pay that compilation; the threshold is kept for them.)
    CONDENSE_MIN_ELEMENTS = 32
    # Dynamic runs take their full-size Newmark steps in the compiled loop where the model allows
    # (gebeam.fast_march); False on an instance keeps them on the Python path (for comparisons).
    compiled_steps = True

    def __init__(self, disc: Discretization, condense: bool | None = None, condense_min_elements: int | None = None):
        """``condense``: eliminate the interior nodes of elements of order >= 2 before the band
        solve -- True, False, or None: for element groups of at least ``condense_min_elements``
        (default ``CONDENSE_MIN_ELEMENTS``)."""
        self.disc = disc
        model = disc.model
        n = disc.n_nodes
        self.n_nodes = n
        self.ndof = 6 * n
        # Static condensation (Wilson 1974): the interior nodes of elements of order >= 2 belong to
        # their element alone, so their DOFs are eliminated element by element before the band
        # solve (kernels.condense) and the band holds the end nodes' DOFs only -- for quadratic
        # elements half as many DOFs, and block tridiagonal instead of pentadiagonal.  A group
        # whose interior nodes are shared (merged with another beam's node) stays in the band
        # whole, and so does a small group (see CONDENSE_MIN_ELEMENTS).
        uses = np.bincount(np.concatenate([g.conn.reshape(-1) for g in disc.groups]), minlength=n)
        self.ties = _tie_terms(disc)  # (slave node, slave dof, master node, master dof, coefficient)
        tied = np.zeros(n, dtype=bool)
        tied[self.ties[0]] = True
        min_elements = self.CONDENSE_MIN_ELEMENTS if condense_min_elements is None else int(condense_min_elements)
        # a group with a tied node stays whole: the elimination of a tie moves its node's rows,
        # which a condensed element's couplings could not follow
        self.condensed = [g.conn.shape[1] > 2 and bool(np.all(uses[g.conn[:, 1:-1]] == 1))
                          and not np.any(tied[g.conn])
                          and (condense or (condense is None and g.n_elements >= min_elements))
                          for g in disc.groups]
        interior = np.zeros(n, dtype=bool)
        for g, c in zip(disc.groups, self.condensed):
            if c:
                interior[g.conn[:, 1:-1]] = True
        band_nodes = np.nonzero(~interior)[0]
        nb = band_nodes.size
        self.n_band = 6 * nb  # DOFs solved in the band; the condensed ones follow them
        rank = np.full(n, -1, dtype=np.int64)
        rank[band_nodes] = np.arange(nb)
        # the end nodes' graph; an ordering of it that keeps the band narrow (frames, closed rings)
        links = [rank[g.conn[:, [0, -1]] if c else g.conn] for g, c in zip(disc.groups, self.condensed)]
        rows = np.concatenate([np.repeat(lk, lk.shape[1], axis=1).reshape(-1) for lk in links])
        cols = np.concatenate([np.tile(lk, (1, lk.shape[1])).reshape(-1) for lk in links])
        adj = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(nb, nb)).tocsr()
        self._fill = np.zeros((0, 2), dtype=np.int64)  # blocks only the ties' elimination writes
        if self.ties[0].size:  # a tie's elimination couples its master with its slave's neighbours
            sl, ms = rank[self.ties[0]], rank[self.ties[2]]
            nbrs = [adj[k].indices for k in sl]
            pairs = np.array([(m, j) for m, js in zip(ms, nbrs) for j in np.r_[js, m]]
                             + [(m, k) for m, k in zip(ms, sl)])
            both = np.unique(np.r_[pairs, pairs[:, ::-1]], axis=0)
            self._fill = both[np.asarray(adj[both[:, 0], both[:, 1]]).ravel() == 0]
            links.append(pairs)
            rows = np.r_[rows, pairs[:, 0], pairs[:, 1]]
            cols = np.r_[cols, pairs[:, 1], pairs[:, 0]]
            adj = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(nb, nb)).tocsr()

        def bandwidth(pos):
            return max(int(np.max(np.abs(pos[lk][:, :, None] - pos[lk][:, None, :]))) for lk in links)

        order = reverse_cuthill_mckee(adj, symmetric_mode=True)
        pos = np.empty(nb, dtype=np.int64)
        pos[order] = np.arange(nb)
        natural = np.arange(nb, dtype=np.int64)
        if bandwidth(natural) <= bandwidth(pos):  # beams meshed in sequence are already banded
            pos = natural
        perm = np.empty(n, dtype=np.int64)
        perm[band_nodes] = pos
        k = nb  # interior nodes after the end nodes, element by element
        for g, c in zip(disc.groups, self.condensed):
            if c:
                inner = g.conn[:, 1:-1].reshape(-1)
                perm[inner] = k + np.arange(inner.size)
                k += inner.size
        self.perm = perm  # node -> position in the ordering
        self._fill_pos = (pos[self._fill[:, 0]], pos[self._fill[:, 1]])  # band ranks -> positions
        self.dof0 = 6 * perm
        bw = max(bandwidth(pos), 1)  # >= 1: also holds Kii of a cubic element's two interior nodes
        # The tangent in block band storage (gebeam.blockband): K[I, bw + J - I] is the 6x6 block
        # of the node positions I, J; the end nodes' rows first, then the condensed nodes' rows,
        # which hold their element's Kii only.
        self.block_bandwidth = bw
        self.K = _touched((n, 2 * bw + 1, 6, 6))
        self._n_band_nodes = nb
        # the band solve: block LU over node blocks (bandwidth bw), checked, pivoted gbsv if it fails
        self._W_band = None  # the block LU's factors, made at the first solve (see _W)
        self._piv = np.zeros((nb, 6), dtype=np.int64)
        self._band_x = np.zeros(6 * nb)
        self.block_lu = True  # False: LAPACK's gbsv alone (for comparisons)
        self.compact_lu = True  # False: the block LU over all 6 DOFs of every node (for comparisons)
        self._compact = None  # the work arrays of the solve over the free DOFs (compact_solve)
        self.pivoted_solves = 0  # solves the block LU handed to gbsv (counted for diagnostics)
        # per group: the end-interior couplings Kbi (ne, 12, 6m) and Kib (ne, 6m, 12) that the
        # kernels fill (empty arrays: not condensed); per condensed group also the condensation's
        # z = -Kii^-1 r_i (its X = Kii^-1 Kib takes Kib's place: the condensation reads an element's
        # Kib before it writes its X, and nothing reads Kib after the condensation)
        empty = np.zeros((0, 0, 0))
        self._interior_half_band = max([g.conn.shape[1] - 3 for g, c in zip(disc.groups, self.condensed) if c],
                                       default=0)  # in blocks: 0 for quadratic elements, 1 for cubic
        self.couplings = []
        self._stale = True  # the tangent holds an earlier assembly (see begin)
        self._condensing = []  # (conn, Kbi, Kib, z) of the condensed groups
        for g, c in zip(disc.groups, self.condensed):
            ne, m6 = g.conn.shape[0], 6 * (g.conn.shape[1] - 2)
            Kbi, Kib = (_touched((ne, 12, m6)), _touched((ne, m6, 12))) if c else (empty, empty)
            self.couplings.append((Kbi, Kib))
            if c:
                self._condensing.append((g.conn, Kbi, Kib, _touched((ne, m6))))
        self.r = np.zeros(self.ndof)
        self._Kn = _touched((n, 3, 3))  # kernels.rot_inertia's nodal tangent blocks
        # which element adds a node's rotational-inertia block in the sweep of internal_inertia
        # (kernels.beam_internal): _rot_own[k][e, a] for the node's first element over all groups
        # (every node belongs to an element: the mesh is made of beams)
        self._rot_own = _first_occurrences([g.conn for g in disc.groups])
        # nodes of no element (gebeam.model.Point): their rotational-inertia blocks are added apart
        self._loose = np.nonzero(uses == 0)[0]
        # point masses: a group of one-node "elements" for kernels.mass_apply
        pm = disc.point_mass if disc.point_mass is not None else np.zeros(n)
        carriers = np.nonzero(pm)[0]
        self._point_conn = carriers.reshape(-1, 1).astype(np.int64)
        self._point_Me = np.ascontiguousarray(pm[carriers].reshape(-1, 1, 1))
        self._no_own = np.zeros((0, 0), dtype=np.bool_)
        self._updates = 0  # configuration updates made (strain_energy's check)
        self.last_strain_energy = (0.0, None, -1)
        # the first writer of every block in the element sweeps (groups in turn, elements, node pairs
        # a, b in order): _first_writers[k][e, a, b], for kernels.beam_internal to set the block there
        # and add it elsewhere; a condensed element's couplings have one writer each
        keys, base = [], 0
        for g, c in zip(disc.groups, self.condensed):
            nen = g.conn.shape[1]
            pos = perm[g.conn]
            key = pos[:, :, None] * (2 * bw + 1) + (pos[:, None, :] - pos[:, :, None] + bw)
            if c:  # each coupling block its own key (negative: apart from the band's)
                inner = (np.arange(nen) > 0) & (np.arange(nen) < nen - 1)
                coupling = np.broadcast_to(inner[:, None] != inner[None, :], key.shape)
                key = np.where(coupling, -1 - base - np.arange(key.size).reshape(key.shape), key)
            keys.append(key)
            base += key.size
        self._first_writers = _first_occurrences(keys)
        self._mass = None
        self._momenta = None  # (mass matrix, state, its velocities' bytes, M v): _nodal_momenta
        self._mass_lu = None  # (mass_matrix, free DOFs, its SuperLU), integrators.initial_accelerations
        # a rotating frame (gebeam.rotating.RotatingFrame) whose inertial forces the dynamic
        # assembly adds (transient runs in the rotating frame, gebeam.rotating.solve_dynamic); None:
        # an inertial frame
        self.frame = None
        self._empty_sect = np.zeros((0, 0, 18))
        self._empty_me = np.zeros((0, 0, 0))
        self._zero3 = np.zeros((1, 3))

        # supports and prescribed motion
        fixed = np.zeros(self.ndof, dtype=np.bool_)
        owner = {}
        for s in model.supports:
            for node in disc.nodes(s.nodes):
                for d in s.dofs:
                    fixed[self.dof0[node] + DOF_NAMES.index(d)] = True
        self._supported = fixed.copy()  # the supports' DOFs alone (prescribed_load)
        self.prescribed = []
        for p in model.prescribed:
            nodes = disc.nodes(p.nodes)
            ks = [DOF_NAMES.index(p.dof)] if isinstance(p, PrescribedDisplacement) else [3, 4, 5]
            for node in nodes:
                for k in ks:
                    key = (int(node), k)
                    if key in owner:
                        raise ValueError(f"DOF {DOF_NAMES[k]} of node {node} is prescribed twice")
                    owner[key] = p
                    fixed[self.dof0[node] + k] = True
            self.prescribed.append((p, nodes))
        sn, sk, mn, mk, c = self.ties
        slave, master = self.dof0[sn] + sk, self.dof0[mn] + mk
        if np.any(fixed[slave]) or np.any(fixed[master]):
            raise ValueError("a tied DOF is also fixed or prescribed: fix the DOF on one side of the tie only "
                             "(the tie carries it to the other)")
        if np.intersect1d(slave, master).size or np.unique(slave).size != slave.size:
            raise ValueError("ties form a chain or tie a DOF twice: tie every node to one node that is tied to none")
        self._tie_slave, self._tie_master, self._tie_c = slave, master, c
        self._tie_slave_nodes, self._tie_master_nodes = 6 * sn + sk, 6 * mn + mk  # in node order
        self.fixed = fixed
        fixed_pos = np.nonzero(fixed)[0]
        # where finish puts ones: the fixed DOFs' diagonal entries, as flat indices into K
        node, k = fixed_pos // 6, fixed_pos % 6
        self._fixed_diagonal = np.ravel_multi_index((node, np.full_like(node, bw), k, k), self.K.shape)
        self.fixed_by_node = fixed[self.dof0[:, None] + np.arange(6)]  # (n, 6), node order

        self._mesh_scales = None  # elements, shortest element, extent (_bind_rest)
        self._bind(model, disc)

    @property
    def _W(self):
        """The block band LU's work array (its factors), allocated at the first :meth:`solve`: a
        System that is only assembled (the operators of an eigen analysis, which factorise copies)
        never maps its pages."""
        if self._W_band is None:
            self._W_band = _touched((self._n_band_nodes, 2 * self.block_bandwidth + 1, 6, 6))
        return self._W_band

    def _bind(self, model, disc, last=None):
        """What a model gives beyond its mesh and supports: loads grouped into arrays, damping and
        the residual's round-off floor (from the section values).  ``last``: the model of the last
        call, where ``disc``'s node sets, masses and nodal weights are still its; the loads' arrays
        are then kept if the loads are identical (:func:`identical`), with the new model's
        amplitude objects."""
        n = disc.n_nodes
        if last is not None and identical(model.loads, last.loads):
            self.loads = [(ld.amplitude, follower, nodes, F) for ld, (_, follower, nodes, F) in zip(model.loads,
                                                                                                   self.loads)]
            self._bind_rest(model, disc)
            return
        self.loads = []
        for ld in model.loads:
            if isinstance(ld, PointLoad):
                nodes = disc.nodes(ld.nodes)
                F = np.tile(np.r_[ld.force, ld.moment], (nodes.size, 1))
                self.loads.append((ld.amplitude, ld.follower, nodes, F))
            elif isinstance(ld, DistributedLoad):
                names = [b.name for b in model.beams] if ld.beam == "all" else [ld.beam]
                w = np.zeros(n)
                for nm in names:
                    if nm not in disc.w_node_beam:
                        raise KeyError(f"distributed load on unknown beam {nm!r}")
                    w += disc.w_node_beam[nm]
                nodes = np.nonzero(w)[0]
                F = w[nodes, None] * np.r_[ld.force, ld.moment][None, :]
                self.loads.append((ld.amplitude, ld.follower, nodes, F))
            elif isinstance(ld, Gravity):
                nodes = np.nonzero(disc.m_node)[0]
                F = np.zeros((nodes.size, 6))
                F[:, :3] = disc.m_node[nodes, None] * np.asarray(ld.g)[None, :]
                self.loads.append((ld.amplitude, False, nodes, F))
            else:
                raise TypeError(f"unknown load type {type(ld).__name__}")
        self.f_ext = np.zeros((n, 6))
        # per dead load, once: its DOF positions (k, 6), its values there with the fixed DOFs'
        # zeroed, and the squared sizes of its forces and moments (follower loads: kernels.follower_loads)
        self._load_dofs = []
        for _, _, nodes, F in self.loads:
            idx = self.dof0[nodes][:, None] + np.arange(6)
            self._load_dofs.append((idx, F * ~self.fixed[idx], float(np.sum(F[:, :3] ** 2)),
                                    float(np.sum(F[:, 3:] ** 2))))
        self._bind_rest(model, disc)

    def _bind_rest(self, model, disc):
        """:meth:`_bind` after the loads: damping and the residual's round-off floor."""
        self.damping = list(model.damping)
        self._strain_rate_damping = [d for d in self.damping if d.kind == "stiffness"]  # (often none)
        # Round-off floor of the residual: strains come from differences of nodal coordinates of
        # size |x| over elements of length h, so their round-off is ~eps |x| / h and that of the
        # internal forces ~eps EA |x| / h (EA the largest stiffness); a residual below that floor
        # (with a safety factor of 10) cannot be reduced by iterating.
        if self._mesh_scales is None:  # the mesh's: the same for every variant (update_model)
            self._mesh_scales = (sum(g.n_elements for g in disc.groups),
                                 min(float(g.length.min()) for g in disc.groups),
                                 float(np.max(np.abs(disc.X))) + disc.length)
        ne, h_min, extent = self._mesh_scales
        cn = max(float(np.max(np.abs(g.C[:, :3, :3]))) for g in disc.groups)
        cm = max(float(np.max(np.abs(g.C[:, 3:, 3:]))) for g in disc.groups)
        eps = np.finfo(float).eps
        self.noise_u = 10 * eps * np.sqrt(ne) * cn * extent / h_min
        self.noise_r = self.noise_u * h_min + 10 * eps * np.sqrt(ne) * cm / h_min

    def update_model(self, model):
        """Re-use this system (its ordering, band and work arrays) for ``model``, a variant of the
        one it was built for with the same mesh, supports, prescribed motions and ties: new section
        values, point masses, loads and damping.  For parameter studies: no re-ordering and no
        re-allocation, only the discretisation's values are computed again."""
        from .mesh import discretize

        old = self.disc
        last = old.model
        same_setup = (model.supports, model.prescribed, model.constraints) == (last.supports, last.prescribed,
                                                                               last.constraints)
        if (same_setup and old.section_sets is not None and identical(model.beams, last.beams)
                and identical(model.points, last.points) and identical(_inertia(model, old), _inertia(last, old))):
            # The mesh (beams and points) and everything else of the Discretization but the
            # sections' stiffness (mass lumping, sections' inertia, point masses, node sets) are
            # this system's to the bit: a Discretization computed anew would differ from the kept
            # one in C alone, which is copied here as _discretization forms it (tests/test_sweep_shortcuts.py)
            for g, sets in zip(old.groups, old.section_sets):
                for sel, name in sets:
                    g.C[sel] = model.section_of(name).C
            old.model = model
            self._bind(model, old, last=last)
            return self
        disc = discretize(model, share_mesh=True)  # read only: its values are copied into this system's
        same = (disc.X.shape == old.X.shape and np.array_equal(disc.X, old.X) and len(disc.groups) == len(old.groups)
                and all(np.array_equal(a.conn, b.conn) for a, b in zip(disc.groups, old.groups)))
        if not same:
            raise ValueError("update_model needs a model with the same mesh (beams, element counts and orders)")
        if not same_setup:
            raise ValueError("update_model needs the same supports, prescribed motions and ties")
        if disc.node_sets.keys() != old.node_sets.keys() or not all(
                np.array_equal(v, old.node_sets[k]) for k, v in disc.node_sets.items()):
            # the supports' and the loads' nodes are found by these names
            raise ValueError("update_model needs the same node sets")
        pm = disc.point_mass if disc.point_mass is not None else np.zeros(disc.n_nodes)
        if not np.array_equal(np.nonzero(pm)[0], self._point_conn[:, 0]):
            raise ValueError("update_model needs point masses on the same nodes")
        # the translational mass (and its factorisation, integrators.initial_accelerations) is kept
        # where the element and point masses are the old ones to the bit (a study of stiffnesses)
        same_mass = (all(np.array_equal(g.Me, h.Me) for g, h in zip(old.groups, disc.groups))
                     and np.array_equal(self._point_Me[:, 0, 0], pm[self._point_conn[:, 0]]))
        for g, h in zip(old.groups, disc.groups):
            g.C[:], g.Me[:] = h.C, h.Me
        old.J_node[:], old.m_node[:], old.rhoA_elem[:] = disc.J_node, disc.m_node, disc.rhoA_elem
        old.w_node_beam.update({k: w.copy() for k, w in disc.w_node_beam.items()})
        self._point_Me[:, 0, 0] = pm[self._point_conn[:, 0]]
        old.point_mass = pm
        old.model = model
        if not same_mass:
            self._mass = self._mass_lu = None
        self._bind(model, old)
        return self

    # ------------------------------------------------------------------------------------------
    def initial_state(self) -> State:
        d = self.disc
        n = d.n_nodes
        q = np.zeros((n, 4))
        q[:, 0] = 1.0
        z = np.zeros((n, 3))
        gauss = [(g.Q0.copy(), g.K0.copy()) for g in d.groups]
        return State(0.0, d.X.copy(), q, z.copy(), z.copy(), z.copy(), z.copy(), gauss)

    def begin(self, want_K=True):
        """Start an assembly: zero the residual; if ``want_K``, mark the tangent stale.  It is not
        zeroed: the element sweep (:meth:`internal`, :meth:`internal_inertia`), which must be the
        tangent's first writer after ``begin``, sets every block at its first writer and adds at
        the others (``_first_writers``), so no block keeps a value of the earlier assembly; every
        other writer calls :meth:`tangent_for_adding`, which zeroes a stale tangent first (an
        assembly without a sweep: :meth:`inertia` alone, the energy-momentum kernels)."""
        self.r[:] = 0.0
        if want_K:
            self._stale = True

    def zero_tangent(self):
        """Zero the tangent: the end nodes' band, the condensed nodes' blocks Kii and the
        condensed couplings."""
        nb, bw, h = self._n_band_nodes, self.block_bandwidth, self._interior_half_band
        self.K[:nb] = 0.0  # all of it when nothing is condensed
        self.K[nb:, bw - h:bw + h + 1] = 0.0  # condensed nodes: their elements' Kii only
        for _, Kbi, Kib, _ in self._condensing:
            Kbi[:] = 0.0
            Kib[:] = 0.0
        self._stale = False

    def tangent_for_adding(self):
        """The couplings per group, for a writer that adds to the tangent; zeroes the tangent
        first if no writer has touched it since :meth:`begin`."""
        if self._stale:
            self.zero_tangent()
        return self.couplings

    def _sweep_first_writers(self, want_K):
        """Per group, the mask of the blocks the element sweep sets (see :meth:`begin`)."""
        if want_K:
            if not self._stale:
                raise RuntimeError("the element sweep must be the first writer of the tangent after begin()")
            self._stale = False
        return self._first_writers

    def finish(self):
        """Ones on the diagonal of fixed DOFs; the ties eliminated (:meth:`eliminate_ties`)."""
        self.tangent_for_adding()
        self.K.reshape(-1)[self._fixed_diagonal] = 1.0
        if self._tie_c.size:
            self.eliminate_ties(1.0)

    def eliminate_ties(self, diagonal: float, K=None, r=None):
        """Eliminate the ties ``u_s = c u_m`` from the assembled ``K`` and ``r`` (the system's, by
        default): ``T^T K T`` and ``T^T r`` with ``u = T u_reduced`` -- a slave's row is added,
        times c, to its master's row, then its column to its master's column -- and the slave DOFs
        left with ``diagonal`` on the diagonal and nothing else, like fixed DOFs; :meth:`solve`
        and :class:`~gebeam.linalg.Factorization` give them their masters' values back.  Vectorised
        over the ties and the band's blocks (the band has room: the slaves' neighbours are the
        masters' too, see ``__init__``)."""
        K = self.K if K is None else K
        r = self.r if r is None else r
        bw, nn = self.block_bandwidth, K.shape[0]
        s, m, c = self._tie_slave, self._tie_master, self._tie_c
        # the blocks no element writes hold the elimination's fill of an earlier assembly (the
        # element sweep sets only its own blocks, see begin): start them from zero
        fi, fj = self._fill_pos
        K[fi, bw + fj - fi] = 0.0
        ps, ks, pm, km = s // 6, s % 6, m // 6, m % 6
        d = np.arange(-bw, bw + 1)[None, :]
        if r is not None:
            np.add.at(r, m, c * r[s])
            r[s] = 0.0
        # rows: row m += c row s (block columns j = ps + d)
        j = ps[:, None] + d
        to = bw + j - pm[:, None]
        ok = (j >= 0) & (j < nn) & (to >= 0) & (to <= 2 * bw)
        src = c[:, None, None] * K[ps[:, None], bw + d, ks[:, None], :]  # (T, 2bw+1, 6)
        t_idx, d_idx = np.nonzero(ok)
        np.add.at(K, (pm[t_idx], to[t_idx, d_idx], km[t_idx]), src[t_idx, d_idx])
        K[ps[:, None], bw + d, ks[:, None], :] = 0.0
        # columns: column m += c column s (block rows i = ps + d)
        i = ps[:, None] + d
        frm, to = bw - d, bw + pm[:, None] - i
        ok = (i >= 0) & (i < nn) & (to >= 0) & (to <= 2 * bw)
        t_idx, d_idx = np.nonzero(ok)
        rows, cols = i[t_idx, d_idx], np.broadcast_to(frm, i.shape)[t_idx, d_idx]
        src = c[t_idx, None] * K[rows, cols, :, ks[t_idx]]  # (k, 6)
        np.add.at(K, (rows, to[t_idx, d_idx], slice(None), km[t_idx]), src)
        K[rows, cols, :, ks[t_idx]] = 0.0
        K[ps, bw, ks, ks] = diagonal

    def expand_ties(self, x):
        """Give the slave DOFs of ``x`` (node order, (n, 6) or (6n, k)) their masters' values."""
        if self._tie_c.size:
            flat = x.reshape(self.ndof, -1)
            flat[self._tie_slave_nodes] = self._tie_c[:, None] * flat[self._tie_master_nodes]
        return x

    def internal(self, state: State, want_K=True, sections=None):
        """Add internal forces (and tangent); return (strain energy, ref_u^2, ref_r^2).  The strain
        energy is kept for :meth:`strain_energy` (the same sum whatever is asked besides it)."""
        e = ru = rr = 0.0
        first = self._sweep_first_writers(want_K)
        for k, g in enumerate(self.disc.groups):
            Qg, Kg = state.gauss[k]
            out = self._empty_sect if sections is None else sections[k]
            de, du, dr, _ = kernels.beam_internal(
                state.x, g.conn, Qg, Kg, g.K0, g.Gamma0, g.N, g.dNds, g.wJ, g.C, self.dof0,
                self.fixed, self.r, self.K, self.block_bandwidth, want_K, out, self._empty_me, self._zero3, 0.0,
                self._Kn, self._no_own, first[k], *self.couplings[k])
            e += de
            ru += du
            rr += dr
        self.last_strain_energy = (e, state, self._updates)
        return e, ru, rr

    def internal_inertia(self, state: State, D, ca, cv, want_K=True):
        """:meth:`internal` and :meth:`inertia` in one sweep over the elements (the same sums);
        returns (ref_u^2, ref_r^2) of the internal and inertial forces together.  The nodal
        rotational inertia goes first: its tangent blocks are only formed, and the sweep adds them
        to the nodes' diagonal blocks as it writes those."""
        mu_v, mu_w = self.damping_coefficients(state.t)
        vec = state.a + mu_v * state.v if mu_v else state.a
        ir = self.rot_inertia(state, D, ca, cv, mu_w, want_K, add_blocks=False)
        ru = rr = iu = 0.0
        first = self._sweep_first_writers(want_K)
        e = 0.0
        for k, g in enumerate(self.disc.groups):
            Qg, Kg = state.gauss[k]
            de, du, dr, di = kernels.beam_internal(
                state.x, g.conn, Qg, Kg, g.K0, g.Gamma0, g.N, g.dNds, g.wJ, g.C, self.dof0,
                self.fixed, self.r, self.K, self.block_bandwidth, want_K, self._empty_sect, g.Me, vec, ca + mu_v * cv,
                self._Kn, self._rot_own[k], first[k], *self.couplings[k])
            e += de
            ru += du
            rr += dr
            iu += di
        self.last_strain_energy = (e, state, self._updates)  # see strain_energy
        mu_k = self.stiffness_damping_coefficient(state.t)
        if mu_k:  # strain-rate damping: its own sweep, so the undamped path is the one above
            _, du, dr = self.strain_rate_damping(state, mu_k, D, cv, 1.0, want_K)
            iu += du
            ir += dr
        if self.frame is not None:  # a rotating frame's centrifugal, Coriolis and gyroscopic terms
            du, dr = self.frame.add_to_assembly(state, want_K, D, cv)
            iu += du
            ir += dr
        if self._loose.size or self._point_conn.size:
            iu += self._nodal_extras(vec, ca + mu_v * cv, want_K)
        return ru + iu, rr + ir

    def strain_rate_damping(self, state: State, mu_k: float, D, cv: float, ck: float, want_K=True):
        """Add the stiffness-proportional (strain-rate) damping forces ``mu_k C (dGamma/dt, dK/dt)``
        at ``state``'s velocities to the residual and, if ``want_K``, their tangent: ``cv`` and
        ``D`` (n, 3, 3) give the velocities' dependence on the increments (``dv = cv du``, ``dW =
        cv D dtheta``), ``ck`` weights the terms of the configuration at held velocities
        (:mod:`gebeam.kernels_damping`).  Returns (dissipated power, ref_u^2, ref_r^2)."""
        n = self.n_nodes
        w, E = np.empty((n, 3)), np.empty((n, 3, 3))
        kernels_damping.node_rates(state.q, state.W, np.ascontiguousarray(D, dtype=float), float(cv), float(ck), w, E)
        couplings = self.tangent_for_adding() if want_K else self.couplings
        power = ru = rr = 0.0
        for k, g in enumerate(self.disc.groups):
            Qg, _ = state.gauss[k]
            p, du, dr = kernels_damping.strain_rate_damping(
                state.x, state.v, w, E, g.conn, Qg, g.N, g.dNds, g.wJ, g.C, float(mu_k), float(cv), float(ck),
                self.dof0, self.fixed, self.r, self.K, self.block_bandwidth, want_K, *couplings[k])
            power += p
            ru += du
            rr += dr
        return power, ru, rr

    def stiffness_damping_forces(self, state: State):
        """The nodal forces and moments (n, 6) of the strain-rate damping at ``state`` (spatial,
        node order; zero on fixed DOFs), or None where it is not active: their work on a step's
        increments is dissipated work (the results' ``damping_work``)."""
        mu_k = self.stiffness_damping_coefficient(state.t)
        if not mu_k:
            return None
        r = self.r.copy()
        self.r[:] = 0.0
        try:
            self.strain_rate_damping(state, mu_k, self._zero_D(), 0.0, 0.0, want_K=False)
            return self.residual_by_node().copy()
        finally:
            self.r[:] = r

    def _nodal_extras(self, vec, coef, want_K):
        """What the element sweep of :meth:`internal_inertia` does not reach: the rotational
        inertia blocks of nodes of no element (formed by :meth:`rot_inertia` in ``_Kn``) and the
        point masses' translational inertia (``r += m vec``, ``K += coef m``)."""
        if want_K and self._loose.size:
            free = ~self.fixed_by_node[self._loose, 3:]
            self.K[self.perm[self._loose], self.block_bandwidth, 3:, 3:] += (
                self._Kn[self._loose] * (free[:, :, None] & free[:, None, :]))
        return self.point_mass_apply(vec, coef, want_K)

    def point_mass_apply(self, vec, coef, want_K=True):
        """The point masses' translational inertia: ``r += m vec`` and ``K += coef m`` at their
        nodes (:func:`gebeam.kernels.mass_apply` on one-node elements)."""
        if not self._point_conn.size:
            return 0.0
        if want_K:
            self.tangent_for_adding()
        return kernels.mass_apply(self._point_conn, self._point_Me, vec, coef, self.dof0, self.fixed, self.r,
                                  self.K, self.block_bandwidth, want_K, self._empty_me, self._empty_me)

    def strain_energy(self, state: State) -> float:
        """The strain energy of ``state``: from the last element sweep of :meth:`internal_inertia`
        or :meth:`internal` where that was of this state in this configuration (a time step's last
        Newton evaluation is of its converged state; the initial accelerations' sweep is of the
        initial state), else from a sweep of its own."""
        e, st, updates = self.last_strain_energy
        if st is state and updates == self._updates:  # no update since that sweep
            return float(e)
        self.begin(want_K=False)
        return float(self.internal(state, want_K=False)[0])

    def rot_inertia(self, state: State, D, ca, cv, mu_w, want_K=True, add_blocks=True):
        """Add the nodal rotational inertia and angular damping (:func:`gebeam.kernels.rot_inertia`);
        returns the squared size of the inertial moments.  With ``add_blocks=False`` the nodes'
        tangent blocks are only formed (in ``_Kn``), for the element sweep to add them
        (:meth:`internal_inertia`)."""
        if want_K and add_blocks:
            self.tangent_for_adding()
        return kernels.rot_inertia(state.q, state.W, state.A, self.disc.J_node, D, ca, cv, mu_w, self.dof0,
                                   self.fixed, self.r, self.K, self.block_bandwidth, want_K, self._Kn, add_blocks)

    def stiffness_damping_coefficient(self, t) -> float:
        """mu_k: the sum of the stiffness-proportional (strain-rate) damping coefficients active at
        time t (``Damping(kind="stiffness")``)."""
        return float(sum(d.mu for d in self._strain_rate_damping if d.active(t))) if self._strain_rate_damping else 0.0

    def damping_coefficients(self, t):
        """(mu_v, mu_w): the linear and angular velocity-damping coefficients active at time t."""
        mu_v = mu_w = 0.0
        for d in self.damping:
            if d.active(t):
                if d.kind == "linear":
                    mu_v += d.mu
                elif d.kind == "angular":
                    mu_w += d.mu
        return mu_v, mu_w

    def external_forces(self, state: State, t: float, factor: float = 1.0):
        """Nodal external forces (n, 6) at time t in the current configuration (spatial); in a
        rotating frame (``frame``) they include the frame's inertial forces (d'Alembert's, minus
        :meth:`gebeam.rotating.RotatingFrame.forces`), so that the work the results report closes
        the energy balance of the relative motion."""
        f = self.f_ext
        f[:] = 0.0
        if self.frame is not None:
            f -= self.frame.forces(state)
        for amp, follower, nodes, F in self.loads:  # a load's nodes are distinct (node sets are)
            s = factor * amp(t)
            if s == 0.0:
                continue
            if follower:
                f[nodes] += self._follower(state, nodes, F, s)
            else:
                f[nodes] += s * F
        return f

    @staticmethod
    def _follower(state: State, nodes, F, s):
        """Follower force and moment (k, 6) at the nodes: s R F0, turning with the section."""
        R = so3.quat_to_matrix(state.q[nodes])
        return s * np.einsum("kij,kaj->kai", R, F.reshape(-1, 2, 3)).reshape(-1, 6)

    def external(self, state: State, t: float, factor: float = 1.0, want_K=True):
        """Subtract external forces from the residual, add the follower-load stiffness (eq. 24);
        return ref_u^2, ref_r^2 of the loads."""
        su = sr = 0.0
        for k, (amp, follower, nodes, F) in enumerate(self.loads):
            s = factor * amp(t)
            if s == 0.0:
                continue
            if not follower:
                idx, F_free, F2u, F2r = self._load_dofs[k]
                self.r[idx] -= s * F_free
                su += s * s * F2u
                sr += s * s * F2r
                continue
            if want_K:
                self.tangent_for_adding()
            du, dr = kernels.follower_loads(nodes, F, s, state.q, self.dof0, self.fixed, self.r, self.K,
                                            self.block_bandwidth, want_K)
            su += du
            sr += dr
        return su, sr

    def inertia(self, state: State, D, ca, cv, want_K=True):
        """Add translational and rotational inertia, velocity and strain-rate damping at time ``state.t``; return
        the squared sizes of the inertial forces and moments (the residual's scale)."""
        mu_v, mu_w = self.damping_coefficients(state.t)
        vec = state.a + mu_v * state.v if mu_v else state.a
        iu = 0.0
        couplings = self.tangent_for_adding() if want_K else self.couplings
        for g, (Kbi, Kib) in zip(self.disc.groups, couplings):
            iu += kernels.mass_apply(g.conn, g.Me, vec, ca + mu_v * cv, self.dof0, self.fixed, self.r,
                                     self.K, self.block_bandwidth, want_K, Kbi, Kib)
        iu += self.point_mass_apply(vec, ca + mu_v * cv, want_K)
        ir = self.rot_inertia(state, D, ca, cv, mu_w, want_K)
        mu_k = self.stiffness_damping_coefficient(state.t)
        if mu_k:
            _, du, dr = self.strain_rate_damping(state, mu_k, D, cv, 1.0, want_K)
            iu += du
            ir += dr
        if self.frame is not None:
            du, dr = self.frame.add_to_assembly(state, want_K, D, cv)
            iu += du
            ir += dr
        return iu, ir

    def solve(self):
        """Solve ``K dx = -r`` (the tangent is consumed); returns dx per node (n, 6)."""
        nb = self.n_band
        dx = np.empty(self.ndof)
        rhs = dx[:nb]
        np.negative(self.r[:nb], out=rhs)
        for conn, Kbi, Kib, z in self._condensing:  # X = Kii^-1 Kib written over Kib
            e = kernels.condense(conn, self.dof0, self.K, self.block_bandwidth, Kbi, Kib, self.r, Kib, z, rhs)
            if e:
                raise np.linalg.LinAlgError(f"singular tangent (interior nodes of element {e - 1})")
        dx[:nb] = self._band_solve(rhs)
        for conn, _, X, z in self._condensing:
            kernels.expand(conn, self.dof0, X, z, dx)
        out = np.take(dx.reshape(-1, 6), self.perm, axis=0)  # node order; 2-5 times faster than [perm]
        return self.expand_ties(out) if self._tie_c.size else out

    @property
    def compact_solve(self):
        """The work arrays of the band solve over the free DOFs alone
        (:func:`gebeam.blockband.solve_compact`): ``(free, A, W, piv, y)``, where some DOFs are
        fixed at every node of the band (a plane model: uz rx ry) and nothing is tied; ``free``
        the k others (0 < k < 6).  Empty arrays otherwise (the 6x6 block LU solves).  The assembly
        leaves the fixed DOFs' rows and columns of the tangent empty with a one on the diagonal
        (the kernels skip them, :meth:`finish` sets the ones), so the compact system (in which a
        DOF fixed at some nodes only is such a row too) and ``x = b`` on the DOFs outside it solve
        the band system.  Made on first use, for the supports the system was built with
        (``compact_lu = False`` before it: the 6x6 block LU always)."""
        if self._compact is None:
            nb, bw = self._n_band_nodes, self.block_bandwidth
            free = np.nonzero(~np.all(self.fixed[:6 * nb].reshape(nb, 6), axis=0))[0]
            if not (self.compact_lu and 0 < free.size < 6 and self._tie_c.size == 0):
                free = np.zeros(0, dtype=np.int64)
            k = free.size
            self._compact = (free.astype(np.int64), np.zeros((nb, 2 * bw + 1, k, k)),
                             np.zeros((nb, 2 * bw + 1, k, k)), np.zeros((nb, k), dtype=np.int64), np.zeros(nb * k))
        return self._compact

    def _band_solve(self, b):
        """Solve the band system of the end nodes' DOFs (the first ``n_band / 6`` block rows of
        ``K``) for the right-hand side b: block LU (:mod:`gebeam.blockband`), over the free DOFs
        alone where every node has the same ones (:attr:`compact_solve`); if its backward error
        is too large, LAPACK's gbsv with partial pivoting on the same matrix (which the block LU
        leaves as it is).  ``block_lu = False`` solves with gbsv alone."""
        bw = self.block_bandwidth
        if self.block_lu:
            x = self._band_x
            free, A, W, piv, y = self.compact_solve
            if free.size:
                eta = blockband.solve_compact(self.K, bw, b, free, A, W, piv, y, x)
            else:
                eta = blockband.solve(self.K, bw, b, self._W, self._piv, x)
            if eta <= blockband.BACKWARD_ERROR:
                return x
            self.pivoted_solves += 1
        ab, kl, ku = blockband.to_lapack(self.K, bw, self._n_band_nodes)
        lub, piv, x, info = lapack.dgbsv(kl, ku, ab, b[:, None], overwrite_ab=True)
        if info != 0:
            raise np.linalg.LinAlgError(f"singular tangent (LAPACK gbsv info={info})")
        return x[:, 0]

    @property
    def node_order(self):
        """For each DOF in node order (``6 node + k``), its position in the system's ordering."""
        return (self.dof0[:, None] + np.arange(6)).reshape(-1)

    def tangent_matrix(self):
        """The assembled tangent (after :meth:`finish`, before :meth:`solve`) as a sparse matrix in
        node order (rows and columns ``6 node + k``), the condensed couplings included."""
        return SystemMatrix(self, self.K, self.couplings).tocsr()

    # ------------------------------------------------------ operators apart (gebeam.linalg)
    def matrix(self) -> SystemMatrix:
        """A copy of the current assembly (after :meth:`finish`) as a :class:`SystemMatrix`."""
        return SystemMatrix.of(self)

    def factor(self) -> Factorization:
        """A factorisation of the current assembly, kept for many solves; the tangent is left as
        it is (:meth:`solve` is the one-shot solve of Newton's iterations, which consumes it)."""
        return SystemMatrix(self, self.K, self.couplings).factor()

    def stiffness(self, state: State, t: float = 0.0, factor: float = 1.0, loads: bool = True,
                  copy: bool = True) -> SystemMatrix:
        """The stiffness ``K = dr/dx`` at ``state`` (velocities and accelerations held): material
        and geometric (the element sweep, eqs. 22-23), the load stiffness of the follower loads at
        ``factor`` times their values at time ``t`` (eq. 24; left out with ``loads=False``) and,
        in a moving state, the turning of the inertial and damping moments with the section
        (``-skew(m)``).  Spatial rotation increments; fixed DOFs: ones on the diagonal.
        ``copy=False``: the system's own assembly, not a copy of it (30 MB at 120,000 DOFs),
        valid until the system's next assembly -- for a caller that combines or factorises it
        before assembling anything else."""
        self.begin()
        self.internal(state)
        if loads:
            self.external(state, t, factor)
        if np.any(state.W) or np.any(state.A):
            mu_w = self.damping_coefficients(state.t)[1]
            self.rot_inertia(state, self._zero_D(), 0.0, 0.0, mu_w)
        mu_k = self.stiffness_damping_coefficient(state.t)
        if mu_k and (np.any(state.v) or np.any(state.W)):  # the strain-rate damping at held velocities
            self.strain_rate_damping(state, mu_k, self._zero_D(), 0.0, 1.0)
        self.finish()
        return self.matrix() if copy else SystemMatrix(self, self.K, self.couplings)

    def load_stiffness(self, state: State, t: float = 0.0, factor: float = 1.0) -> SystemMatrix:
        """The follower loads' part of :meth:`stiffness` alone: ``-factor dq/dx`` (eq. 24)."""
        self.begin()
        self.tangent_for_adding()
        self.external(state, t, factor)
        return self._eliminated()

    def mass(self, state: State) -> SystemMatrix:
        """The mass ``M = dr/d(acceleration)``: the consistent translational mass (``Me (x) 1_3``)
        and the nodal rotational mass ``R J R^T`` (spatial angular accelerations; seed eq. 14).
        Fixed DOFs: zero rows and columns."""
        self.begin()
        for g, (Kbi, Kib) in zip(self.disc.groups, self.tangent_for_adding()):
            kernels.mass_apply(g.conn, g.Me, self._zero_n3(), 1.0, self.dof0, self.fixed, self.r, self.K,
                               self.block_bandwidth, True, Kbi, Kib)
        self.point_mass_apply(self._zero_n3(), 1.0)
        q = state.q
        if np.all(q[:, 0] == 1.0) and not np.any(q[:, 1:]):  # no node turned (the reference): R J R^T = J exactly
            self._add_node_blocks(self.disc.J_node)
        else:
            R = so3.quat_to_matrix(q)
            self._add_node_blocks(R @ self.disc.J_node @ np.swapaxes(R, 1, 2))  # batched (3-operand einsum: 10x slower)
        return self._eliminated()

    def damping_gyroscopic(self, state: State) -> SystemMatrix:
        """The velocity operator ``C = dr/d(velocity)``: velocity damping ``mu_v M`` (seed eq. 25)
        and, per node, the gyroscopic and angular-damping block ``R [skew(W) J - skew(J W) + mu_w
        J] R^T - R J R^T skew(omega)`` of the inertial moment ``R (J A + W x J W + mu_w J W)``
        linearised in spatial rotation increments theta (``dW = R^T theta'``, ``dA = R^T (theta''
        - omega x theta')``), and the strain-rate damping's ``mu_k B^T c B`` (``mu_k`` times the
        material stiffness, :mod:`gebeam.kernels_damping`).  Zero for a beam at rest without
        damping.  Fixed DOFs: zero rows and columns."""
        mu_v, mu_w = self.damping_coefficients(state.t)
        self.begin()
        for g, (Kbi, Kib) in zip(self.disc.groups, self.tangent_for_adding()):
            if mu_v:
                kernels.mass_apply(g.conn, g.Me, self._zero_n3(), mu_v, self.dof0, self.fixed, self.r, self.K,
                                   self.block_bandwidth, True, Kbi, Kib)
        if mu_v:
            self.point_mass_apply(self._zero_n3(), mu_v)
        R = so3.quat_to_matrix(state.q)
        J = self.disc.J_node
        JW = np.einsum("nij,nj->ni", J, state.W)
        inner = so3.skew(state.W) @ J - so3.skew(JW) + mu_w * J
        RJRt = np.einsum("nij,njk,nlk->nil", R, J, R)
        omega = np.einsum("nij,nj->ni", R, state.W)
        self._add_node_blocks(np.einsum("nij,njk,nlk->nil", R, inner, R) - RJRt @ so3.skew(omega))
        mu_k = self.stiffness_damping_coefficient(state.t)
        if mu_k:  # the strain-rate damping's d(forces)/d(v, omega): mu_k times the material stiffness at rest
            self.strain_rate_damping(state, mu_k, np.ascontiguousarray(np.transpose(R, (0, 2, 1))), 1.0, 0.0)
        return self._eliminated()

    def _eliminated(self) -> SystemMatrix:
        """A copy of an assembly without :meth:`finish` (zeros on the fixed DOFs), ties eliminated."""
        if self._tie_c.size:
            self.eliminate_ties(0.0)
        return self.matrix()

    def load_vector(self, state: State, t: float = 0.0) -> np.ndarray:
        """The external loads at time ``t`` for a unit load factor, ``q = -dr/dlambda`` (n, 6) in
        node order: dead and follower (``R F0`` at ``state``), point and distributed loads and
        gravity; zero on fixed DOFs.  With :meth:`load_stiffness` a driver can make the load
        factor an unknown (``r(x, lambda) = f_int(x) - lambda q(x)``)."""
        q = self.external_forces(state, t, 1.0).copy()
        q[self.fixed_by_node] = 0.0
        return q

    def prescribed_rates(self, t: float = 0.0) -> np.ndarray:
        """``d(prescribed value)/dfactor`` (n, 6) in node order at time ``t``: the displacement
        (or the rotation vector, about its fixed axis) that the prescribed motions add per unit
        load factor; zero elsewhere."""
        rates = np.zeros((self.n_nodes, 6))
        for p, nodes in self.prescribed:
            if isinstance(p, PrescribedDisplacement):
                rates[nodes, DOF_NAMES.index(p.dof)] = p.amplitude(t)
            else:
                rates[nodes, 3:] = np.asarray(p.axis) * p.amplitude(t)
        return rates

    def prescribed_load(self, state: State, t: float = 0.0, factor: float = 1.0) -> np.ndarray:
        """The load that moving the prescribed DOFs by :meth:`prescribed_rates` puts on the free
        ones, ``-K_fp dp/dfactor`` (n, 6) in node order (zero on fixed DOFs), K the stiffness at
        ``state`` with the loads at ``factor``: with it, a driver whose load factor also scales
        the prescribed motions solves ``K_ff du = load_vector + prescribed_load`` for the
        response to a unit increase of the factor."""
        rates = self.prescribed_rates(t)
        out = np.zeros((self.n_nodes, 6))
        if not np.any(rates):
            return out
        fixed = self.fixed
        self.fixed = self._supported  # the prescribed DOFs' rows and columns in the tangent
        try:
            self.begin()
            self.internal(state)
            self.external(state, t, factor)
            self.tangent_for_adding()
            A = SystemMatrix(self, self.K, self.couplings).tocsr()
        finally:
            self.fixed = fixed
            self._stale = True  # what the tangent holds is not a normal assembly
        out = -(A @ rates.reshape(-1)).reshape(-1, 6)
        out[self.fixed_by_node] = 0.0
        return out

    def _zero_D(self):
        return np.zeros((self.n_nodes, 3, 3))

    def _zero_n3(self):
        return np.zeros((self.n_nodes, 3))

    def _add_node_blocks(self, B):
        """Add nodal 3x3 blocks (n, 3, 3) to the rotational diagonal blocks, fixed DOFs left out:
        by flat positions in the tangent's storage (kept: one gather and one scatter; the 4-index
        fancy indexing ``K[perm, bw, 3:, 3:] += B`` took three times as long), the fixed DOFs'
        rows and columns of B zeroed."""
        self.tangent_for_adding()
        at = getattr(self, "_node_block_at", None)
        if at is None:
            _, width, d, _ = self.K.shape
            k = np.arange(3, 6)
            at = ((self.perm[:, None, None] * width + self.block_bandwidth) * d + k[:, None]) * d + k[None, :]
            self._node_block_at = at = at.reshape(-1)
        vals = np.array(B, dtype=float).reshape(-1, 3, 3)
        nodes, dofs = np.nonzero(self.fixed_by_node[:, 3:])
        vals[nodes, dofs, :] = 0.0
        vals[nodes, :, dofs] = 0.0
        flat = self.K.reshape(-1)  # a view: the tangent is C-contiguous
        flat[at] += vals.reshape(-1)

    def _to_dofs(self, f):
        out = np.empty(self.ndof)
        out.reshape(-1, 6)[self.perm] = f
        return out

    def residual_by_node(self):
        return self.r.reshape(-1, 6)[self.perm]

    def residual_norms(self):
        """Squared norms of the translational and rotational parts of the residual."""
        rb = self.r.reshape(-1, 6)
        c = np.einsum("ij,ij->j", rb, rb)
        return float(c[0] + c[1] + c[2]), float(c[3] + c[4] + c[5])

    def update(self, state: State, dx):
        """Multiplicative configuration update with nodal increments dx (n, 6)."""
        self._updates += 1
        dx = np.ascontiguousarray(dx)
        kernels.update_nodes(state.x, state.q, dx)
        for k, g in enumerate(self.disc.groups):
            Qg, Kg = state.gauss[k]
            kernels.update_gauss(g.conn, g.N, g.dNds, Qg, Kg, dx)

    def prescribed_increment(self, state: State, t: float, factor: float = 1.0):
        """Nodal increments (n, 6) that bring the prescribed DOFs to ``factor`` times their values
        at time t."""
        dx = np.zeros((self.n_nodes, 6))
        for p, nodes in self.prescribed:
            if isinstance(p, PrescribedDisplacement):
                k = DOF_NAMES.index(p.dof)
                dx[nodes, k] = self.disc.X[nodes, k] + factor * p.amplitude(t) - state.x[nodes, k]
            elif isinstance(p, PrescribedRotation):
                target = so3.quat_from_rotvec(np.asarray(p.axis) * factor * p.amplitude(t))
                rel = so3.quat_mul(target[None, :], so3.quat_conj(state.q[nodes]))
                dx[nodes, 3:] = so3.rotvec_from_quat(rel)
        return dx

    # ---------------------------------------------------------------- derived quantities
    def _nodal_momenta(self, state: State):
        """The nodes' linear momenta ``M v`` (n, 3), read only: the last product is given again for
        the same state and mass with the same velocities to the bit (a stored step's recorder and
        step check both ask; a sparse product costs 20 us on a small mesh)."""
        M = self.mass_matrix
        last = self._momenta
        v = state.v
        if last is not None and last[0] is M and last[1] is state and last[2] == v.tobytes():
            return last[3]
        p = M @ v
        self._momenta = (M, state, v.tobytes(), p)
        return p

    @property
    def mass_matrix(self):
        """The consistent translational mass between nodes (n, n) as a sparse matrix: the mass
        matrix of each direction (M (x) 1_3 over the translational DOFs)."""
        if self._mass is None:
            rows = [np.repeat(g.conn, g.conn.shape[1], axis=1).ravel() for g in self.disc.groups]
            cols = [np.tile(g.conn, (1, g.conn.shape[1])).ravel() for g in self.disc.groups]
            vals = [g.Me.ravel() for g in self.disc.groups]
            rows.append(self._point_conn[:, 0])
            cols.append(self._point_conn[:, 0])
            vals.append(self._point_Me.reshape(-1))
            self._mass = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                    shape=(self.n_nodes, self.n_nodes))
        return self._mass
