"""The plants of Fig. 2: the nominal plant P_n of the forward-dynamics simulation, eq. (5), and
the real plant P that NRIC drives (eq. 1 with joint friction)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax.model.robot import Robot, RobotTerms
from fdc_jax.model.terms import passive_torque, spd_solve


def nominal_plant_step(q: jax.Array, qdot: jax.Array, qddot: jax.Array,
                       dt: float) -> tuple[jax.Array, jax.Array]:
    """Eq. (5), explicit Euler: q_{t+1} = q_t + dt qdot_t, qdot_{t+1} = qdot_t + dt qddot_t.

    Args:
      q: (nv,) nominal joint angles [rad].
      qdot: (nv,) nominal joint velocities [rad/s].
      qddot: (nv,) nominal joint accelerations [rad/s^2].
      dt: control period [s].

    Returns:
      (q_{t+1}, qdot_{t+1}), each (nv,).
    """
    return q + dt * qdot, qdot + dt * qddot


def real_plant_step(robot: Robot, terms: RobotTerms, q: jax.Array, qdot: jax.Array, tau: jax.Array,
                    dt: float) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Advance the real plant one period under torque tau.

    M qddot + C qdot + g = tau + tau_passive(qdot), with tau_passive the joint viscous damping and
    smooth Coulomb friction of `fdc_jax.model.terms.passive_torque`. The passive torque is linearised
    about qdot and taken at the next velocity (as MuJoCo's implicit-damping integrators do): the
    friction's slope f_c / v at rest (150 N m s/rad on the wrist) would make an explicit step
    unstable. Then semi-implicit Euler, MuJoCo's "Euler": qdot += dt qddot; q += dt qdot.

    Args:
      robot: the real plant.
      terms: `RobotTerms` of the real plant at (q, qdot).
      q: (nv,) joint angles [rad].
      qdot: (nv,) joint velocities [rad/s].
      tau: (nv,) applied joint torque [N m].
      dt: control period [s].

    Returns:
      (q_next [rad], qdot_next [rad/s], qddot [rad/s^2]), each (nv,).
    """
    m, v = robot.model, robot.friction_velocity
    slope = m.dof_damping + m.dof_frictionloss / v * (1.0 - jnp.tanh(qdot / v) ** 2)
    A = terms.M + dt * jnp.diag(slope)
    rhs = tau + passive_torque(robot, qdot) - terms.coriolis - terms.gravity
    qdd = spd_solve(A, rhs)
    qdot_next = qdot + dt * qdd
    return q + dt * qdot_next, qdot_next, qdd
