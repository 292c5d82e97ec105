"""`least_violation_scale` (the duality form) against a NumPy search over every crossing of the
envelope's lines, and its tie rule: the largest minimiser."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.constraint import least_violation_scale

_f = jax.jit(jax.vmap(least_violation_scale))


def _worst(s, c, d, L):
    return np.max(np.abs(c + s[..., None] * d) / L, axis=-1)


def _numpy_crossings(c, d, L, cap):
    """The minimum of max_j |c_j + s d_j| / L_j over [0, cap]: every crossing of two lines and both ends."""
    slope, icpt = np.concatenate([d / L, -d / L]), np.concatenate([c / L, -c / L])
    ds = slope[:, None] - slope[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(ds != 0, (icpt[None, :] - icpt[:, None]) / ds, 0.0).ravel()
    cand = np.clip(np.concatenate([cross, [0.0, cap]]), 0.0, cap)
    return _worst(cand, c, d, L).min()


def test_minimum_matches_every_crossing():
    rng = np.random.default_rng(7)
    n, m = 3000, 12
    L, d, c = rng.uniform(0.5, 2, (n, m)), rng.normal(0, 3, (n, m)), rng.normal(0, 1, (n, m))
    d[:500, :5] = 0.0  # rows the scale cannot move
    c[500:800, 6:], d[500:800, 6:] = c[500:800, :6], d[500:800, :6]  # duplicated rows
    cap = rng.uniform(0.01, 5.0, n)
    s = np.asarray(_f(jnp.asarray(c), jnp.asarray(d), jnp.asarray(L), jnp.asarray(cap)))
    assert np.all((s >= 0) & (s <= cap))
    best = np.array([_numpy_crossings(*x) for x in zip(c, d, L, cap)])
    np.testing.assert_allclose(_worst(s, c, d, L), best, rtol=0, atol=1e-12)


@pytest.mark.parametrize("cap, expected", [(5.0, 2.0), (1.5, 1.5)])
def test_flat_minimum_takes_the_largest_scale(cap, expected):
    """f(s) = max(2, |s|): every s in [0, 2] is a minimiser; the largest inside the cap is taken."""
    c, d, L = jnp.array([[2.0, 0.0]]), jnp.array([[0.0, 1.0]]), jnp.array([[1.0, 1.0]])
    assert float(_f(c, d, L, jnp.array([cap]))[0]) == pytest.approx(expected, abs=1e-12)


def test_rows_the_scale_cannot_move_give_the_cap():
    c, d, L = jnp.array([[0.3, -2.0]]), jnp.zeros((1, 2)), jnp.ones((1, 2))
    assert float(_f(c, d, L, jnp.array([0.7]))[0]) == 0.7
