"""The crossed bootstrap of fdc_jax.studies.bootstrap against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from fdc_jax.studies.bootstrap import bootstrap_mean, bootstrap_means

_MC_TOL = 0.06  # relative: Monte Carlo error of 20,000 resamples' quantiles and spread


def test_paths_only_matches_scipy_percentile_interval():
    x = np.random.default_rng(1).gamma(2.0, 1.5, size=60)  # skewed, so the percentile interval is not symmetric
    ours = bootstrap_mean(x, n_resamples=20_000, seed=2)
    ref = stats.bootstrap((x,), np.mean, n_resamples=20_000, method="percentile", confidence_level=0.95,
                          random_state=np.random.default_rng(3)).confidence_interval
    width = ref.high - ref.low
    assert ours.mean == pytest.approx(x.mean(), rel=1e-12)
    assert abs(ours.lo - ref.low) < _MC_TOL * width and abs(ours.hi - ref.high) < _MC_TOL * width


def test_additive_seeds_and_paths_variance_is_exact():
    rng = np.random.default_rng(4)
    u, v = rng.normal(0.0, 0.5, 40), rng.normal(0.0, 1.0, 200)
    d = 0.3 + u[:, None] + v[None, :]
    means = bootstrap_means(d, n_resamples=20_000, seed=5)
    sd = np.sqrt(u.var() / len(u) + v.var() / len(v))  # var0(u)/S + var0(v)/P, exact for additive data
    assert np.std(means) == pytest.approx(sd, rel=_MC_TOL)
    iv = bootstrap_mean(d, n_resamples=20_000, seed=5)
    assert iv.hi - iv.lo == pytest.approx(2 * stats.norm.ppf(0.975) * sd, rel=_MC_TOL)
    assert iv.lo < d.mean() < iv.hi


def test_seeds_widen_the_interval():
    """Dropping the seed axis (one seed's row) must not be what the interval of several seeds reports."""
    rng = np.random.default_rng(6)
    d = rng.normal(0.0, 2.0, (8, 1))[:, [0] * 50] + rng.normal(0.0, 0.1, (8, 50))
    two = bootstrap_mean(d, n_resamples=5_000)
    one = bootstrap_mean(d.mean(axis=0), n_resamples=5_000)
    assert (two.hi - two.lo) > 5 * (one.hi - one.lo)


def test_constant_differences_give_a_point():
    iv = bootstrap_mean(np.full((3, 7), -0.25), n_resamples=100)
    assert (iv.mean, iv.lo, iv.hi) == pytest.approx((-0.25, -0.25, -0.25), abs=1e-12)


@pytest.mark.parametrize("bad, field", [(np.array([1.0, np.nan]), "finite"), (np.zeros((0,)), "non-empty"),
                                        (np.zeros((2, 2, 2)), "non-empty")])
def test_bad_input_names_the_problem(bad, field):
    with pytest.raises(ValueError, match=field):
        bootstrap_mean(bad)


def test_bad_level():
    with pytest.raises(ValueError, match="level"):
        bootstrap_mean(np.ones(3), level=1.0)
