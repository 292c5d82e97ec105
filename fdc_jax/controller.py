"""The whole FDC step, pure: impedance -> nominal plant -> NRIC -> real plant (Fig. 2(b)).

`fdc_step(nominal, real, gains, config, state, target) -> (state, StepLog)` is written for one
gain set and one target sample; batch it with `jax.vmap`, roll it out with `fdc_jax.rollout`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from fdc_jax.dynamics import robot_terms
from fdc_jax.gains import ControllerConfig, Gains
from fdc_jax.impedance import (explicit_pd_acceleration, joint_damping, pose_error,
                               saturate_spring_force, stable_pd_acceleration)
from fdc_jax.nominal import nominal_plant_step
from fdc_jax.nric import nric_auxiliary_torque, real_plant_step
from fdc_jax.robot import Robot
from fdc_jax.targets import TargetSample


class ControllerState(NamedTuple):
    """State carried from one control period to the next."""

    q: jax.Array  # (nv,) nominal joint angles [rad]
    qd: jax.Array  # (nv,) nominal joint velocities [rad/s]
    qr: jax.Array  # (nv,) real-plant joint angles (a copy of q without NRIC)
    qdr: jax.Array  # (nv,) real-plant joint velocities
    integral: jax.Array  # (nv,) NRIC integral of e_nr [rad s]


class StepLog(NamedTuple):
    """What one step reports. "Judged" is the robot whose motion is scored: real if any, else nominal."""

    q: jax.Array  # (nv,) judged joint angles at the start of the step
    qd: jax.Array  # (nv,) judged joint velocities
    qdd: jax.Array  # (nv,) judged joint accelerations over the step
    q_n: jax.Array  # (nv,) nominal (reference) joint angles
    qd_n: jax.Array  # (nv,)
    qdd_n: jax.Array  # (nv,)
    e_pos: jax.Array  # (3,) judged position error p_des - p [m]
    e_rot: jax.Array  # (3,) judged orientation error log(R_des R^T) [rad]
    det_J: jax.Array  # () det J of the judged robot
    tau: jax.Array  # (nv,) torque applied to the judged robot [N m]
    b: jax.Array  # () selective joint damping [N m s/rad]
    sat: jax.Array  # () spring scale min(1, f_cut/||Ke||) (1 = unsaturated)


def init_state(q0: jax.Array) -> ControllerState:
    """Both robots at rest at q0, NRIC integral zero."""
    z = jnp.zeros_like(q0)
    return ControllerState(q=q0, qd=z, qr=q0, qdr=z, integral=z)


def impedance_acceleration(nominal_terms, gains: Gains, config: ControllerConfig, qd, target):
    """Nominal acceleration from the reshaped impedance (eqs. 10-12 or 22, 16-18).

    Returns (qddot, e, b, s) with e the nominal pose error and s the spring scale.
    """
    e, edot = pose_error(target, nominal_terms, qd)
    if config.joint_damping:
        b = joint_damping(nominal_terms.det_J, gains.b0, gains.a)
    else:
        b = jnp.zeros_like(nominal_terms.det_J)
    f_s, s = saturate_spring_force(gains.K * e, e, gains.f_cut, config.saturation, config.sharpness)
    if config.impedance == "spd":
        qdd, _ = stable_pd_acceleration(nominal_terms, qd, f_s, s * gains.K, gains.D, edot, b, config.dt)
    else:
        qdd, _ = explicit_pd_acceleration(nominal_terms, qd, f_s, gains.D, edot, b)
    ke = jnp.linalg.norm(gains.K * e)
    sat = jnp.where(ke > gains.f_cut, gains.f_cut / jnp.where(ke > 0, ke, 1.0), 1.0)
    return qdd, e, b, sat


def fdc_step(nominal: Robot, real: Robot | None, gains: Gains, config: ControllerConfig,
             state: ControllerState, target: TargetSample) -> tuple[ControllerState, StepLog]:
    """One control period of FDC (Fig. 2(b)); pure, jit- and vmap-able.

    impedance (eqs. 10-12/22, 16-18) -> nominal plant (eq. 5) -> NRIC (eq. 6) -> real plant.
    Without NRIC (config.nric False) the nominal robot is the output, as in the paper's simulations.
    """
    dt = config.dt
    tn = robot_terms(nominal, state.q, state.qd, config.backend)
    qdd, e, b, sat = impedance_acceleration(tn, gains, config, state.qd, target)
    tau_c = tn.M @ qdd + tn.coriolis + tn.gravity  # eq. (9): the nominal control input
    q_next, qd_next = nominal_plant_step(state.q, state.qd, qdd, dt)

    if not config.nric:
        new = ControllerState(q_next, qd_next, q_next, qd_next, state.integral)
        log = StepLog(q=state.q, qd=state.qd, qdd=qdd, q_n=state.q, qd_n=state.qd, qdd_n=qdd,
                      e_pos=e[:3], e_rot=e[3:], det_J=tn.det_J, tau=tau_c, b=b, sat=sat)
        return new, log

    if real is None:
        raise ValueError("config.nric is set but no real plant was given")
    tr = robot_terms(real, state.qr, state.qdr, config.backend)
    e_nr, edot_nr = state.q - state.qr, state.qd - state.qdr
    tau_r = tau_c + nric_auxiliary_torque(e_nr, edot_nr, state.integral, gains.Ka, gains.Kp, gains.Ki)
    qr_next, qdr_next, qdd_r = real_plant_step(real, tr, state.qr, state.qdr, tau_r, dt)
    e_r, _ = pose_error(target, tr, state.qdr)
    new = ControllerState(q_next, qd_next, qr_next, qdr_next, state.integral + dt * e_nr)
    log = StepLog(q=state.qr, qd=state.qdr, qdd=qdd_r, q_n=state.q, qd_n=state.qd, qdd_n=qdd,
                  e_pos=e_r[:3], e_rot=e_r[3:], det_J=tr.det_J, tau=tau_r, b=b, sat=sat)
    return new, log
