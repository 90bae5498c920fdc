"""Discretisation: a :class:`~gebeam.model.Model` turned into node and element arrays, computed once.

Lagrange elements of order p (p + 1 equally spaced nodes) with reduced Gauss integration of the
stiffness (p points, which avoids shear locking) and p + 1 points for the mass.  Every element
keeps its reference section frame Lambda0 at its Gauss points from the exact geometry (straight
line or circular arc), so initially curved beams are represented without approximating the frame.
"""

from __future__ import annotations

import copy
import functools
import pickle
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from . import so3
from .model import Arc, Line, Model, NodeSet, Polyline

__all__ = ["lagrange", "gauss", "Discretization", "ElementGroup", "discretize"]


def gauss(n: int):
    """Gauss-Legendre points and weights on [-1, 1] (copies of the ones computed once per ``n``:
    a parameter study discretises its model once a case)."""
    xi, w = _gauss(int(n))
    return xi.copy(), w.copy()


@functools.lru_cache(maxsize=32)
def _gauss(n):
    return np.polynomial.legendre.leggauss(n)


def lagrange(order: int, xi):
    """Shape functions N (nxi, order+1) and dN/dxi of equally spaced Lagrange nodes on [-1, 1]."""
    xi = np.atleast_1d(np.asarray(xi, float))
    nodes = np.linspace(-1.0, 1.0, order + 1)
    N = np.ones((xi.size, order + 1))
    dN = np.zeros((xi.size, order + 1))
    for a in range(order + 1):
        for b in range(order + 1):
            if b == a:
                continue
            N[:, a] *= (xi - nodes[b]) / (nodes[a] - nodes[b])
        for c in range(order + 1):
            if c == a:
                continue
            term = np.full(xi.size, 1.0 / (nodes[a] - nodes[c]))
            for b in range(order + 1):
                if b not in (a, c):
                    term *= (xi - nodes[b]) / (nodes[a] - nodes[b])
            dN[:, a] += term
    return N, dN


class ElementNodes(Sequence):
    """The node indices of every element, ``element_nodes[e]``, as views of one array (a list of
    ten thousand arrays, made by ``np.split``, cost more than the rest of the mesh)."""

    def __init__(self, nodes, offsets):
        self._nodes, self._offsets = nodes, offsets

    def __len__(self):
        return self._offsets.size - 1

    def __eq__(self, other):
        return (isinstance(other, ElementNodes) and np.array_equal(self._nodes, other._nodes)
                and np.array_equal(self._offsets, other._offsets))

    __hash__ = None

    def of_range(self, first, last):
        """The node indices of the elements ``first..last`` (consecutive), shared nodes repeated."""
        return self._nodes[self._offsets[first]:self._offsets[last + 1]]

    def __getitem__(self, e):
        if isinstance(e, slice):
            return [self[k] for k in range(*e.indices(len(self)))]
        e = range(len(self))[e]  # negative indices; IndexError out of range
        return self._nodes[self._offsets[e]:self._offsets[e + 1]]


@dataclass
class ElementGroup:
    """Elements of one order, with everything the kernels need at their Gauss points."""

    order: int
    conn: np.ndarray  # (ne, nen) global node indices
    elements: np.ndarray  # (ne,) global element indices
    N: np.ndarray  # (nq, nen) shape functions at the stiffness points
    dNds: np.ndarray  # (ne, nq, nen) derivatives in reference arclength
    wJ: np.ndarray  # (ne, nq) weight times jacobian
    Q0: np.ndarray  # (ne, nq, 4) reference section frames at the stiffness points
    K0: np.ndarray  # (ne, nq, 3) reference material curvature
    Gamma0: np.ndarray  # (ne, nq, 3) reference material stretch Lambda0^T X' - E3
    C: np.ndarray  # (ne, 6, 6) section stiffness
    Me: np.ndarray  # (ne, nen, nen) translational element mass (scalar, times I3)
    length: np.ndarray  # (ne,) reference element length

    @property
    def n_elements(self):
        return self.conn.shape[0]


