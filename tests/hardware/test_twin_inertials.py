"""The twin's dummy bodies are the CAD's: the committed dummy_inertials.json is what the CAD gives
now (regenerate with `python tools/twin_inertials.py`)."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from dummyarm.hardware.massprops import (
    LINK_BODIES,
    body_mass_properties,
    link_mass_properties,
    twin_inertials,
)


def test_committed_twin_inertials_are_the_cads(models):
    committed = json.loads(resources.files("dummyarm.twin").joinpath("dummy_inertials.json").read_text())
    fresh = json.loads(json.dumps(twin_inertials(models)))
    hint = "regenerate: python tools/twin_inertials.py"
    assert committed.keys() == fresh.keys(), hint
    for body in ("humerus", "forearm", "hand"):
        assert committed[body].keys() == fresh[body].keys(), hint
        for old, new in zip(committed[body]["bodies"], fresh[body]["bodies"], strict=True):
            assert old["mass_kg"] == pytest.approx(new["mass_kg"], abs=2e-6), hint
            assert old["centre_mm"] == pytest.approx(new["centre_mm"], abs=2e-3), hint
            assert old["inertia_kg_m2"] == pytest.approx(new["inertia_kg_m2"], abs=2e-9), hint


def test_bodies_add_up_to_their_links(paper):
    model = paper[(300.0, 200.0)]
    for link, bodies in LINK_BODIES.items():
        whole = link_mass_properties(model, link)
        assert whole.mass_kg == pytest.approx(model.link_mass_kg(link), rel=1e-9)
        assert sum(body_mass_properties(model, b).mass_kg for b in bodies) == pytest.approx(whole.mass_kg)
        assert np.all(np.linalg.eigvalsh(whole.inertia_kg_mm2) > 0), link
