"""Robot terms of eq. (1), M(q) qddot + C(q, qdot) qdot + g(q) = tau, over MJX state.

Two backends share one interface, `robot_terms(robot, q, qdot, backend=...)`:

- ``"mjx"``: the MJX stage functions (kinematics -> com_pos -> crb -> com_vel -> rne, plus jac and
  jac_dot). MJX's engine, batched well on GPU.
- ``"chain"``: the same quantities written for a serial hinge chain in plain jnp (forward kinematics,
  composite Jacobians for M, one recursive Newton-Euler pass for C qdot and Jdot qdot, closed-form
  g). It reads the same `mjx.Model` fields, so vmapping over masses, inertias or damping works the
  same. XLA compiles it in seconds and it batches well on CPU, where MJX's generic tree scans do not
  (see benchmarks/RESULTS.md).

``"auto"`` picks ``"chain"`` on CPU and ``"mjx"`` elsewhere.
"""

from __future__ import annotations

from enum import StrEnum

import jax
import jax.numpy as jnp

from fdc_jax.model.chain import chain_terms
from fdc_jax.model.linalg import full_precision, spd_solve
from fdc_jax.model.mjx_terms import mjx_terms
from fdc_jax.model.robot import FRICTION_VELOCITY, Robot, RobotTerms

__all__ = ["BACKENDS", "FRICTION_VELOCITY", "forward_dynamics", "passive_torque", "resolve_backend",
           "robot_terms", "spd_solve"]



class Backend(StrEnum):
    """Where the robot terms come from (`robot_terms`)."""

    AUTO = "auto"  # "chain" on CPU, "mjx" elsewhere
    CHAIN = "chain"
    MJX = "mjx"


BACKENDS: tuple[Backend, ...] = tuple(Backend)


def check_backend(backend: str) -> None:
    """Validate a backend name (the one place it is checked); ValueError naming the choices. Touches
    no device, so configs can be validated before `jax.distributed.initialize`."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend '{backend}': expected one of {', '.join(BACKENDS)}")


def resolve_backend(backend: str) -> str:
    """`check_backend`, then map ``"auto"`` to the backend that is fast on the default JAX platform."""
    check_backend(backend)
    if backend == "auto":
        return "chain" if jax.default_backend() == "cpu" else "mjx"
    return backend


@full_precision
def robot_terms(robot: Robot, q: jax.Array, qdot: jax.Array, backend: str = "auto") -> RobotTerms:
    """All terms of eq. (1) plus pose, Jacobian, Jdot qdot and det J at (q, qdot). Pure; vmappable."""
    backend = resolve_backend(backend)
    return chain_terms(robot, q, qdot) if backend == "chain" else mjx_terms(robot, q, qdot)


def passive_torque(robot: Robot, qdot: jax.Array) -> jax.Array:
    """Joint viscous damping and smooth Coulomb friction, -b qdot - f_c tanh(qdot / v) [N m].

    v is `Robot.friction_velocity` (`FRICTION_VELOCITY`, 0.01 rad/s, unless replaced).
    """
    m = robot.model
    return -m.dof_damping * qdot - m.dof_frictionloss * jnp.tanh(qdot / robot.friction_velocity)


@full_precision
def forward_dynamics(terms: RobotTerms, tau: jax.Array) -> jax.Array:
    """qddot = M^-1 (tau - C qdot - g), eq. (1) solved for the acceleration."""
    return spd_solve(terms.M, tau - terms.coriolis - terms.gravity)
