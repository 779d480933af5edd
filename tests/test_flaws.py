"""Pre-cracked grain-boundary facets (grains.flaw_fraction): flaws of one grain facet."""

from __future__ import annotations

import numpy as np
import pytest

from icepd.case import CaseError, case_from_dict
from icepd.model import build_model
from icepd.model.bonds import KIND_GRAIN_BOUNDARY, damage, neighbour_value

POLY = {
    "plate": {"lx": 0.01, "ly": 0.01, "thickness": 0.001},
    "grid": {"nx": 40, "ny": 40},
    "material": {"model": "ice"},
    "grains": {"count": 12, "seed": 3},
    "solver": {"kind": "dynamic", "dt": 1e-9, "steps": 1},
    "bc": [{"type": "fixed", "edge": "bottom"}],
}


def poly_model(**grains):
    data = {**POLY, "grains": {**POLY["grains"], **grains}}
    return build_model(case_from_dict(data))


def facet_state(model):
    """{(a, b): (bonds across, of them removed)} over the grain pairs joined by a geometric bond."""
    lat, b = model.lattice, model.bonds
    out = {}
    for k in range(lat.stencil.size):
        far = neighbour_value(lat, model.grain, k, fill=-1)
        across = b.geometric[k] & (far >= 0) & (far != model.grain)
        for a, c, removed in zip(model.grain[across], far[across], b.precrack_cut[k][across]):
            key = (min(a, c), max(a, c))
            n, r = out.get(key, (0, 0))
            out[key] = (n + 1, r + int(removed))
    return out


def test_flawed_facets_are_whole_facets_of_the_asked_fraction():
    """With flaw_fraction = 0.3 the bonds of round(0.3 n) facets are removed entirely (as pre-crack
    cuts: damage from t = 0 on those grain boundaries only) and every other facet is intact."""
    model = poly_model(flaw_fraction=0.3)
    facets = facet_state(model)
    flawed = [key for key, (n, r) in facets.items() if r > 0]
    assert all(facets[key][1] == facets[key][0] for key in flawed)  # whole facets
    assert len(flawed) == round(0.3 * len(facets))
    cut = model.bonds.precrack_cut
    assert np.all(model.bonds.initial_code[cut] == 0)
    plain = poly_model()
    assert np.all(plain.bonds.kind(plain.bonds.initial_code)[cut] == KIND_GRAIN_BOUNDARY)
    assert damage(model.lattice, model.bonds).max() > 0 and damage(plain.lattice, plain.bonds).max() == 0


def test_flaw_seed_changes_the_choice_and_zero_removes_nothing():
    a, b = poly_model(flaw_fraction=0.3, flaw_seed=1), poly_model(flaw_fraction=0.3, flaw_seed=2)
    assert not np.array_equal(a.bonds.precrack_cut, b.bonds.precrack_cut)
    assert not poly_model(flaw_fraction=0.0).bonds.precrack_cut.any()


@pytest.mark.parametrize("value", [-0.1, 1.0, 2.0])
def test_flaw_fraction_out_of_range_is_refused(value):
    with pytest.raises(CaseError, match=r"grains\.flaw_fraction"):
        case_from_dict({**POLY, "grains": {**POLY["grains"], "flaw_fraction": value}})


def test_flaw_count_cracks_the_longest_facets():
    """grains.flaw_count = 2: the two facets with the most bonds across are removed whole, no other."""
    model = poly_model(flaw_count=2)
    facets = facet_state(model)
    flawed = sorted(key for key, (n, r) in facets.items() if r > 0)
    longest = sorted(sorted(facets, key=lambda key: -facets[key][0])[:2])
    assert flawed == longest
    assert all(facets[key][1] == facets[key][0] for key in flawed)


def test_flaw_count_and_fraction_together_are_refused():
    with pytest.raises(CaseError, match=r"grains\.flaw_count"):
        case_from_dict({**POLY, "grains": {**POLY["grains"], "flaw_count": 1, "flaw_fraction": 0.1}})
