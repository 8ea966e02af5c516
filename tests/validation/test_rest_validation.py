"""How well rest shapes hold, reduced: a rest-shape rod against Euler-Bernoulli, the elastica and
PyElastica (the full studies are sections 11-13 of ``ddbsc validate``)."""

from __future__ import annotations

import numpy as np
import pytest

from validation import references
from validation.studies import rest_eb, rest_elastica, rest_pyelastica


def test_euler_bernoulli_deflection_and_frequencies():
    e = rest_eb.euler_bernoulli(disks=(8, 16), even_disks=(16,))
    assert e.static_error("greville", 8) < 5e-3 and e.static_error("greville", 16) < 5e-3
    assert e.frequency_error("greville", 16) < 1e-2
    # the first axial mode lies between bending modes 2 and 3; the shapes tell them apart
    assert all(r[7] == [0, 1, 3] for r in e.rows)
    # evenly spaced disks converge slowly: 16 of them miss the 0.5 % target
    assert e.static_error("even", 16) > 5e-3 and e.frequency_error("even", 16) > 1e-2


def test_elastica_reference_is_the_known_one():
    # Tip of the cantilever elastica under P L^2 / EI = 1 and 10 (Bisshopp & Drucker 1945:
    # vertical deflections 0.3017 and 0.8106 L)
    for load, drop in ((1.0, 0.3017), (10.0, 0.8106)):
        sol = references.elastica_reference(load)
        assert -sol.y[3, -1] == pytest.approx(drop, abs=1e-4)
        assert np.hypot(np.diff(sol.y[2]), np.diff(sol.y[3])).sum() == pytest.approx(1.0, 1e-6)


def test_large_deflection_matches_the_elastica():
    r = rest_elastica.elastica(disks=(8, 12, 16), direct_disks=None)
    assert r.error_at(16) < 1e-2
    assert r.angles[10.0] == pytest.approx(81.95, abs=0.05)
    for load in r.loads:
        assert np.all(np.diff(r.errors[load]) < 0), r.errors
        assert r.orders[load] < -2.0


def test_released_rod_against_pyelastica():
    pytest.importorskip("elastica")
    r = rest_pyelastica.pyelastica_comparison(
        elements=(25, 50), disks=12, duration=0.3, settle=1.0, pe_dt=2e-5
    )
    assert r.settled_errors[r.ddbsc_label] < 1e-3
    # the difference is PyElastica's first-order clamp: its error halves with its elements
    assert 0.8 < r.pe_order < 1.3
    assert r.trajectory_difference < 0.03 and r.settled_difference < 0.012
