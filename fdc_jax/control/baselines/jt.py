"""The Jacobian-transpose "forward dynamics solver" of the ROS cartesian_controllers package.

A light virtual arm pulled by a Cartesian PD spring, explicit Euler with 10 % velocity damping per
internal step; its posture is the joint reference, followed like FDC's nominal plant.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.baselines.common import (BaselineConfig, TrackingState, _Replace, null_space_velocity, tracking_init,
                                              track_reference)
from fdc_jax.control.controller import Controller, StepLog
from fdc_jax.control.gains import NV, TASK_DIM, _vec, nric_defaults, pytree_dataclass
from fdc_jax.control.targets import TargetSample
from fdc_jax.model import so3
from fdc_jax.model.robot import Robot
from fdc_jax.model.terms import robot_terms, spd_solve
from fdc_jax.model.linalg import full_precision

# Jacobian transpose, cartesian_controllers' values: pd_gains of its example configuration
# (p = 1 translation, 0.5 rotation, d = 0), forward_dynamics link_mass 0.1 kg with 1e-6 kg m^2,
# 1 kg and 1 kg m^2 at the end effector, 0.9 velocity factor, 10 iterations of 0.02 s per cycle.
JT_P = (1.0, 1.0, 1.0, 0.5, 0.5, 0.5)
JT_MAX_DISTANCE = 1.0  # [m] position error clamp of cartesian_motion_controller
JT_MAX_ANGLE = 1.0  # [rad] orientation error clamp


@pytree_dataclass
class JTGains(_Replace):
    """Jacobian-transpose forward-dynamics solver (cartesian_controllers) plus NRIC tracking."""

    P: jax.Array  # (6,) Cartesian spring [N/m] x3, [N m/rad] x3
    D: jax.Array  # (6,) Cartesian damper on the differenced error [N s/m] x3, [N m s/rad] x3
    link_mass: jax.Array  # () virtual point mass at each moving link frame [kg]
    link_inertia: jax.Array  # () its isotropic rotational inertia [kg m^2]
    ee_mass: jax.Array  # () virtual point mass at the end effector [kg]
    ee_inertia: jax.Array  # () its isotropic rotational inertia [kg m^2]
    decay: jax.Array  # () velocity factor per internal step (0.9: 10 % damping)
    Ka: jax.Array  # (nv,) NRIC gain [N m s/rad] (eq. 6)
    Kp: jax.Array  # (nv,) NRIC proportional [1/s]
    Ki: jax.Array  # (nv,) NRIC integral [1/s^2]


def make_jt_gains(P=JT_P, D=0.0, link_mass=0.1, link_inertia=1e-6, ee_mass=1.0, ee_inertia=1.0,
                  decay=0.9, Ka=None, Kp=None, Ki=None, nv: int = NV) -> JTGains:
    """Validated `JTGains` (defaults: cartesian_controllers' solver and example PD gains, eq. (25)).

    Args:
      P: (6,) or one value, Cartesian spring [N/m] x3, [N m/rad] x3.
      D: (6,) or one value, Cartesian damper on the differenced error [N s/m] x3, [N m s/rad] x3.
      link_mass: () virtual point mass at each moving link frame [kg].
      link_inertia: () its isotropic rotational inertia [kg m^2].
      ee_mass: () virtual point mass at the end effector [kg].
      ee_inertia: () its isotropic rotational inertia [kg m^2].
      decay: () velocity factor per internal step, in (0, 1] (0.9: 10 % damping).
      Ka: (nv,) or one value, NRIC gain [N m s/rad] (eq. 6); None: `nric_defaults(nv)`.
      Kp: (nv,) or one value, NRIC proportional [1/s]; None: `nric_defaults(nv)`.
      Ki: (nv,) or one value, NRIC integral [1/s^2]; None: `nric_defaults(nv)`.
      nv: joints of the arm.

    Returns:
      The `JTGains`.

    Raises:
      ValueError: naming the field for wrong shapes, non-finite or out-of-range values.
    """
    ka, kp, ki = nric_defaults(nv)
    Ka, Kp, Ki = (ka if Ka is None else Ka), (kp if Kp is None else Kp), (ki if Ki is None else Ki)
    decay_ = _vec("decay", decay, None)
    if not float(decay_) <= 1.0:
        raise ValueError(f"gain 'decay' must be in (0, 1], got {float(decay_)}")
    return JTGains(P=_vec("P", P, TASK_DIM, allow_zero=True), D=_vec("D", D, TASK_DIM, allow_zero=True),
                   link_mass=_vec("link_mass", link_mass, None), link_inertia=_vec("link_inertia", link_inertia, None),
                   ee_mass=_vec("ee_mass", ee_mass, None), ee_inertia=_vec("ee_inertia", ee_inertia, None),
                   decay=decay_, Ka=_vec("Ka", Ka, nv, allow_zero=True), Kp=_vec("Kp", Kp, nv, allow_zero=True),
                   Ki=_vec("Ki", Ki, nv, allow_zero=True))


def virtual_model(robot: Robot, link_mass, link_inertia, ee_mass, ee_inertia) -> Robot:
    """The solver's virtual arm on `robot`'s kinematics: a copy of its model with new inertias.

    A point mass `link_mass` with isotropic inertia `link_inertia` at the frame origin of every
    jointed body, and `ee_mass`, `ee_inertia` at the end-effector site (merged into the site's
    body: combined mass, COM and principal inertia, the two-mass term mu (|d|^2 I - d d^T) along d).
    No armature. Traceable in the four arguments (vmap over them).

    Args:
      robot: the arm whose kinematics are kept.
      link_mass: () point mass per jointed body [kg].
      link_inertia: () its isotropic inertia [kg m^2].
      ee_mass: () point mass at the end effector [kg].
      ee_inertia: () its isotropic inertia [kg m^2].

    Returns:
      The virtual `Robot`.
    """
    m = robot.model
    nb = len(robot.body_parent)
    dtype = m.body_mass.dtype
    moving = np.zeros(nb, bool)
    moving[list(robot.dof_body)] = True
    mass = jnp.where(moving, link_mass, 0.0).astype(dtype)
    iso = jnp.where(moving, link_inertia, 0.0).astype(dtype)
    ipos = jnp.zeros((nb, 3), dtype)
    iquat = jnp.tile(jnp.asarray([1.0, 0.0, 0.0, 0.0], dtype), (nb, 1))
    inertia = jnp.tile(iso[:, None], (1, 3))

    sb = robot.site_body
    d = m.site_pos[robot.site_id]  # site in its body's frame
    m1, total = mass[sb], mass[sb] + ee_mass
    mu_d2 = m1 * ee_mass / total * jnp.sum(d * d)
    i0 = iso[sb] + ee_inertia
    u = d / so3.safe_norm(d, eps=1e-30)
    # Quaternion turning z onto u (third principal axis along d); (0, 1, 0, 0) when u = -z.
    qz = jnp.array([1.0 + u[2], -u[1], u[0], 0.0], dtype)
    nq = so3.safe_norm(qz)
    qz = jnp.where(nq > 1e-9, qz / jnp.where(nq > 1e-9, nq, 1.0), jnp.array([0.0, 1.0, 0.0, 0.0], dtype))
    return robot.replace_model(
        body_mass=mass.at[sb].set(total), body_ipos=ipos.at[sb].set(ee_mass / total * d),
        body_iquat=iquat.at[sb].set(qz), body_inertia=inertia.at[sb].set(jnp.stack([i0 + mu_d2, i0 + mu_d2, i0])),
        dof_armature=jnp.zeros_like(m.dof_armature))


def clamp_norm(x, max_norm) -> jax.Array:
    """x scaled down to norm `max_norm` if longer. Gradient zero along x once clamped.

    Args:
      x: (n,) vector.
      max_norm: () largest norm, in x's unit.

    Returns:
      (n,) the clamped vector.
    """
    n = so3.safe_norm(x)
    return x * jnp.where(n > max_norm, max_norm / jnp.where(n > max_norm, n, 1.0), 1.0)


def jt_virtual_step(virtual: Robot, gains: JTGains, h: float, backend: str, target: TargetSample, q, v, e_prev):
    """One internal step of the forward-dynamics solver.

    .. math::
        f = P e + D (e - e_{prev}) / h, \\quad \\ddot q = M_v^{-1} J^T f, \\quad
        q \\leftarrow q + h \\dot q, \\quad \\dot q \\leftarrow 0.9 (\\dot q + h \\ddot q)

    (cartesian_controllers' order: the position advances with the old velocity). e is clamped to
    1 m and 1 rad like cartesian_motion_controller's. No gravity, no Coriolis in the virtual arm.

    Args:
      virtual: the virtual arm (`virtual_model`).
      gains: the `JTGains`.
      h: internal time step [s].
      backend: `robot_terms` backend.
      target: the `TargetSample`.
      q: (nv,) virtual joint angles [rad].
      v: (nv,) virtual joint velocities [rad/s].
      e_prev: (6,) last pose error [m, rad].

    Returns:
      (q, v, e): the next q, v (nv,) and this step's e (6,).
    """
    t = robot_terms(virtual, q, v, backend)
    e = jnp.concatenate([clamp_norm(target.p - t.p, JT_MAX_DISTANCE),
                         clamp_norm(so3.orientation_error(target.R, t.R), JT_MAX_ANGLE)])
    f = gains.P * e + gains.D * (e - e_prev) / h
    qdd = spd_solve(t.M, t.J.T @ f)
    return q + h * v, gains.decay * (v + h * qdd), e


@full_precision
def jt_step(nominal: Robot, real: Robot | None, gains: JTGains, config: BaselineConfig,
            state: TrackingState, target: TargetSample) -> tuple[TrackingState, StepLog]:
    """One control period of the Jacobian-transpose solver, then the reference is tracked. Pure.

    `config.iterations` internal steps of `config.internal_dt` toward the current target give the
    commanded posture q_ref; qd_ref and qdd_ref are its backward differences over dt. With the
    defaults the virtual arm runs 10 x 0.02 s / 0.5 ms = 400 times faster than real time, which is
    what lets a 1 N/m spring on a 1 kg arm track at all. Two departures from the ROS package: the
    virtual arm is not reset to the measured joint positions each cycle (it is the reference, like
    FDC's nominal plant), and no joint-limit clamp is applied. e_prev starts at zero, as in its PD
    (a non-zero D kicks on the first step if the robot starts off the target). For nv > 6 the
    virtual arm's self-motion is only damped (by the decay); ours, as FDC's null-space term, q_ref
    gains dt times the posture pull `null_space_velocity` (rest posture q0, config.null_gain).

    Args:
      nominal: the nominal arm.
      real: the real plant, or None.
      gains: the `JTGains`.
      config: static configuration (iterations, internal_dt, backend, dt).
      state: the `TrackingState`.
      target: the `TargetSample` at this step.

    Returns:
      (next `TrackingState`, `StepLog`).
    """
    virtual = virtual_model(nominal, gains.link_mass, gains.link_inertia, gains.ee_mass, gains.ee_inertia)
    body = lambda _, c: jt_virtual_step(virtual, gains, config.internal_dt, config.backend, target, *c)  # noqa: E731
    q_ref, v, e_prev = jax.lax.fori_loop(0, config.iterations, body, (state.q, state.v, state.e_prev))
    if nominal.nv > TASK_DIM:
        J = robot_terms(nominal, q_ref, jnp.zeros_like(q_ref), config.backend).J
        q_ref = q_ref + config.dt * null_space_velocity(J, q_ref, state.q_rest, config.null_gain)
    qd_ref = (q_ref - state.q) / config.dt
    qdd_ref = (qd_ref - state.qd) / config.dt
    (qr, qdr, integral), log = track_reference(nominal, real, gains, config, state, q_ref, qd_ref, qdd_ref, target)
    return state._replace(q=q_ref, qd=qd_ref, v=v, e_prev=e_prev, qr=qr, qdr=qdr, integral=integral), log


def default_jt_gains(plant: str = "real", robot: Robot | None = None) -> JTGains:
    """Default gains: cartesian_controllers' solver and example PD gains, eq. (25) for NRIC.

    Args:
      plant: "real" or "nominal" (unused: the same gains).
      robot: the arm, for its nv (default: 6 joints).

    Returns:
      The `JTGains`.
    """
    return make_jt_gains(nv=NV if robot is None else robot.nv)


def jt(nominal: Robot, real: Robot | None = None, gains: JTGains | None = None,
        config: BaselineConfig | None = None) -> Controller:
    """The Jacobian-transpose solver as a `Controller`.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None to judge the reference motion.
      gains: the `JTGains` (default: `default_jt_gains` for the plant driven).
      config: static configuration (default: `BaselineConfig()`).

    Returns:
      The `Controller(init, step, dt)`.
    """
    gains = default_jt_gains(plant="nominal" if real is None else "real", robot=nominal) if gains is None else gains
    config = BaselineConfig() if config is None else config
    return Controller(init=tracking_init(nominal, real, gains, config), step=functools.partial(jt_step, nominal, real, gains, config), dt=config.dt)
