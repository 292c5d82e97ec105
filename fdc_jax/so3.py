"""Rotations: log/exp maps and the orientation error of the task-space impedance.

The pose error of eqs. (2), (10) and (18) is e = (p_des - p, log(R_des R^T)): the rotation vector
that turns the current end-effector frame into the desired one, in world coordinates. Its rate is
(v_des - v, w_des - w), consistent with it to first order (d/dt log(R_des R^T) = w_des - w at zero
error). Both maps here are gradient-safe at zero and keep a finite gradient near pi.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

_SMALL = 1e-6  # [rad] below this the Taylor branches are used


def safe_norm(x: jax.Array, axis: int = -1, eps: float = 0.0) -> jax.Array:
    """||x|| with a finite (zero) gradient at x = 0: the double-`where` trick.

    The gradient is exact wherever ||x|| > 0; at exactly zero it is defined as 0.
    """
    sq = jnp.sum(x * x, axis=axis)
    nonzero = sq > 0
    safe_sq = jnp.where(nonzero, sq, 1.0)
    return jnp.where(nonzero, jnp.sqrt(safe_sq + eps), jnp.sqrt(eps) if eps else 0.0)


def skew(w: jax.Array) -> jax.Array:
    """The cross-product matrix [w]x, with [w]x v = w x v."""
    z = jnp.zeros_like(w[0])
    return jnp.array([[z, -w[2], w[1]], [w[2], z, -w[0]], [-w[1], w[0], z]])


def exp(w: jax.Array) -> jax.Array:
    """Rotation matrix exp([w]x) of a rotation vector w [rad] (Rodrigues)."""
    th2 = jnp.sum(w * w)
    small = th2 < _SMALL**2
    th = jnp.sqrt(jnp.where(small, 1.0, th2))
    a = jnp.where(small, 1.0 - th2 / 6.0, jnp.sin(th) / th)
    b = jnp.where(small, 0.5 - th2 / 24.0, (1.0 - jnp.cos(th)) / jnp.where(small, 1.0, th2))
    K = skew(w)
    return jnp.eye(3, dtype=w.dtype) + a * K + b * (K @ K)


def log(R: jax.Array) -> jax.Array:
    """Rotation vector w with exp([w]x) = R, |w| in [0, pi].

    Three branches, each differentiable where it is used: the Taylor series near 0, the standard
    formula w = theta / (2 sin theta) vee(R - R^T) in between, and near pi the axis recovered from
    the symmetric part (R + I) / 2 = a a^T (the antisymmetric part vanishes there).
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cos = jnp.clip((tr - 1.0) / 2.0, -1.0, 1.0)
    v = jnp.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # 2 sin(th) a
    sin = 0.5 * safe_norm(v)
    th = jnp.arctan2(sin, cos)
    near_zero = th < 1e-4
    near_pi = cos < -0.99
    # Middle branch (and near zero via the series th / sin = 1 + th^2/6).
    ratio = jnp.where(near_zero, 1.0 + th * th / 6.0, th / jnp.where(near_zero | near_pi, 1.0, sin))
    w_mid = 0.5 * ratio * v
    # Near pi: a a^T = (R + I) / 2 (1 - cos), take the column of largest diagonal.
    S = (R + R.T) / 2.0 - cos * jnp.eye(3, dtype=R.dtype)  # = (1 - cos) a a^T
    k = jnp.argmax(jnp.diagonal(S))
    col = S[:, k]
    axis = col / safe_norm(col, eps=1e-30)
    axis = jnp.where(jnp.dot(axis, v) < 0, -axis, axis)  # sign from the antisymmetric part
    w_pi = th * axis
    return jnp.where(near_pi, w_pi, w_mid)


def orientation_error(R_des: jax.Array, R: jax.Array) -> jax.Array:
    """e_rot = log(R_des R^T): the world-frame rotation vector from R to R_des [rad]."""
    return log(R_des @ R.T)