@dataclass
class Discretization:
    """Node and element arrays of a model."""

    X: np.ndarray  # (n, 3) reference node positions
    Q0: np.ndarray  # (n, 4) reference section frame of each node (from its first element)
    groups: list  # of ElementGroup
    node_sets: dict  # name -> node index array
    beam_elements: dict  # beam name -> global element indices
    element_nodes: ElementNodes  # per global element: its node indices
    J_node: np.ndarray  # (n, 3, 3) lumped rotational inertia, global reference axes
    m_node: np.ndarray  # (n,) lumped translational mass (row sums of the consistent mass)
    w_node_beam: dict  # beam name -> (n,) consistent nodal weights int N_I ds
    rhoA_elem: np.ndarray  # (ne,) mass per length per element
    length: float  # characteristic model size (bounding-box diagonal, or total length)
    model: Model = field(repr=False, default=None)
    point_mass: np.ndarray = None  # (n,) masses of PointMass items (translational inertia, lumped)
    # the mesh's key (model's beams and points, pickled; None: unpicklable) and, per element group,
    # its elements by section: (positions in the group, section name or object) -- what
    # System.update_model needs to give a variant on the same mesh its section values alone
    mesh_key: bytes = field(repr=False, default=None)
    section_sets: list = field(repr=False, default=None)

    @property
    def n_nodes(self):
        return self.X.shape[0]

    @property
    def n_elements(self):
        return len(self.element_nodes)

    def nodes(self, name: str) -> np.ndarray:
        """Node indices of the node set ``name``."""
        try:
            return self.node_sets[name]
        except KeyError:
            raise KeyError(
                f"unknown node set {name!r}; defined: {', '.join(sorted(self.node_sets))}"
            ) from None


def _frame(t3, orientation):
    """Quaternion of the section frame (t1, t2, t3) with t1 along orientation, turned normal to t3."""
    t3 = t3 / np.linalg.norm(t3)
    if orientation is None:
        orientation = np.eye(3)[np.argmin(np.abs(t3))]
    o = np.asarray(orientation, float)
    t1 = o - np.dot(o, t3) * t3
    if np.linalg.norm(t1) < 1e-8 * np.linalg.norm(o):
        raise ValueError("the orientation vector is parallel to the beam axis")
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(t3, t1)
    return so3.quat_from_matrix(np.column_stack([t1, t2, t3]))


class _Curve:
    """Exact geometry of one straight segment or arc: position and frame as functions of s."""

    def __init__(self, length, pos, frame, curvature):
        self.length, self.pos, self.frame, self.curvature = length, pos, frame, curvature


def _curves(beam):
    if isinstance(beam, Line):
        pts, nes = [np.array(beam.start), np.array(beam.end)], [beam.n_elements]
    elif isinstance(beam, Polyline):
        pts, nes = [np.array(p) for p in beam.points], beam.segment_elements
    elif isinstance(beam, Arc):
        c, r0, n = np.array(beam.center), np.subtract(beam.start, beam.center), np.array(beam.normal)
        R = np.linalg.norm(r0)
        sgn = np.sign(beam.angle)
        L = abs(beam.angle) * R
        t3 = sgn * np.cross(n, r0 / R)
        q_start = _frame(t3, beam.orientation if beam.orientation is not None else n)

        def pos(s):
            q = so3.quat_from_rotvec(np.outer(sgn * s / R, n))
            return c + so3.rotate(q, r0)

        def frame(s):
            return so3.quat_mul(so3.quat_from_rotvec(np.outer(sgn * s / R, n)), q_start)

        k = sgn * n / R  # spatial curvature, constant

        def curvature(s):
            return so3.rotate(so3.quat_conj(frame(s)), np.broadcast_to(k, (np.size(s), 3)))

        return [(_Curve(L, pos, frame, curvature), beam.n_elements)]
    else:  # pragma: no cover
        raise TypeError(f"unknown beam type {type(beam).__name__}")
    out = []
    for a, b, ne in zip(pts[:-1], pts[1:], nes):
        L = np.linalg.norm(b - a)
        q = _frame((b - a) / L, beam.orientation)

        def pos(s, a=a, b=b, L=L):
            return a + np.outer(np.asarray(s) / L, b - a)

        def frame(s, q=q):
            return np.broadcast_to(q, (np.size(s), 4)).copy()

        def curvature(s):
            return np.zeros((np.size(s), 3))

        out.append((_Curve(L, pos, frame, curvature), ne))
    return out


