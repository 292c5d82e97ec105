"""The whole FDC step, pure: impedance -> nominal plant -> NRIC -> real plant (Fig. 2(b)).

`fdc_step(nominal, real, gains, config, state, target) -> (state, StepLog)` is written for one
gain set and one target sample; `fdc(nominal, real, gains, config)` packs it as a `Controller`
for `fdc_jax.sim.rollout.simulate`; batch either with `jax.vmap`.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from fdc_jax.control.config import (CONSTRAINT_SATURATIONS, ControllerConfig, DampingForm, Governor, Impedance,
                                    Saturation, Start, require_limits)
from fdc_jax.control.constraint import constraint_spring_scale, joint_limit_rows
from fdc_jax.control.controller import Controller, StepLog
from fdc_jax.control.gains import TASK_DIM, Gains
from fdc_jax.control.governor import govern, governed_share
from fdc_jax.control.governor_limits import check_range_torque_limits, narrow_to_range, torque_finish
from fdc_jax.control.impedance import (explicit_pd_acceleration, pose_error, stable_pd_acceleration,
                                       stable_pd_affine)
from fdc_jax.control.limits import Limits
from fdc_jax.control.nric import follow_reference, held_integral
from fdc_jax.control.nullspace import has_null_space, posture_torque
from fdc_jax.control.plants import nominal_plant_step
from fdc_jax.control.reshaping import applied_spring_scale, f_cut_schedule, joint_damping, saturate_spring_force
from fdc_jax.control.targets import TargetSample
from fdc_jax.model import so3
from fdc_jax.model.robot import Robot, RobotTerms
from fdc_jax.model.linalg import full_precision
from fdc_jax.model.terms import robot_terms


class ControllerState(NamedTuple):
    """State carried from one control period to the next."""

    q: jax.Array  # (nv,) nominal joint angles [rad]
    qd: jax.Array  # (nv,) nominal joint velocities [rad/s]
    qr: jax.Array  # (nv,) real-plant joint angles (a copy of q without NRIC)
    qdr: jax.Array  # (nv,) real-plant joint velocities
    integral: jax.Array  # (nv,) NRIC integral of e_nr [rad s]
    q_rest: jax.Array | None = None  # (nv,) rest posture of the null-space term (nv > 6), else None
    qdd_prev: jax.Array | None = None  # (nv,) last governed acceleration (governor "jerk"), else None


def init_state(q0: jax.Array) -> ControllerState:
    """Both robots at rest at q0, NRIC integral zero; a redundant arm (nv > 6) also rests at q0.

    For nv = 6 `q_rest` is None (an empty pytree node), so the state, the compiled program and
    every result are those of the paper's 6-DOF controller.
    """
    z = jnp.zeros_like(q0)
    q_rest = q0 if q0.shape[-1] > TASK_DIM else None
    return ControllerState(q=q0, qd=z, qr=q0, qdr=z, integral=z, q_rest=q_rest)


def impedance_acceleration(nominal_terms: RobotTerms, gains: Gains, config: ControllerConfig,
                           qd: jax.Array, target: TargetSample, q: jax.Array | None = None,
                           q_rest: jax.Array | None = None, limits: Limits | None = None):
    """Nominal acceleration from the reshaped impedance (eqs. 10-12 or 22, 16-18).

    A redundant arm (given `q` and its rest posture `q_rest`) adds the null-space posture torque of
    `fdc_jax.control.nullspace`, which changes no task-space acceleration.

    Args:
      nominal_terms: `RobotTerms` of the nominal plant at (q, qd).
      gains: the gain set; config: the static modes.
      qd: (nv,) nominal joint velocities; target: the task-space target sample.
      limits: eq. (3), needed by the constraint saturations (`fdc_jax.control.constraint`).

    Returns:
      (qddot (nv,), e (6,), b (), s ()): the nominal acceleration, the nominal pose error, the
      selective joint damping and the spring scale that was applied (1 when nothing saturates).
    """
    e, edot = pose_error(target, nominal_terms, qd)
    tau0 = None
    if q_rest is not None and has_null_space(nominal_terms.J):
        tau0 = posture_torque(q, qd, q_rest, config.null_stiffness, config.null_damping)
    if config.joint_damping:
        b = joint_damping(nominal_terms.det_J, gains.b0, gains.a)
    else:
        b = jnp.zeros_like(nominal_terms.det_J)
    Ke = gains.K * e
    f_cut = gains.f_cut if config.f_cut_near is None else \
        f_cut_schedule(nominal_terms.det_J, gains.f_cut, gains.a, config.f_cut_near)
    if config.saturation in CONSTRAINT_SATURATIONS:
        qdd, scale = constrained_acceleration(nominal_terms, gains, config, qd, e, edot, b, f_cut, limits)
        return qdd, e, b, scale.s
    f_s, s = saturate_spring_force(Ke, e, f_cut, config.saturation, config.sharpness)
    if config.impedance == Impedance.SPD:
        qdd, _ = stable_pd_acceleration(nominal_terms, qd, f_s, s * gains.K, gains.D, edot, b, config.dt,
                                        tau0, implicit_damping=config.damping_form == DampingForm.IMPLICIT)
    else:
        qdd, _ = explicit_pd_acceleration(nominal_terms, qd, f_s, gains.D, edot, b, tau0)
    return qdd, e, b, applied_spring_scale(Ke, f_s, s, config.saturation)


def constrained_acceleration(nominal_terms: RobotTerms, gains: Gains, config: ControllerConfig, qd: jax.Array,
                             e: jax.Array, edot: jax.Array, b: jax.Array, f_cut: jax.Array,
                             limits: Limits | None):
    """The stable PD with the constraint saturation: (qddot (nv,), `SpringScale`).

    qddot = q_0 + s q_1 (`stable_pd_affine`) with s the largest spring scale in [0, min(1, f_cut /
    ||Ke||)] that keeps |qddot| and the next |qdot| within config.margin x `limits`
    (`constraint_spring_scale`; smooth for "constraint_smooth"). Set f_cut large for no constant cap.
    """
    require_limits(config, limits)
    q0, q1 = stable_pd_affine(nominal_terms, qd, gains.K, e, gains.D, edot, b, config.dt,
                              config.damping_form == DampingForm.IMPLICIT)
    ke = so3.safe_norm(gains.K * e)
    s_cap = jnp.where(ke > f_cut, f_cut / jnp.where(ke > 0, ke, 1.0), 1.0)
    rows = joint_limit_rows(q0, q1, qd, limits.qd_max, limits.qdd_max, config.dt, config.margin)
    scale = constraint_spring_scale(*rows, s_cap, smooth=config.saturation == Saturation.CONSTRAINT_SMOOTH,
                                    sharpness=config.sharpness)
    return q0 + scale.s * q1, scale


@full_precision
def fdc_step(nominal: Robot, real: Robot | None, gains: Gains, config: ControllerConfig,
             state: ControllerState, target: TargetSample,
             limits: Limits | None = None) -> tuple[ControllerState, StepLog]:
    """One control period of FDC (Fig. 2(b)); pure, jit- and vmap-able.

    impedance (eqs. 10-12/22, 16-18) -> [governor, eq. (3); with config.governor_range_torque also the
    joint ranges and torque limits, our addition] -> nominal plant (eq. 5) -> NRIC (eq. 6) -> real plant.
    Without NRIC (config.nric False) the nominal robot is the output, as in the paper's simulations.

    Args:
      nominal: the nominal plant P_n; real: the real plant P (needed when config.nric).
      gains: one gain set (traced leaves); config: static modes.
      state: the `ControllerState`; target: the target sample of this period.
      limits: eq. (3), for the constraint saturations and the governor (unused by the others).

    Returns:
      (next state, `StepLog` of this period).
    """
    require_limits(config, limits)
    dt = config.dt
    tn = robot_terms(nominal, state.q, state.qd, config.backend)
    qdd, e, b, sat = impedance_acceleration(tn, gains, config, state.qd, target, state.q, state.q_rest, limits)
    gov = jnp.zeros((), qdd.dtype)
    if config.governor != Governor.NONE:
        asked = qdd
        if config.governor == Governor.JERK and state.qdd_prev is None:
            raise ValueError("governor 'jerk' carries the last acceleration in the state: start from fdc(...).init(q0)")
        narrow = finish = None
        if config.governor_range_torque:  # ours: the joint ranges and torque limits too
            narrow = functools.partial(narrow_to_range, q=state.q, qd=state.qd, limits=limits, dt=dt,
                                       margin=config.margin)
            finish = functools.partial(torque_finish, M=tn.M, bias=tn.coriolis + tn.gravity, limits=limits,
                                       margin=config.margin)
        qdd = govern(qdd, state.qd, limits.qd_max, limits.qdd_max, dt, config.margin, config.governor,
                     config.sharpness, state.qdd_prev, config.jerk_time, narrow, finish)
        gov = governed_share(asked, qdd)
    qdd_prev = qdd if state.qdd_prev is not None else None
    tau_c = tn.M @ qdd + tn.coriolis + tn.gravity  # eq. (9): the nominal control input
    q_next, qd_next = nominal_plant_step(state.q, state.qd, qdd, dt)

    if not config.nric:
        new = ControllerState(q_next, qd_next, q_next, qd_next, state.integral, state.q_rest, qdd_prev)
        log = StepLog(q=state.q, qd=state.qd, qdd=qdd, q_n=state.q, qd_n=state.qd, qdd_n=qdd,
                      e_pos=e[:3], e_rot=e[3:], det_J=tn.det_J, tau=tau_c, b=b, sat=sat, gov=gov)
        return new, log

    if real is None:
        raise ValueError("config.nric is set but no real plant was given")
    r = follow_reference(real, gains.Ka, gains.Kp, gains.Ki, dt, config.backend, state.qr, state.qdr,
                         state.integral, state.q, state.qd, tau_c, target)
    new = ControllerState(q_next, qd_next, r.qr, r.qdr, r.integral, state.q_rest, qdd_prev)
    log = StepLog(q=state.qr, qd=state.qdr, qdd=r.qdd, q_n=state.q, qd_n=state.qd, qdd_n=qdd,
                  e_pos=r.e[:3], e_rot=r.e[3:], det_J=r.det_J, tau=r.tau, b=b, sat=sat, gov=gov)
    return new, log


def fdc(nominal: Robot, real: Robot | None, gains: Gains, config: ControllerConfig,
        limits: Limits | None = None) -> Controller:
    """FDC as a `Controller` (Fig. 2(b)): `fdc_step` bound to its robots, gains and modes.

    Args:
      nominal: the nominal plant; real: the real plant, or None (then config.nric must be off).
      gains: one gain set; build the controller inside jit/vmap/grad so these are traced.
      config: static modes (`fdc_jax.control.config.mode`); with config.start "held" and NRIC, the
        real plant starts holding q0 (`fdc_jax.control.nric.held_integral`).
      limits: eq. (3); the constraint saturations and the governor keep the motion within
        config.margin x these.

    Returns:
      `Controller(init=init_state, step=(state, target) -> (state, StepLog), dt=config.dt)`.
    """
    if config.nric and real is None:
        raise ValueError("config.nric is set but no real plant was given")
    require_limits(config, limits)
    if config.governor_range_torque:
        check_range_torque_limits(limits)

    def init(q0):
        state = init_state(q0)
        if config.governor == Governor.JERK:  # at rest: the acceleration before the first step is 0
            state = state._replace(qdd_prev=jnp.zeros_like(state.qd))
        if config.nric and config.start == Start.HELD:
            state = state._replace(integral=held_integral(nominal, real, q0, gains.Ka, gains.Ki, config.backend))
        return state

    step = functools.partial(fdc_step, nominal, real, gains, config, limits=limits)
    return Controller(init=init, step=step, dt=config.dt)
