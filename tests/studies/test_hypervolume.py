"""Hypervolume against hand-computed cases and a brute-force grid count; IGD+ against its
definition; the properties: monotone under adding points, dominated points add nothing."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from fdc_jax.studies.hypervolume import default_reference, hypervolume, igd_plus

_TOL = 1e-12  # exact arithmetic on small integers


def _grid_count(F, ref, lo, step):
    """Brute force: cells of a regular grid from lo to ref (cell centres) dominated by some point.
    Exact when every coordinate of F lies on the grid."""
    axes = [np.arange(l + step / 2, r, step) for l, r in zip(lo, ref)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(ref))
    hit = np.zeros(len(pts), bool)
    for f in F:
        hit |= np.all(pts >= f, axis=1)
    return hit.sum() * step ** len(ref)


def test_hand_computed():
    assert hypervolume([[1, 1]], [3, 3]) == 4.0
    assert abs(hypervolume([[1, 2], [2, 1]], [3, 3]) - 3.0) < _TOL  # 2 + 2 - 1
    assert abs(hypervolume([[0, 2], [1, 1], [2, 0]], [3, 3]) - 6.0) < _TOL
    assert hypervolume([[1, 1, 1]], [2, 3, 4]) == 6.0
    # two boxes [0,2]x[1,2]x[0,2] and [1,2]x[0,2]x[1,2] against ref 2: 2*1*2 + 1*2*1 - 1*1*1 = 5
    assert abs(hypervolume([[0, 1, 0], [1, 0, 1]], [2, 2, 2]) - 5.0) < _TOL
    assert hypervolume([[0.5]], [2]) == 1.5
    assert hypervolume([[3, 0], [0, 3]], [3, 3]) == 0.0  # on the reference point's faces: nothing
    assert hypervolume([[np.nan, 0], [4, 4]], [3, 3]) == 0.0


@pytest.mark.parametrize("d", [2, 3, 4])
def test_grid_count(d):
    rng = np.random.default_rng(10 + d)
    for _ in range(4):
        F = rng.integers(0, 8, size=(12, d)) / 2.0  # on the half-unit grid
        ref = np.full(d, 4.0)
        assert abs(hypervolume(F, ref) - _grid_count(F, ref, np.zeros(d), 0.5)) < 1e-9


def test_monte_carlo_continuous():
    rng = np.random.default_rng(3)
    F = rng.random((40, 3)) ** 0.5
    F = F / np.linalg.norm(F, axis=1, keepdims=True)  # points on a sphere: a curved front
    ref = np.ones(3) * 1.1
    U = rng.random((400_000, 3)) * ref
    hit = np.zeros(len(U), bool)
    for f in F:
        hit |= np.all(U >= f, axis=1)
    mc = hit.mean() * np.prod(ref)
    se = np.sqrt(hit.mean() * (1 - hit.mean()) / len(U)) * np.prod(ref)
    assert abs(hypervolume(F, ref) - mc) < 4 * se


def test_inclusion_exclusion_small():
    """Against inclusion-exclusion over every subset (exact in any dimension)."""
    rng = np.random.default_rng(7)
    for d in (2, 3):
        F, ref = rng.random((6, d)), np.ones(d)
        total = 0.0
        for k in range(1, len(F) + 1):
            for sub in itertools.combinations(range(len(F)), k):
                total += (-1) ** (k + 1) * np.prod(ref - F[list(sub)].max(axis=0))
        assert abs(hypervolume(F, ref) - total) < 1e-12


points = hnp.arrays(float, st.tuples(st.integers(1, 12), st.just(3)), elements=st.floats(0, 1, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(points, st.lists(st.floats(0, 1), min_size=3, max_size=3))
def test_monotone_and_dominated_adds_nothing(F, p):
    ref = np.full(3, 1.2)
    base = hypervolume(F, ref)
    assert hypervolume(np.vstack([F, p]), ref) >= base - 1e-12
    worse = F[0] + np.abs(np.asarray(p)) * 0.1  # dominated by F[0]
    assert abs(hypervolume(np.vstack([F, worse]), ref) - base) < 1e-12
    assert abs(hypervolume(F[:, :2], ref[:2]) - hypervolume(np.vstack([F[:, :2], F[:1, :2]]), ref[:2])) < 1e-12


def test_igd_plus():
    Z = np.array([[0.0, 1.0], [1.0, 0.0]])
    assert igd_plus(Z, Z) == 0.0
    assert igd_plus([[0.0, 0.0]], Z) == 0.0  # dominates the reference front
    # one point (1, 1): its excess over (0, 1) is (1, 0) and over (1, 0) is (0, 1)
    assert abs(igd_plus([[1.0, 1.0]], Z) - 1.0) < _TOL
    rng = np.random.default_rng(0)
    F, Z = rng.random((7, 3)), rng.random((5, 3))
    ref = np.mean([min(np.linalg.norm(np.maximum(f - z, 0)) for f in F) for z in Z])
    assert abs(igd_plus(F, Z) - ref) < _TOL
    assert igd_plus(F, Z) <= igd_plus(F[:3], Z) + _TOL  # more points: no larger


def test_default_reference_and_bad_ref():
    F = np.array([[1.0, 4.0], [2.0, 2.0], [4.0, 1.0], [5.0, 5.0]])
    np.testing.assert_allclose(default_reference(F), [4.3, 4.3])  # nadir of the front 4 + 0.1 x 3
    np.testing.assert_allclose(default_reference([[2.0, 0.0]]), [2.2, 0.1])
    with pytest.raises(ValueError, match="ref must be 2"):
        hypervolume(F, [1, 2, 3])
    with pytest.raises(ValueError, match="ref must be"):
        hypervolume(F, [1, np.nan])


def test_against_moocore():
    """Against an independent implementation, where the optional package is installed."""
    moocore = pytest.importorskip("moocore")
    rng = np.random.default_rng(11)
    for d in (2, 3, 4):
        F = rng.random((30, d))
        assert hypervolume(F, np.ones(d)) == pytest.approx(float(moocore.hypervolume(F, ref=np.ones(d))), rel=1e-12)
