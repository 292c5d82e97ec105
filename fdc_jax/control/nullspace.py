"""Self-motion of a redundant arm (nv > 6): a damped pull to a rest posture in the null space.

The paper's arm has six joints, so its task impedance fixes every joint motion. With nv > 6 the
task leaves nv - 6 directions free (the self-motion), and nothing in eqs. (10)-(18) acts on them
except the selective joint damping near singularities: they would drift. This module adds the
usual remedy, a joint-space posture torque projected so that it produces no task-space force,

.. math::

    \\tau_0 = -k (q - q_{rest}) - d \\dot q, \\qquad
    \\tau_N = N^T \\tau_0, \\qquad N^T = I - J^T \\bar J^T, \\qquad
    \\bar J = \\bar M^{-1} J^T (J \\bar M^{-1} J^T)^{-1},

with N the dynamically consistent null-space projector (Khatib) of the inertia the stable-PD step
solves with, M_bar of eq. (12). Then J M_bar^-1 tau_N = 0: the term changes no task-space
acceleration of the step, and its task-space force J_bar^T tau_N is zero. Near a singularity
J M_bar^-1 J^T loses rank; it is inverted with a relative Tikhonov floor `NULL_EPS` (at least
`NULL_EPS_ULPS` x the float's epsilon, so that it survives rounding in float32), so the projector
stays bounded there, at an exact singularity too, and the identities hold to O(floor / sigma_min^2).

For nv = 6 the null space is empty (N = 0 up to rounding) and the controller skips the term
statically, so every 6-DOF result is unchanged bit for bit. The rest posture is the start posture
q0 of the rollout (`fdc_jax.control.fdc.init_state`); k and d are static settings of
`ControllerConfig` (``null_stiffness``, ``null_damping``), a regularisation of the self-motion
rather than a gain of the paper.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax.model.terms import spd_solve

NULL_EPS = 1e-12  # relative floor on J M^-1 J^T (times its mean diagonal) before inversion, in float64
NULL_EPS_ULPS = 16  # ... and never under 16 x the dtype's epsilon: in float32 a 1e-12 floor rounds away


def posture_torque(q: jax.Array, qdot: jax.Array, q_rest: jax.Array, k, d) -> jax.Array:
    """tau_0 = -k (q - q_rest) - d qdot [N m], (nv,): a damped spring to the rest posture.

    Args:
      q: (nv,) joint angles [rad].
      qdot: (nv,) joint velocities [rad/s].
      q_rest: (nv,) rest posture [rad].
      k: posture stiffness [N m/rad], () or (nv,).
      d: posture damping [N m s/rad], () or (nv,).

    Returns:
      (nv,) tau_0 [N m].
    """
    return -k * (q - q_rest) - d * qdot


def null_space_projector_T(J: jax.Array, M: jax.Array) -> jax.Array:
    """N^T = I - J^T J_bar^T, J_bar = M^-1 J^T (J M^-1 J^T)^-1, the dynamically consistent projector.

    N^T maps a joint torque to the part of it that causes no task-space acceleration through M
    (J M^-1 N^T = 0) and no task-space force (J_bar^T N^T = 0).

    Args:
      J: (6, nv) task Jacobian.
      M: (nv, nv) joint-space inertia, SPD.

    Returns:
      (nv, nv) N^T.
    """
    MinvJt = spd_solve(M, J.T)  # (nv, 6)
    A = J @ MinvJt  # (6, 6) inverse task-space inertia
    floor = max(NULL_EPS, NULL_EPS_ULPS * float(jnp.finfo(A.dtype).eps)) * jnp.trace(A) / A.shape[0]
    A = A + floor * jnp.eye(A.shape[0], dtype=A.dtype)
    Jbar = MinvJt @ spd_solve(A, jnp.eye(A.shape[0], dtype=A.dtype))  # (nv, 6): A is SPD (plus the floor)
    return jnp.eye(J.shape[1], dtype=J.dtype) - J.T @ Jbar.T


def null_space_torque(J: jax.Array, M: jax.Array, tau0: jax.Array) -> jax.Array:
    """tau_N = N^T tau_0: `tau0` with its task-space part removed (dynamically consistent).

    Args:
      J: (6, nv) task Jacobian.
      M: (nv, nv) joint-space inertia, SPD.
      tau0: (nv,) joint torque [N m].

    Returns:
      (nv,) tau_N [N m].
    """
    return null_space_projector_T(J, M) @ tau0


def has_null_space(J: jax.Array) -> bool:
    """True for a redundant arm (more joints than task dimensions); static, from the shape.

    Args:
      J: (..., 6, nv) task Jacobian.

    Returns:
      A Python bool, nv > 6.
    """
    return J.shape[-1] > J.shape[-2]
