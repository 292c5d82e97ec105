"""Pareto dominance on rows of objectives, every objective minimised.

A point f dominates g when f_i <= g_i for every objective i and f != g. The non-dominated set of
a finite set F is { f in F : no g in F dominates f }; of equal points one is kept (the first).
"""

from __future__ import annotations

import numpy as np


def as_points(F, what: str = "points") -> np.ndarray:
    """F as a float (n, d) array, d >= 1; a ValueError naming `what` for any other shape."""
    F = np.asarray(F, dtype=float)
    if F.ndim == 1:
        F = F[:, None]
    if F.ndim != 2 or F.shape[1] < 1:
        raise ValueError(f"{what} must be an (n, d) array of objective values, got shape {F.shape}")
    return F


def nondominated(F) -> np.ndarray:
    """Mask (n,) of the non-dominated rows of F (n, d); rows with a NaN are never in it.

    Rows are visited in lexicographic order: a point that dominates another (or equals it) comes
    first in that order, so one pass against the front found so far decides each row. Cost
    O(n log n + n m d) for a front of m points.
    """
    F = as_points(F)
    mask = np.zeros(len(F), dtype=bool)
    ok = np.flatnonzero(np.all(np.isfinite(F), axis=1))
    if not len(ok):
        return mask
    order = ok[np.lexsort(F[ok].T[::-1])]  # by the first objective, ties by the second, ...
    front = np.empty((0, F.shape[1]))
    for i in order:
        if not np.any(np.all(front <= F[i], axis=1)):  # weakly dominated (or equal): out
            mask[i] = True
            front = np.vstack([front, F[i]])
    return mask


def dominates(f, g) -> bool:
    """Whether f dominates g (f <= g everywhere and f != g)."""
    f, g = np.asarray(f, dtype=float), np.asarray(g, dtype=float)
    return bool(np.all(f <= g) and np.any(f < g))
