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
