"""The search for singular postures of any serial arm: Gauss-Newton on sigma_min(J) from seeded starts.

Our addition. A posture q* is singular where the geometric Jacobian loses rank, sigma_min(J(q*)) = 0,
with J the (6, nv) site Jacobian in m and rad (`fdc_jax.model.ik.site_jacobian`). From many seeded
starts inside the joint ranges, a vmapped Gauss-Newton iteration drives sigma = sigma_min(J) to zero.
With (u, v) the singular vectors of sigma, its gradient is

.. math::

    \\frac{\\partial \\sigma}{\\partial q_k} = u^T \\frac{\\partial J}{\\partial q_k} v,
    \\qquad \\Delta q = -\\frac{\\sigma\\, g}{g^T g}

the minimum-norm step that solves the linearised sigma + g . dq = 0: sigma behaves like the
distance to the singular set, so the step lands on it and converges quadratically. Three quarters
of the starts hold a random subset of joints at canonical angles (0, +-90, 180 deg, where the axes of
most arm designs align) and move only the others; they find the isolated, "pure" singularities (the
Indy7's wrist q5 = 0 exists exactly only with q4 = 0). `fdc_jax.model.singularities` groups what is
found into kinds.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.model import ik
from fdc_jax.model.robot import Robot

ITERATIONS = 30  # Gauss-Newton steps per start (quadratic convergence: a few suffice)
MAX_STEP = 0.2  # [rad] largest joint change per step
CONVERGED = 1e-13  # sigma_min at which a start stops moving
SINGULAR_TOL = 1e-9  # sigma_min below which a start has reached a singular posture [m, rad units of J]
PIN_FRACTION = 0.75  # share of starts that hold some joints at canonical angles
CANONICAL = np.pi / 2 * np.arange(-2, 3)  # [rad] 0, +-90, +-180 deg
DESCEND_ROWS = 32  # starts per compiled batch (padded)


def joint_ranges(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The ranges the search draws from: the model's jnt_range where limited, else +-pi.

    A range wider than a turn is cut to [-pi, pi] (every posture of that joint is in it once).

    Args:
      robot: the arm.

    Returns:
      (lo, hi), each (nv,) [rad].
    """
    m = robot.mj_model()
    limited = np.asarray(m.jnt_limited, bool)
    lo = np.where(limited, m.jnt_range[:, 0], -np.pi).astype(np.float64)
    hi = np.where(limited, m.jnt_range[:, 1], np.pi).astype(np.float64)
    wide = hi - lo > 2 * np.pi
    return np.where(wide, -np.pi, lo), np.where(wide, np.pi, hi)


