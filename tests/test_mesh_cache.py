"""mesh.discretize keeps the mesh of the last models (their beams and points, to the bit) and computes
only the values of a variant: every array of every built-in example's Discretization, and of variants
with other sections, lumped mass and point masses, equals the one computed from nothing, to the bit,
and each Discretization has arrays of its own."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import gebeam as gb
from gebeam import mesh
from gebeam.examples import EXAMPLES
from gebeam.io.model_file import load_model

CASES = [(name, k) for name, ex in EXAMPLES.items() for k in range(len(ex.cases))]


def _same(a, b, path="disc"):
    """Equal to the bit, field by field (the model itself: the same object)."""
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), path
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, gb.Model):
        assert a is b, path
    elif dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    else:
        assert a == b, (path, a, b)


def _fresh(model):
    mesh._GEOMETRY.clear()
    return mesh.discretize(model)


@pytest.mark.parametrize("name, k", CASES)
def test_cached_mesh_gives_the_discretization_of_a_fresh_one(name, k):
    case = EXAMPLES[name].cases[k]
    model, _ = load_model(case.model_file, list(case.overrides))
    fresh = _fresh(model)
    again = mesh.discretize(model)  # from the cache
    _same(fresh, again)
    assert again.X is not fresh.X and again.groups[0].Q0 is not fresh.groups[0].Q0  # arrays of its own
    again.X[:] = np.nan  # so that a change to one cannot reach the next
    _same(fresh, mesh.discretize(model))


def test_a_variant_with_other_values_on_the_cached_mesh():
    p4 = EXAMPLES["p4_flying_beam"].cases[0].model_file
    base, _ = load_model(p4)
    mesh.discretize(base)  # the mesh is cached
    J = "[1.0, 1.0, 2.0]"
    for sets in (["sections.spaghetti.EI1=250.0", "sections.spaghetti.rhoA=2.5",
                  "sections.spaghetti.rhoI=[1.0, 2.0, 4.0]"],
                 ["lumped_mass=true"],
                 [f"masses=[{{nodes = \"beam.end\", mass = 3.0, J = {J}}}]"]):
        variant, _ = load_model(p4, sets)
        cached = mesh.discretize(variant)
        _same(_fresh(variant), cached)
        mesh.discretize(base)


# ---- the lumping and the node sets as the code before formed them ------------------------------
S1 = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=2, EI2=3, GJ=1, rhoA=1.3, rhoI=(0.1, 0.2, 0.35))
S2 = gb.Section(EA=2e4, GA1=1e4, GA2=1e4, EI1=5, EI2=3, GJ=1, rhoA=0.7,
                rhoI=[[0.3, 0.01, 0], [0.01, 0.2, 0], [0, 0, 0.4]])


def _mixed(order):
    """A tilted line with section ranges (one by name, one by object), an arc (its frames turn), a
    polyline, two element orders, a point mass; lumped mass at order 2."""
    a = gb.Line("a", (0, 0, 0), (1, 0, 0.2), n_elements=6, order=order, section="s1", orientation=(0, 0.6, 0.8),
                section_ranges=[(1, 2, "s2"), (4, 4, S2)])
    b = gb.Arc("b", (1, 0, 0.2), (1, 0.7, 0.2), angle=1.2, normal=(0.3, 0, 1), n_elements=5, order=4 - order,
               section="s1", section_ranges=[(0, 1, "s2")])
    c = gb.Polyline("c", [(1, 0, 0.2), (2, 0, 0.2), (2, 1, 0.5)], n_elements=[2, 3], order=order, section=S1)
    return gb.Model(beams=[a, b, c], sections={"s1": S1, "s2": S2}, supports=[gb.Clamped("a.start")],
                    masses=[gb.PointMass("b.end", mass=0.4, J=(0.1, 0.1, 0.2))], lumped_mass=order == 2,
                    loads=[gb.PointLoad("b.end", force=(0.5, -0.3, 2.0))])


MODELS = [load_model(EXAMPLES[n].cases[k].model_file, list(EXAMPLES[n].cases[k].overrides))[0] for n, k in CASES] + \
    [_mixed(order) for order in (1, 2, 3)]


@pytest.mark.parametrize("model", MODELS)
def test_lumping_and_node_sets_equal_the_formulas_they_replaced(model):
    """disc.J_node, m_node and the beams' node sets against the code before, on the same mesh: the
    rotary inertia of every mass point by the batched matmul (no frame formed once), the lumping
    sums by np.add.at (group by group), the nodes by np.unique; equal to the bit.  And the first
    occurrences of System's band keys against np.unique's."""
    from gebeam.system import System, _first_occurrences

    mesh._GEOMETRY.clear()
    disc = mesh.discretize(model)
    geo = mesh._geometry(model)
    nb = geo["n_beam_nodes"]
    J = np.zeros((nb, 3, 3))
    m = np.zeros(nb)
    for g, h in zip(geo["groups"], disc.groups):
        ne = g["elements"].size
        Jsec = np.empty((ne, 3, 3))
        for sel, name in g["sections"]:
            Jsec[sel] = model.section_of(name).inertia
        Rm, wm = g["Rm"], g["wm"]
        Jsp = (Rm @ Jsec[:, None]) @ np.swapaxes(Rm, -1, -2)
        lump = np.swapaxes(wm[:, :, None] * g["Nm"][None], 1, 2)
        np.add.at(J, g["conn"], (lump @ Jsp.reshape(ne, wm.shape[1], 9)).reshape(ne, -1, 3, 3))
        np.add.at(m, g["conn"], h.Me.sum(axis=2))
    n = disc.n_nodes
    J = np.concatenate([J, np.zeros((n - nb, 3, 3))])
    m = np.concatenate([m, np.zeros(n - nb)])
    for pm in model.masses:
        m[disc.node_sets[pm.nodes]] += pm.mass
        J[disc.node_sets[pm.nodes]] += np.asarray(pm.J)
    assert J.tobytes() == disc.J_node.tobytes() and m.tobytes() == disc.m_node.tobytes()
    for b in model.beams:
        ids = disc.beam_elements[b.name]
        nodes = np.unique(disc.element_nodes.of_range(ids[0], ids[-1]))
        assert nodes.dtype == disc.node_sets[b.name].dtype and np.array_equal(nodes, disc.node_sets[b.name])
    system = System(disc)
    keys = [system.perm[g.conn] for g in disc.groups] + [np.array([[3, -7, 3], [-7, 0, 5]])]
    for k in (keys, keys[-1:], [g.conn for g in disc.groups]):
        flat = np.concatenate([x.reshape(-1) for x in k])
        flags = np.zeros(flat.size, dtype=bool)
        flags[np.unique(flat, return_index=True)[1]] = True
        assert np.array_equal(np.concatenate([f.reshape(-1) for f in _first_occurrences(k)]), flags)
