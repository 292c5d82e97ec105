"""The nonlinear robust internal-loop compensator (NRIC, eq. 6) and the real plant it drives."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax.dynamics import FRICTION_VELOCITY, RobotTerms, passive_torque, spd_solve
from fdc_jax.robot import Robot


def nric_auxiliary_torque(e_nr: jax.Array, edot_nr: jax.Array, integral: jax.Array, Ka: jax.Array,
                          Kp: jax.Array, Ki: jax.Array) -> jax.Array:
    """Eq. (6): tau_a = Ka (edot_nr + Kp e_nr + Ki int e_nr), with e_nr = q_n - q_r [N m]."""
    return Ka * (edot_nr + Kp * e_nr + Ki * integral)


def real_plant_step(robot: Robot, terms: RobotTerms, q: jax.Array, qdot: jax.Array, tau: jax.Array,
                    dt: float) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Advance the real plant one period under torque tau; returns (q_next, qdot_next, qddot).

    M qddot + C qdot + g = tau + tau_passive(qdot), with tau_passive the joint viscous damping and
    smooth Coulomb friction of `fdc_jax.dynamics.passive_torque`. The passive torque is linearised
    about qdot and taken at the next velocity (as MuJoCo's implicit-damping integrators do): the
    friction's slope f_c / v at rest (150 N m s/rad on the wrist) would make an explicit step
    unstable. Then semi-implicit Euler, MuJoCo's "Euler": qdot += dt qddot; q += dt qdot.
    """
    m = robot.model
    slope = m.dof_damping + m.dof_frictionloss / FRICTION_VELOCITY * (1.0 - jnp.tanh(qdot / FRICTION_VELOCITY) ** 2)
    A = terms.M + dt * jnp.diag(slope)
    rhs = tau + passive_torque(robot, qdot) - terms.coriolis - terms.gravity
    qdd = spd_solve(A, rhs)
    qdot_next = qdot + dt * qdd
    return q + dt * qdot_next, qdot_next, qdd
