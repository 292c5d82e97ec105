"""Pareto filtering against the O(n^2) definition, with ties, NaNs and any dimension."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from fdc_jax.studies.pareto import dominates, nondominated


def _reference_mask(F: np.ndarray) -> np.ndarray:
    """O(n^2): a row is in when finite, no row dominates it, and no earlier row equals it."""
    n = len(F)
    fin = np.all(np.isfinite(F), axis=1)
    out = np.zeros(n, bool)
    for i in range(n):
        if not fin[i]:
            continue
        le = np.all(F[fin] <= F[i], axis=1)
        lt = np.any(F[fin] < F[i], axis=1)
        dup_before = np.any(np.all(F[:i][fin[:i]] == F[i], axis=1))
        out[i] = not np.any(le & lt) and not dup_before
    return out


@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_matches_the_definition(d):
    rng = np.random.default_rng(d)
    for _ in range(5):
        F = rng.integers(0, 6, size=(80, d)).astype(float)  # many ties and duplicates
        F[rng.random(80) < 0.05, 0] = np.nan
        np.testing.assert_array_equal(nondominated(F), _reference_mask(F))


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(float, st.tuples(st.integers(1, 25), st.integers(2, 3)),
                  elements=st.floats(-5, 5, allow_nan=False).map(lambda x: round(x, 1))))
def test_property_definition(F):
    m = nondominated(F)
    np.testing.assert_array_equal(m, _reference_mask(F))
    P = F[m]
    assert not any(dominates(p, q) for p in P for q in P)  # the front is mutually non-dominated


def test_dominates_and_bad_shape():
    assert dominates([1, 2], [1, 3]) and not dominates([1, 2], [1, 2]) and not dominates([0, 3], [1, 2])
    assert not nondominated(np.full((3, 2), np.nan)).any()
    with pytest.raises(ValueError, match="points"):
        nondominated(np.zeros((2, 2, 2)))