_GEOMETRY: dict = {}  # the meshes of the last models discretised, by their beams and points (pickled)


def discretize(model: Model, share_mesh: bool = False) -> Discretization:
    """Mesh every beam of ``model``, merge coincident nodes and precompute the element data.

    Vectorised over the elements of each straight segment or arc (a model has few of those).  The
    mesh -- what depends on the beams and points alone: nodes, connectivity, frames, shape
    functions, quadrature weights -- is kept for the last few models, keyed by their beams and
    points to the bit (pickled), so that a variant with other sections, masses, loads or node sets
    (a parameter study's next case) computes only the values; each Discretization has arrays of
    its own (with ``share_mesh``, the mesh's arrays are the kept ones, not copies: for a caller
    that reads them only, :meth:`gebeam.system.System.update_model`)."""
    key = mesh_key(model)
    geo = _GEOMETRY.get(key) if key is not None else None
    if geo is None:
        geo = _geometry(model)
        if key is not None:
            if len(_GEOMETRY) >= 4:
                _GEOMETRY.clear()
            _GEOMETRY[key] = geo
    return _discretization(model, geo if share_mesh else copy.deepcopy(geo), key)


def mesh_key(model: Model):
    """What the mesh of ``model`` depends on, to the bit: its beams and points, pickled (None if
    something in them cannot be pickled)."""
    try:
        return pickle.dumps((model.beams, model.points), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - something unpicklable in a beam: no cache
        return None


def _geometry(model: Model) -> dict:
    """The mesh of ``model``'s beams and points (everything of a Discretization that the sections,
    masses and node sets do not change), with, per element group, the section name of each
    element and the mass quadrature's data."""
    raw_x, raw_q, chunks = [], [], []  # per curve: node coords (ne, nen, 3), frames, element data
    beam_elements = {}
    n_elem = 0
    for beam in model.beams:
        p = beam.order
        first = n_elem
        local = 0
        for curve, ne in _curves(beam):
            s_nodes = np.linspace(0.0, curve.length, ne * p + 1)
            idx = p * np.arange(ne)[:, None] + np.arange(p + 1)[None, :]  # (ne, nen)
            raw_x.append(curve.pos(s_nodes)[idx].reshape(-1, 3))
            raw_q.append(curve.frame(s_nodes)[idx].reshape(-1, 4))
            chunks.append((beam, curve, s_nodes[idx[:, 0]], s_nodes[idx[:, -1]], local + np.arange(ne),
                           n_elem + np.arange(ne)))
            n_elem += ne
            local += ne
        beam_elements[beam.name] = np.arange(first, n_elem, dtype=np.int64)
    nen_elem = np.concatenate([np.full(c[5].size, c[0].order + 1) for c in chunks])
    offs = np.concatenate([[0], np.cumsum(nen_elem)])

    # merge coincident nodes (shared nodes of frames and of consecutive elements): the
    # representative of each cluster of raw nodes within tol is its lowest raw index
    allx = np.concatenate(raw_x)
    allq = np.concatenate(raw_q)
    span = np.ptp(allx, axis=0).max() if allx.shape[0] > 1 else 1.0
    tol = 1e-9 * max(span, 1e-300)
    pairs = cKDTree(allx).query_pairs(tol, output_type="ndarray")
    n_raw = allx.shape[0]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_raw, n_raw))
    _, label = connected_components(graph, directed=False)
    lowest = np.full(label.max() + 1, n_raw)
    np.minimum.at(lowest, label, np.arange(n_raw))
    uniq, node_of_raw = np.unique(lowest[label], return_inverse=True)
    X = allx[uniq]
    Q0n = allq[uniq]
    element_nodes = ElementNodes(node_of_raw, offs)
    n = X.shape[0]

    # element groups by order
    groups = []
    w_node_beam = {b.name: np.zeros(n) for b in model.beams}
    for p in sorted({b.order for b in model.beams}):
        mine = [c for c in chunks if c[0].order == p]
        ids = np.concatenate([c[5] for c in mine])
        conn = node_of_raw[offs[ids][:, None] + np.arange(p + 1)[None, :]]
        xi_k, w_k = gauss(p)
        xi_m, w_m = gauss(p + 1)
        Nk, dNk = lagrange(p, xi_k)
        Nm, dNm = lagrange(p, xi_m)
        ne, nq = ids.size, xi_k.size
        Xe = X[conn]  # (ne, nen, 3)
        dXk = np.einsum("qa,eai->eqi", dNk, Xe)
        Jk = np.linalg.norm(dXk, axis=2)
        Jm = np.linalg.norm(np.einsum("qa,eai->eqi", dNm, Xe), axis=2)
        dNds = dNk[None, :, :] / Jk[:, :, None]
        Q0 = np.empty((ne, nq, 4))
        K0 = np.empty((ne, nq, 3))
        Qm = np.empty((ne, p + 1, 4))
        lengths = np.empty(ne)
        sections = []  # (elements of the group, section name or object)
        k0 = 0
        for beam, curve, s0, s1, local, _ in mine:  # per segment or arc, vectorised over its elements
            k = slice(k0, k0 + s0.size)
            k0 += s0.size
            mid, half = 0.5 * (s0 + s1), 0.5 * (s1 - s0)
            sk = (mid[:, None] + half[:, None] * xi_k[None, :]).reshape(-1)
            sm = (mid[:, None] + half[:, None] * xi_m[None, :]).reshape(-1)
            Q0[k] = curve.frame(sk).reshape(-1, nq, 4)
            K0[k] = curve.curvature(sk).reshape(-1, nq, 3)
            Qm[k] = curve.frame(sm).reshape(-1, p + 1, 4)
            lengths[k] = s1 - s0
            sec_of = np.full(s0.size, -1)
            names = [beam.section]
            for first, last, name in beam.section_ranges:
                names.append(name)
                sec_of[(local >= first) & (local <= last)] = len(names) - 1
            sec_of[sec_of < 0] = 0
            for i, name in enumerate(names):
                sel = np.arange(k.start, k.stop)[sec_of == i]
                if sel.size and sel[-1] - sel[0] + 1 == sel.size:  # consecutive: a slice (cheaper to index)
                    sel = slice(int(sel[0]), int(sel[-1]) + 1)
                sections.append((sel, name))
        wm = w_m[None, :] * Jm  # (ne, nq_m) mass quadrature weights
        Rm = so3.quat_to_matrix(Qm.reshape(-1, 4)).reshape(ne, p + 1, 3, 3)
        # per section entry: the section frame of its mass points where they all have the same one
        # to the bit (a straight segment), else None
        frames = []
        for sel, _ in sections:
            R = Rm[sel]
            frames.append(R[0, 0].copy() if R.size and np.all(R == R[0, 0]) else None)
        wn = np.einsum("eq,qa->ea", wm, Nm)
        for beam in model.beams:
            if beam.order == p:
                sel = np.isin(ids, beam_elements[beam.name])
                np.add.at(w_node_beam[beam.name], conn[sel], wn[sel])
        R0 = so3.quat_to_matrix(Q0)
        Gamma0 = np.einsum("eqji,eqj->eqi", R0, np.einsum("eqa,eai->eqi", dNds, Xe))
        Gamma0[..., 2] -= 1.0
        groups.append(dict(order=p, conn=conn, elements=ids, N=Nk, dNds=np.ascontiguousarray(dNds),
                           wJ=w_k[None, :] * Jk, Q0=Q0, K0=K0, Gamma0=Gamma0, length=lengths, sections=sections,
                           frames=frames, wm=wm, Nm=Nm, Rm=Rm, Me_unit=np.einsum("eq,qa,qb->eab", wm, Nm, Nm)))

    # points: nodes of their own after the beams' nodes, outside every element
    n_beam_nodes = n
    if model.points:
        X = np.vstack([X, [p.position for p in model.points]])
        Q0n = np.vstack([Q0n, np.tile([1.0, 0.0, 0.0, 0.0], (len(model.points), 1))])
        n = X.shape[0]
        w_node_beam = {k: np.concatenate([w, np.zeros(n - n_beam_nodes)]) for k, w in w_node_beam.items()}
    # the lumping's sums onto the nodes as one np.bincount over the groups in turn, the elements and
    # their nodes in order: the sums np.add.at formed, in the same order (so the same to the bit),
    # without its per-entry cost
    conns = [g["conn"] for g in groups]
    m_index = np.concatenate([c.reshape(-1) for c in conns])
    J_index = (9 * m_index[:, None] + np.arange(9)).reshape(-1)
    # each beam's nodes (its elements are consecutive), sorted: a mask of the nodes, not np.unique's sort
    beam_nodes = {}
    for b in model.beams:
        ids = beam_elements[b.name]
        mask = np.zeros(n, dtype=np.bool_)
        mask[element_nodes.of_range(ids[0], ids[-1])] = True
        beam_nodes[b.name] = np.flatnonzero(mask)
    total_length = sum(g["length"].sum() for g in groups)
    size = max(np.linalg.norm(np.ptp(X, axis=0)), total_length / max(len(model.beams), 1))
    return dict(X=X, Q0=Q0n, groups=groups, beam_elements=beam_elements, element_nodes=element_nodes,
                w_node_beam=w_node_beam, n_elem=n_elem, n_beam_nodes=n_beam_nodes, m_index=m_index,
                J_index=J_index, beam_nodes=beam_nodes, size=float(size))


