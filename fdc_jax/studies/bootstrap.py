"""Bootstrap intervals of a mean over held-out paths and tuner seeds, for paired comparisons.

A tuner comparison judges each pick on the same held-out paths, so two contestants (or a
contestant and a reference gain set) are compared through the per-path differences
d_sk = J_k(pick of run s) - J_k(reference), one row per tuner seed s and one column per path k.
Their mean over seeds and paths is the paired difference. Its spread has two sources, the draw
of the paths and the draw of the tuners' seeds, so `bootstrap_mean` resamples both: each
resample draws S rows and P columns with replacement, independently (a crossed bootstrap), and
takes the mean of the selected block,

.. math::

    \\bar d^* = \\frac{1}{SP} \\sum_{s, k} c_s c'_k d_{sk},
    \\quad c \\sim \\mathrm{Mult}(S, 1/S), \\; c' \\sim \\mathrm{Mult}(P, 1/P).

The interval is the percentile interval of the resampled means. For additive data
d_sk = u_s + v_k the resampled mean's variance is exactly var0(u) / S + var0(v) / P (variances
with divisor S and P), which is what the tests check, with a 1-D case against
`scipy.stats.bootstrap`. The interval is ours: the paper reports no statistics.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Interval(NamedTuple):
    """A mean and its bootstrap interval."""

    mean: float
    lo: float
    hi: float


def bootstrap_means(x, n_resamples: int = 10_000, seed: int = 0, block: int = 2_000) -> np.ndarray:
    """The means of `n_resamples` crossed bootstrap resamples of x ((P,) paths, or (S, P) seeds x
    paths: rows and columns resampled independently), (n_resamples,).

    Raises:
      ValueError: where x is empty, not finite, of rank above 2, or n_resamples < 1.
    """
    d = np.asarray(x, float)
    if d.ndim not in (1, 2) or d.size == 0:
        raise ValueError(f"x must be a non-empty (paths,) or (seeds, paths) array, got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ValueError("x must be finite (a diverged path has a finite cost in J)")
    if int(n_resamples) < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples}")
    d = np.atleast_2d(d)
    S, P = d.shape
    rng = np.random.default_rng(seed)
    out = []
    for start in range(0, int(n_resamples), block):
        b = min(block, int(n_resamples) - start)
        rows = rng.multinomial(S, np.full(S, 1.0 / S), size=b) / S  # (b, S) weights
        cols = rng.multinomial(P, np.full(P, 1.0 / P), size=b) / P  # (b, P)
        out.append(np.einsum("bs,sp,bp->b", rows, d, cols))
    return np.concatenate(out)


def bootstrap_mean(x, level: float = 0.95, n_resamples: int = 10_000, seed: int = 0) -> Interval:
    """The mean of x ((P,) or (S, P)) and its percentile interval at `level` over crossed
    bootstrap resamples (`bootstrap_means`). For paired differences pass the per-path differences.

    Raises:
      ValueError: where level is not in (0, 1), or x is not valid for `bootstrap_means`.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    means = bootstrap_means(x, n_resamples, seed)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return Interval(float(np.mean(x)), float(lo), float(hi))