def model_ranges(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The model's joint ranges, -+inf where a joint is unlimited. (lo, hi), each (nv,) [rad]."""
    m = robot.mj_model()
    limited = np.asarray(m.jnt_limited, bool)
    return (np.where(limited, m.jnt_range[:, 0], -np.inf).astype(np.float64),
            np.where(limited, m.jnt_range[:, 1], np.inf).astype(np.float64))


def sigma_min_and_gradient(robot: Robot, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """sigma_min(J(q)) and its gradient g_k = u^T (dJ/dq_k) v (module docstring). Pure; vmappable.

    Exact where sigma_min is simple; at sigma_min = 0 it is a one-sided derivative (the distance-like
    cone), which is what the Gauss-Newton step needs.

    Args:
      robot: the arm.
      q: (nv,) joint angles [rad].

    Returns:
      (sigma (), g (nv,)).
    """
    J = ik.site_jacobian(robot, q)
    dJ = jax.jacfwd(lambda x: ik.site_jacobian(robot, x))(q)  # (6, nv, nv)
    U, S, Vt = jnp.linalg.svd(J, full_matrices=False)
    return S[-1], jnp.einsum("i,ijk,j->k", U[:, -1], dJ, Vt[-1])


def _descend(robot: Robot, q0: jax.Array, free: jax.Array, lo: jax.Array, hi: jax.Array):
    """`ITERATIONS` Gauss-Newton steps on sigma_min from each start, moving only the free joints."""
    def step(q, free):
        s, g = sigma_min_and_gradient(robot, q)
        g = g * free
        dq = jnp.where(s > CONVERGED, -s * g / (g @ g + 1e-300), 0.0)  # no step once there: g may vanish
        dq = dq * jnp.minimum(1.0, MAX_STEP / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-300))
        return jnp.clip(q + dq, lo, hi)

    def body(q, _):
        return jax.vmap(step)(q, free), None

    return jax.lax.scan(body, q0, None, length=ITERATIONS)[0]


_descend_jit = jax.jit(_descend)  # one compilation per arm structure and batch size


def _jacobian_and_rate(robot: Robot, q: jax.Array):
    return ik.site_jacobian(robot, q), jax.jacfwd(lambda x: ik.site_jacobian(robot, x))(q)


_jacobian_and_rate_jit = jax.jit(jax.vmap(_jacobian_and_rate, in_axes=(None, 0)))



def seed_postures(robot: Robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n starts in the joint ranges, deterministic in seed, and which joints each may move.

    A share `PIN_FRACTION` holds each joint with probability 1/2 at the canonical angle nearest its
    draw (inside the range), at least one joint left free; the others move every joint.

    Args:
      robot: the arm.
      n: number of starts.
      seed: the seed.

    Returns:
      (q0 (n, nv) [rad], free (n, nv) 0/1).
    """
    lo, hi = joint_ranges(robot)
    rng = np.random.default_rng([int(seed), 0x51A6])
    q = rng.uniform(lo, hi, (n, robot.nv))
    free = np.ones((n, robot.nv))
    pinned = (rng.random((n, robot.nv)) < 0.5) & (rng.random((n, 1)) < PIN_FRACTION)
    pinned[pinned.all(axis=1), rng.integers(robot.nv)] = False
    cand = np.where((CANONICAL[None] >= lo[:, None]) & (CANONICAL[None] <= hi[:, None]), CANONICAL[None], np.inf)
    near = cand[np.arange(robot.nv)[None], np.argmin(np.abs(cand[None] - q[..., None]), axis=-1)]
    keep = pinned & np.isfinite(near)
    q[keep] = near[keep]
    free[keep] = 0.0
    return q, free


def singular_postures(robot: Robot, n_starts: int = 256, seed: int = 0) -> np.ndarray:
    """The singular postures (sigma_min < `SINGULAR_TOL`) reached from `seed_postures` strictly
    inside the model's joint ranges, float64.

    Args:
      robot: the arm.
      n_starts: number of starts.
      seed: the seed.

    Returns:
      (m, nv) postures [rad], m <= n_starts.
    """
    q = descend(robot, *seed_postures(robot, n_starts, seed))
    lo, hi = model_ranges(robot)
    inside = np.all((q > lo + 1e-9) & (q < hi - 1e-9), axis=1)  # a posture held by a range is not crossable
    return q[(sigma_min(robot, q) < SINGULAR_TOL) & inside]


def descend(robot: Robot, q0, free) -> np.ndarray:
    """Gauss-Newton on sigma_min from each start (module docstring), free joints only, in the ranges.

    Args:
      robot: the arm.
      q0: (n, nv) starts [rad].
      free: (n, nv) 1 where the joint may move, 0 where it is held.

    Returns:
      (n, nv) the postures reached [rad], float64.
    """
    lo, hi = joint_ranges(robot)
    q0, free = np.asarray(q0, np.float64), np.asarray(free, np.float64)
    fn = lambda r, x: (_descend_jit(r, x[:, :robot.nv], x[:, robot.nv:], jnp.asarray(lo), jnp.asarray(hi)),)
    return np.concatenate([_padded(fn, robot, np.hstack([q0[k:k + DESCEND_ROWS], free[k:k + DESCEND_ROWS]]),
                                   DESCEND_ROWS)[0] for k in range(0, len(q0), DESCEND_ROWS)])


def sigma_min(robot: Robot, q) -> np.ndarray:
    """sigma_min(J) at each posture (float64 NumPy). q: (n, nv) [rad]; returns (n,)."""
    return np.linalg.svd(_jacobians(robot, np.asarray(q, np.float64))[0], compute_uv=False)[:, -1]


def _padded(fn, robot: Robot, q: np.ndarray, rows: int = 64):
    """fn(robot64, q) on q padded to a multiple of `rows` (one compilation for every count), float64."""
    n = len(q)
    pad = np.concatenate([q, np.repeat(q[-1:], -n % rows, axis=0)])
    with jax.enable_x64(True):
        out = fn(ik.as_float64(robot), jnp.asarray(pad, dtype=jnp.float64))
    return [np.asarray(x)[:n] for x in out]


def _jacobians(robot: Robot, q: np.ndarray):
    return _padded(_jacobian_and_rate_jit, robot, q)