def _discretization(model: Model, geo: dict, key: bytes | None = None) -> Discretization:
    """The Discretization of ``model`` on its mesh ``geo`` (:func:`_geometry`, whose key is ``key``):
    the sections' values, the masses and inertias, the node sets."""
    X, n_beam_nodes, beam_elements, element_nodes = geo["X"], geo["n_beam_nodes"], geo["beam_elements"], \
        geo["element_nodes"]
    rhoA_elem = np.zeros(geo["n_elem"])
    groups, J_lumped, m_lumped = [], [], []
    for g in geo["groups"]:
        p, ids, conn = g["order"], g["elements"], g["conn"]
        ne = ids.size
        C = np.empty((ne, 6, 6))
        rhoA = np.empty(ne)
        Jsec = np.empty((ne, 3, 3))
        for sel, name in g["sections"]:
            sec = model.section_of(name)
            C[sel] = sec.C
            rhoA[sel] = sec.rhoA
            Jsec[sel] = sec.inertia
        rhoA_elem[ids] = rhoA
        wm, Rm = g["wm"], g["Rm"]
        Me = rhoA[:, None, None] * g["Me_unit"]
        # Lambda0 rhoI Lambda0^T per mass point and its lumping sum_q w_q N_a(q) onto the nodes, by
        # batched matmul (3-operand einsums were 2.5 times slower; the same to round-off, 3e-16).
        # Where the mass points of a section's elements share one frame to the bit (a straight
        # segment), the product is formed once: matmul gives each 3x3 of a stack what it gives that
        # 3x3 alone (tests/test_mesh_cache.py), so the same numbers without the stack's products.
        ne, nq = wm.shape
        if all(f is None for f in g["frames"]):
            Jsp = (Rm @ Jsec[:, None]) @ np.swapaxes(Rm, -1, -2)
        else:
            Jsp = np.empty((ne, nq, 3, 3))
            for (sel, _), R0 in zip(g["sections"], g["frames"]):
                if R0 is None:
                    Rs = Rm[sel]
                    Jsp[sel] = (Rs @ Jsec[sel][:, None]) @ np.swapaxes(Rs, -1, -2)
                elif Jsec[sel].size:
                    Jsp[sel] = (R0 @ Jsec[sel][0]) @ R0.T
        lump = np.swapaxes(wm[:, :, None] * g["Nm"][None], 1, 2)  # (ne, p + 1, nq): w_q N_a(q)
        J_lumped.append((lump @ Jsp.reshape(ne, nq, 9)).reshape(-1))
        if model.lumped_mass:
            Me = np.einsum("ea,ab->eab", Me.sum(axis=2), np.eye(p + 1))
        m_lumped.append(Me.sum(axis=2).reshape(-1))
        groups.append(ElementGroup(
            order=p, conn=conn, elements=ids, N=g["N"], dNds=g["dNds"], wJ=g["wJ"], Q0=g["Q0"], K0=g["K0"],
            Gamma0=g["Gamma0"], C=C, Me=Me, length=g["length"]))
    n = X.shape[0]
    # the points' nodes (after the beams') get no element's inertia
    J_node = np.bincount(geo["J_index"], np.concatenate(J_lumped), minlength=9 * n).reshape(n, 3, 3)
    m_node = np.bincount(geo["m_index"], np.concatenate(m_lumped), minlength=n)
    Q0n, w_node_beam = geo["Q0"], geo["w_node_beam"]

    # node sets
    sets = {"all": np.arange(n)}
    for k, p in enumerate(model.points):
        if p.name in sets or any(p.name == b.name for b in model.beams):
            raise ValueError(f"point name {p.name!r} is used twice")
        sets[p.name] = np.array([n_beam_nodes + k])
    for beam in model.beams:
        ids = beam_elements[beam.name]
        sets[beam.name] = geo["beam_nodes"][beam.name]
        sets[beam.name + ".start"] = np.array([element_nodes[ids[0]][0]])
        sets[beam.name + ".end"] = np.array([element_nodes[ids[-1]][-1]])
    if len(model.beams) == 1:
        b = model.beams[0].name
        sets.setdefault("start", sets[b + ".start"])
        sets.setdefault("end", sets[b + ".end"])
    for ns in model.node_sets:
        if not isinstance(ns, NodeSet):
            raise TypeError("node_sets must hold NodeSet objects")
        if ns.name in sets:
            raise ValueError(f"node set {ns.name!r} is defined twice")
        if ns.nodes is not None:
            idx = np.asarray(ns.nodes, dtype=np.int64).reshape(-1)
            if idx.size == 0 or idx.min() < 0 or idx.max() >= n:
                raise ValueError(f"node set {ns.name!r}: node indices must lie in [0, {n - 1}]")
        else:
            pts = np.asarray(ns.near, float).reshape(-1, 3)
            idx = cKDTree(X).query(pts)[1].astype(np.int64)
        sets[ns.name] = np.unique(idx)

    # point masses: their rotational inertia joins the nodes' (the rotational inertia kernel), their
    # mass the nodes' lumped mass (gravity) and the point mass array (the translational inertia)
    point_mass = np.zeros(n)
    for pm in model.masses:
        try:
            idx = sets[pm.nodes]
        except KeyError:
            raise KeyError(f"point mass on unknown node set {pm.nodes!r}; defined: {', '.join(sorted(sets))}") from None
        point_mass[idx] += pm.mass
        m_node[idx] += pm.mass
        J_node[idx] += np.asarray(pm.J)
    return Discretization(
        X=X, Q0=Q0n, groups=groups, node_sets=sets, beam_elements=beam_elements,
        element_nodes=element_nodes, J_node=J_node, m_node=m_node, w_node_beam=w_node_beam,
        rhoA_elem=rhoA_elem, length=geo["size"], model=model, point_mass=point_mass, mesh_key=key,
        section_sets=[g["sections"] for g in geo["groups"]])
