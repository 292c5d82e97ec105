"""Hypervolume and IGD+ of a set of objective vectors, every objective minimised.

The hypervolume of F against a reference point r is the Lebesgue measure of the region that F
dominates and that dominates r:

.. math::

    HV(F; r) = \\lambda\\Big(\\bigcup_{f \\in F} [f_1, r_1] \\times \\dots \\times [f_d, r_d]\\Big),

counting only points with f < r in every objective. It is exact here: in 2-D by one sort and a
sweep (O(n log n)); in d >= 3 by slicing along the last objective (HSO, Zitzler 2001 / While et
al. 2006): between consecutive levels z_k < z_{k+1} of the points sorted by it, the slab's volume
is (z_{k+1} - z_k) times the (d-1)-D hypervolume of the points at or below z_k, O(n^{d-1} log n).
HV grows (weakly) when a point is added and a dominated point adds nothing.

IGD+ (Ishibuchi et al. 2015) of F against a reference front Z is

.. math::

    IGD^+(F; Z) = \\frac{1}{|Z|} \\sum_{z \\in Z} \\min_{f \\in F} \\lVert \\max(f - z, 0) \\rVert_2,

0 when F weakly dominates every point of Z; it is weakly Pareto compliant.
"""

from __future__ import annotations

import numpy as np

from fdc_jax.studies.pareto import as_points, nondominated

REF_MARGIN = 0.1  # the default reference point: the front's nadir + 10 % of its range per objective


def _check_ref(ref, d: int) -> np.ndarray:
    ref = np.asarray(ref, dtype=float).reshape(-1)
    if ref.shape != (d,) or not np.all(np.isfinite(ref)):
        raise ValueError(f"ref must be {d} finite numbers (one per objective), got {ref.tolist()}")
    return ref


def _hv2(P: np.ndarray, ref: np.ndarray) -> float:
    """2-D hypervolume of points P (n, 2), all strictly below ref: one sweep along x."""
    P = P[np.lexsort((P[:, 1], P[:, 0]))]
    vol, y = 0.0, ref[1]
    for x_i, y_i in P:
        if y_i < y:
            vol += (ref[0] - x_i) * (y - y_i)
            y = y_i
    return vol


def _hv(P: np.ndarray, ref: np.ndarray) -> float:
    d = P.shape[1]
    if len(P) == 0:
        return 0.0
    if d == 1:
        return float(ref[0] - P[:, 0].min())
    if d == 2:
        return _hv2(P, ref)
    P = P[np.argsort(P[:, -1], kind="stable")]
    z = np.append(P[:, -1], ref[-1])
    vol = 0.0
    for k in range(len(P)):
        if z[k + 1] > z[k]:
            below = P[: k + 1, :-1]
            vol += (z[k + 1] - z[k]) * _hv(below[nondominated(below)], ref[:-1])
    return vol


def hypervolume(F, ref) -> float:
    """HV(F; ref) of the module docstring, exact; rows with a NaN or not below ref count nothing.

    Args:
      F: (n, d) objective values, minimised.
      ref: (d,) the reference point.

    Returns:
      The hypervolume (in the product of the objectives' units).
    """
    F = as_points(F)
    ref = _check_ref(ref, F.shape[1])
    P = F[np.all(np.isfinite(F), axis=1) & np.all(F < ref, axis=1)]
    return float(_hv(P[nondominated(P)], ref)) if len(P) else 0.0


def igd_plus(F, Z) -> float:
    """IGD+(F; Z) of the module docstring (F's rows with a NaN are left out; inf if none is left).

    Args:
      F: (n, d) the front judged.
      Z: (m, d) the reference front.
    """
    F, Z = as_points(F), as_points(Z, "reference front")
    if F.shape[1] != Z.shape[1]:
        raise ValueError(f"reference front has {Z.shape[1]} objectives, the front {F.shape[1]}")
    F = F[np.all(np.isfinite(F), axis=1)]
    if not len(F) or not len(Z):
        return float("inf")
    gap = np.maximum(F[None, :, :] - Z[:, None, :], 0.0)  # (m, n, d)
    return float(np.mean(np.min(np.sqrt(np.sum(gap**2, axis=-1)), axis=1)))


def default_reference(F, margin: float = REF_MARGIN) -> np.ndarray:
    """The reference point of the default rule: nadir + margin x (nadir - ideal) per objective.

    Ideal and nadir are the per-objective minimum and maximum over the non-dominated rows of F, so
    every front point adds volume (its extreme points a strip `margin` of the range wide). An
    objective with no range gets margin x max(|nadir|, 1). The rule depends on F: fronts to be
    compared need one common point (for example this rule on the dense reference front).
    """
    F = as_points(F)
    P = F[nondominated(F)]
    if not len(P):
        raise ValueError("no finite points to place a reference point by")
    ideal, nadir = P.min(axis=0), P.max(axis=0)
    span = nadir - ideal
    span = np.where(span > 0, span, np.maximum(np.abs(nadir), 1.0))
    return nadir + margin * span
