"""Inverse kinematics of the end-effector pose: damped Newton (Levenberg-Marquardt) on e(q).

The pose error is the one the impedance controller regulates, e = (p_des - p(q), log(R_des R(q)^T)),
and each iteration solves the damped normal equations with the geometric Jacobian J(q),

.. math::

    \\Delta q = J^T (J J^T + \\lambda I)^{-1} e, \\qquad \\lambda = \\lambda_0 \\lVert e \\rVert,

with the step scaled so that no joint moves more than `MAX_STEP` per iteration. The damping shrinks
with the error, so the iteration is Newton's method near a regular solution and still converges
(linearly) onto a singular one, which is what the singular paths of `fdc_jax.sim.trajectories` need.

Everything runs in float64 (under `jax.enable_x64`), whatever the caller's default precision is:
the acceptance test, 1e-9 m and 1e-8 rad, is below float32 resolution. `solve_ik` and `ik_along`
validate and raise in Python; `newton_ik` and `ik_scan` are the pure kernels (one compilation
serves both and every path length).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.model import so3
from fdc_jax.model.chain import site_pose
from fdc_jax.model.home import HOME, home_choice  # noqa: F401 (HOME: the Indy7's, imported from here)
from fdc_jax.model.robot import Robot, cast_model, singularity_measure

POS_TOL = 1e-9  # [m] accepted position residual
ROT_TOL = 1e-8  # [rad] accepted orientation residual
MAX_ITER = 100  # Newton iterations per solve
MAX_STEP = 0.3  # [rad] largest joint change per iteration
DAMPING = 1e-2  # lambda_0 of the damping lambda = lambda_0 |e|
FOLD_BLEND = 1e-2  # [rad] an unconverged solve this close to its prediction keeps the prediction


def home_posture(robot: Robot) -> np.ndarray:
    """The arm's home posture (`fdc_jax.model.home.home_choice`).

    The model's keyframe "home", else `HOME` for a 6-DOF arm (the Indy7's), else the model's
    reference posture qpos0; where that posture is singular (or a default one lies outside the
    joint ranges), the nearest well-conditioned posture inside them (ours).

    Args:
      robot: the arm.

    Returns:
      (nv,) joint angles [rad], NumPy float64.
    """
    return home_choice(robot)[0]


class IKSolution(NamedTuple):
    """A joint posture and its pose residual (NumPy float64)."""

    q: np.ndarray  # (nv,) joint posture [rad]
    err: np.ndarray  # (6,) pose error e = (p_des - p, log(R_des R^T)) at q [m, rad]


def _pose_and_jacobian(robot: Robot, q: jax.Array):
    """Site pose (p, R) and geometric Jacobian (6, nv) in one forward-mode pass."""
    def pose(q):
        return site_pose(robot, q)

    (p, R), (dp, dR) = jax.vmap(lambda t: jax.jvp(pose, (q,), (t,)), out_axes=(None, 0))(
        jnp.eye(q.shape[0], dtype=q.dtype))
    w = so3.vee(dR @ R.T)  # (nv, 3): dR R^T = [a_j]x
    return p, R, jnp.concatenate([dp.T, w.T], axis=0)


def site_jacobian(robot: Robot, q: jax.Array) -> jax.Array:
    """Geometric Jacobian of the site, linear rows first, world frame (forward mode).

    Args:
      robot: the arm.
      q: (nv,) joint angles [rad].

    Returns:
      (6, nv) Jacobian J [m/rad; 1].
    """
    return _pose_and_jacobian(robot, q)[2]


def _error_and_jacobian(robot: Robot, q: jax.Array, p: jax.Array, R: jax.Array):
    p_q, R_q, J = _pose_and_jacobian(robot, q)
    return so3.pose_error(p, R, p_q, R_q), J


def newton_step(q: jax.Array, e: jax.Array, J: jax.Array) -> jax.Array:
    """One damped Newton step q + dq, dq = J^T (J J^T + lambda I)^-1 e with lambda = lambda_0 |e|.

    The step is scaled down to at most MAX_STEP per joint.

    Args:
      q: (nv,) joint angles [rad].
      e: (6,) pose error (p_des - p, log(R_des R^T)) at q [m, rad].
      J: (6, nv) site Jacobian at q.

    Returns:
      (nv,) the next joint angles [rad].
    """
    lam = DAMPING * so3.safe_norm(e)
    dq = J.T @ jnp.linalg.solve(J @ J.T + lam * jnp.eye(6, dtype=q.dtype), e)
    return q + dq * jnp.minimum(1.0, MAX_STEP / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-300))


def _converged(e: jax.Array, scale: float = 1.0) -> jax.Array:
    return (so3.safe_norm(e[:3]) < POS_TOL * scale) & (so3.safe_norm(e[3:]) < ROT_TOL * scale)


def newton_ik(robot: Robot, p: jax.Array, R: jax.Array, q_seed: jax.Array,
              max_iter: int = MAX_ITER) -> tuple[jax.Array, jax.Array]:
    """Damped Newton from `q_seed` to the pose (p, R). Pure; never raises.

    Stops once the residual is a hundredth of the acceptance tolerance or after `max_iter` steps.

    Args:
      robot: the arm.
      p: (3,) target position, world frame [m].
      R: (3, 3) target orientation, world frame.
      q_seed: (nv,) starting joint angles [rad].
      max_iter: most Newton steps.

    Returns:
      (q (nv,) [rad], e(q) (6,) [m, rad]).
    """
    def cond(state):
        _, e, _, i = state
        return (i < max_iter) & ~_converged(e, 1e-2)

    def body(state):
        q, e, J, i = state
        q = newton_step(q, e, J)
        return (q, *_error_and_jacobian(robot, q, p, R), i + 1)

    q, e, _, _ = jax.lax.while_loop(cond, body, (q_seed, *_error_and_jacobian(robot, q_seed, p, R), 0))
    return q, e


def ik_scan(robot: Robot, p: jax.Array, R: jax.Array, history: jax.Array
            ) -> tuple[tuple[jax.Array, jax.Array, jax.Array], jax.Array]:
    """Path-following IK along poses from the last three postures `history`.

    Each solve starts from the quadratic extrapolation 3 q_k - 3 q_{k-1} + q_{k-2} of the previous
    solutions, so the branch stays continuous through folds (the stretched elbow), where the
    previous posture alone lies as close to the other branch. Where a solve does not converge but
    ends within `FOLD_BLEND` of its prediction (a pose rounded just out of reach at a fold), the
    prediction, not the stalled posture, seeds the next pose.

    Args:
      robot: the arm.
      p: (N, 3) target positions [m].
      R: (N, 3, 3) target orientations.
      history: (3, nv) last three postures, newest first [rad].

    Returns:
      ((q (N, nv) [rad], e (N, 6) [m, rad], det J (N,)), history after the last pose (3, nv)).
    """
    def step(hist, pose):
        seed = 3 * hist[0] - 3 * hist[1] + hist[2]
        q, e = newton_ik(robot, pose[0], pose[1], seed)
        # A pose just out of reach (rounding at a fold) stalls on the fold, possibly on the far side;
        # the prediction, if close to it, carries the branch on instead.
        keep = _converged(e) | (jnp.max(jnp.abs(seed - q)) > FOLD_BLEND)
        nxt = jnp.where(keep, q, seed)
        return jnp.stack([nxt, hist[0], hist[1]]), (q, e, singularity_measure(site_jacobian(robot, q)))

    history, out = jax.lax.scan(step, history, (p, R))
    return out, history


_ik_scan_jit = jax.jit(ik_scan)
_SCAN_CHUNK = 256  # poses per compiled `ik_scan` call (one compilation for every path length > 1)


_FLOAT64: dict = {}  # (id(model), x64, default device) -> (model, its float64 cast); an entry keeps its model alive
_FLOAT64_KEPT = 16


def as_float64(robot: Robot) -> Robot:
    """The robot with its model cast to float64 (call under `jax.enable_x64(True)`).

    The cast of a model is made once and reused: the path builders call this per path and per IK
    solve, and each cast would convert every field of the MJX model again.

    Args:
      robot: the arm.

    Returns:
      The float64 `Robot`.
    """
    key = (id(robot.model), bool(jax.config.jax_enable_x64), str(jax.config.jax_default_device))
    hit = _FLOAT64.get(key)
    if hit is None or hit[0] is not robot.model:
        if len(_FLOAT64) >= _FLOAT64_KEPT:
            _FLOAT64.pop(next(iter(_FLOAT64)))
        hit = _FLOAT64[key] = (robot.model, cast_model(robot.model, jnp.float64))
    return dataclasses.replace(robot, model=hit[1])


def solve_ik(robot: Robot, p, R, q_seed=None) -> IKSolution:
    """Joint posture reaching the pose (p, R) from `q_seed`, in float64.

    Args:
      robot: the arm.
      p: (3,) target position, world frame [m].
      R: (3, 3) target orientation, world frame.
      q_seed: (nv,) starting joint angles [rad] (default: `home_posture`).

    Returns:
      `IKSolution` (q (nv,) [rad], err (6,) [m, rad]).

    Raises:
      ValueError: on bad shapes, or if the residual stays above 1e-9 m or 1e-8 rad after `MAX_ITER`
        damped Newton steps (pose out of reach, or a seed far from any solution).
    """
    p, R = np.asarray(p, dtype=np.float64), np.asarray(R, dtype=np.float64)
    if p.shape != (3,) or R.shape != (3, 3):
        raise ValueError(f"solve_ik: expected p (3,) and R (3, 3), got {p.shape} and {R.shape}")
    try:
        q, e, _ = ik_along(robot, p[None], R[None], q_seed)
    except ValueError as exc:
        raise ValueError("solve_ik: " + str(exc).split(": ", 1)[1].replace(" at pose 0 of 1", "")) from None
    return IKSolution(q[0], e[0])


def ik_along(robot: Robot, p, R, q_seed=None, check: bool = True):
    """Warm-started IK along N poses, in float64.

    Each pose starts from the extrapolated previous solutions (`ik_scan`), so the postures form the
    continuous branch through `q_seed`. One compiled kernel serves every N.

    Args:
      robot: the arm.
      p: (N, 3) target positions [m].
      R: (N, 3, 3) target orientations.
      q_seed: (nv,) starting joint angles [rad] (default `home_posture`).
      check: raise at the first pose that does not converge to 1e-9 m / 1e-8 rad.

    Returns:
      NumPy (q (N, nv) [rad], err (N, 6) [m, rad], det J (N,)).

    Raises:
      ValueError: on bad shapes, NaN or inf, or (with `check`) a pose that does not converge.
    """
    p, R = np.asarray(p, dtype=np.float64), np.asarray(R, dtype=np.float64)
    if p.ndim != 2 or p.shape[1:] != (3,) or R.shape != (p.shape[0], 3, 3) or len(p) == 0:
        raise ValueError(f"ik_along: expected p (N, 3) and R (N, 3, 3), got {p.shape} and {R.shape}")
    q_seed = home_posture(robot) if q_seed is None else np.asarray(q_seed, dtype=np.float64)
    if q_seed.shape != (robot.nv,):
        raise ValueError(f"ik_along: q_seed has shape {q_seed.shape}, expected ({robot.nv},)")
    for name, x in (("p", p), ("R", R), ("q_seed", q_seed)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"ik_along: {name} contains NaN or inf")
    n, outs = len(p), []
    chunk = 1 if n == 1 else _SCAN_CHUNK  # a single pose (solve_ik) gets its own kernel, not 255 padded solves
    with jax.enable_x64(True):
        r64 = as_float64(robot)
        history = np.stack([q_seed] * 3)
        for k in range(0, n, chunk):
            pk, Rk = p[k:k + chunk], R[k:k + chunk]
            m = len(pk)
            pad = chunk - m  # repeat the last pose; those solutions are dropped
            pk = np.concatenate([pk, np.repeat(pk[-1:], pad, axis=0)])
            Rk = np.concatenate([Rk, np.repeat(Rk[-1:], pad, axis=0)])
            out, history = _ik_scan_jit(r64, jnp.asarray(pk), jnp.asarray(Rk), jnp.asarray(history))
            history = np.asarray(history)  # a host array again, so every call hits the same cache entry
            outs.append([np.asarray(x)[:m] for x in out])
    q, e, det = (np.concatenate(col) for col in zip(*outs))
    if check:
        bad = (np.linalg.norm(e[:, :3], axis=1) >= POS_TOL) | (np.linalg.norm(e[:, 3:], axis=1) >= ROT_TOL)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ValueError(f"ik_along: no convergence at pose {k} of {n} (residual "
                             f"{np.linalg.norm(e[k, :3]):.2e} m, {np.linalg.norm(e[k, 3:]):.2e} rad)")
    return q, e, det
