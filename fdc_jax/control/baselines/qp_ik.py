"""QP differential inverse kinematics with joint limits (Pink's problem), written in JAX.

Each control period solves, for the joint displacement dq = dt qd_ref,

.. math::
    \\min_{\\Delta q} \\tfrac12 \\| W (J \\Delta q - \\alpha e^+) \\|^2
      + \\tfrac{c_p^2}{2} \\| \\Delta q + \\alpha_p (q - q_{rest}) \\|^2
      + \\tfrac{\\mu}{2} \\| \\Delta q \\|^2
    \\quad \\text{s.t.} \\quad l \\le \\Delta q \\le u,

with e^+ = e + dt (v_des, w_des) the pose error to the target one period ahead, W = diag(position
cost x3, orientation cost x3), the posture term only for nv > 6, and the bounds of Pink's
`VelocityLimit`, `AccelerationLimit` (with its braking bound, Flacco 2015, Del Prete 2018) and
`ConfigurationLimit`:

.. math::
    u = \\min(\\Delta t\\, \\dot q_{max},\\; \\Delta q_{prev} + \\ddot q_{max} \\Delta t^2,\\;
        \\Delta t \\sqrt{2 \\ddot q_{max} (q_{max} - q)},\\; g_c (q_{max} - q)),

l likewise (mirrored), q_min, q_max the model's joint ranges (none for an unlimited joint). This is
the problem `fdc_jax.control.baselines.pink_ik` hands to Pink, up to Pink's body-frame log(SE(3))
error and its Jacobian Jlog6 (here the world-frame `pose_error` and J: the same to first order in
e). Solved by `box_qp` (a fixed iteration count: vmappable). The reference is integrated and
followed like DLS's (`track_reference`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from fdc_jax.control.baselines.box_qp import box_qp
from fdc_jax.control.baselines.common import (NULL_GAIN, BaselineConfig, TrackingState, _Replace, task_rates,
                                              tracking_init, track_reference)
from fdc_jax.control.config import DT, ControllerConfig
from fdc_jax.control.controller import Controller, StepLog
from fdc_jax.control.gains import _vec, nric_defaults, pytree_dataclass
from fdc_jax.control.impedance import pose_error
from fdc_jax.control.limits import Limits
from fdc_jax.control.targets import TargetSample
from fdc_jax.model.linalg import full_precision
from fdc_jax.model.robot import Robot
from fdc_jax.model.terms import robot_terms

# The QP peer's settings (Pink's names): a dead-beat task gain alpha = 1 on the error one period
# ahead (feedforward plus feedback), unit costs, Pink's default Tikhonov damping, its
# ConfigurationLimit gain 0.5; for nv > 6 a posture task of cost 1e-3 pulling at NULL_GAIN, the
# other peers' self-motion rate. The limits are FDC's governor margin (0.95) x the judged limits.
QP_GAIN = 1.0
QP_POSITION_COST = 1.0  # [cost/m]
QP_ORIENTATION_COST = 1.0  # [cost/rad]
QP_DAMPING = 1e-12  # [cost^2/rad^2]
QP_CONFIG_GAIN = 0.5
QP_POSTURE_COST = 1e-3  # [cost/rad]
QP_MARGIN = ControllerConfig.margin


@pytree_dataclass
class QPGains(_Replace):
    """The QP peer's costs and limits (traced), plus the NRIC tracking of eq. (6)."""

    qd_max: jax.Array  # (nv,) velocity bound of the QP [rad/s] (margin x the judged limit)
    qdd_max: jax.Array  # (nv,) acceleration bound [rad/s^2]
    q_min: jax.Array  # (nv,) joint range, -inf where unlimited [rad]
    q_max: jax.Array  # (nv,) [rad]
    gain: jax.Array  # () task gain alpha per period
    cost: jax.Array  # (6,) W: position cost x3 [cost/m], orientation cost x3 [cost/rad]
    damping: jax.Array  # () Tikhonov mu [cost^2/rad^2]
    config_gain: jax.Array  # () g_c of the configuration limit
    posture_cost: jax.Array  # () c_p (nv > 6) [cost/rad]
    posture_gain: jax.Array  # () alpha_p per period
    Ka: jax.Array  # (nv,) NRIC gain [N m s/rad] (eq. 6)
    Kp: jax.Array  # (nv,) NRIC proportional [1/s]
    Ki: jax.Array  # (nv,) NRIC integral [1/s^2]


def joint_ranges(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(q_min, q_max) of the model's limited joints, -inf/inf for unlimited ones [rad].

    Args:
      robot: the arm (its MJCF file is read with MuJoCo C).

    Returns:
      ((nv,), (nv,)).
    """
    mj = mujoco.MjModel.from_xml_path(str(robot.path))
    hinges = [j for j in range(mj.njnt) if mj.jnt_dofadr[j] >= 0][: robot.nv]
    lo = np.array([mj.jnt_range[j, 0] if mj.jnt_limited[j] else -np.inf for j in hinges])
    hi = np.array([mj.jnt_range[j, 1] if mj.jnt_limited[j] else np.inf for j in hinges])
    return lo, hi


def make_qp_gains(limits: Limits, robot: Robot, margin: float = QP_MARGIN, gain=QP_GAIN,
                  position_cost=QP_POSITION_COST, orientation_cost=QP_ORIENTATION_COST, damping=QP_DAMPING,
                  config_gain=QP_CONFIG_GAIN, posture_cost=QP_POSTURE_COST, dt: float = DT,
                  nric: tuple | None = None) -> QPGains:
    """Validated `QPGains`: the QP keeps margin x `limits` and `robot`'s joint ranges.

    Args:
      limits: the `Limits` the motion is judged by.
      robot: the nominal arm (nv, joint ranges).
      margin: share of `limits` the QP keeps, in (0, 1].
      gain: task gain alpha per period, in (0, 1].
      position_cost: [cost/m].
      orientation_cost: [cost/rad].
      damping: Tikhonov mu, > 0.
      config_gain: configuration-limit gain, in (0, 1].
      posture_cost: posture-task cost for nv > 6, >= 0.
      dt: control period [s] (the posture gain is dt * NULL_GAIN).
      nric: (Ka, Kp, Ki) of eq. (6), each (nv,) or one value, for following the reference on a
        real plant; None: `nric_defaults(nv)` (eq. (25) on a 6-joint arm). On another arm pass
        the NRIC gains FDC follows its nominal plant with (`fdc_jax.studies.peer_gains`).

    Returns:
      The `QPGains`.

    Raises:
      ValueError: naming the field for a wrong nv, non-finite or out-of-range values.
    """
    nv = robot.nv
    if limits.nv != nv:
        raise ValueError(f"limits have {limits.nv} joints, the arm {nv}")
    for name, v in (("margin", margin), ("gain", gain), ("config_gain", config_gain)):
        if not 0 < float(v) <= 1:
            raise ValueError(f"gain '{name}' must be in (0, 1], got {v}")
    lo, hi = joint_ranges(robot)
    ka, kp, ki = nric_defaults(nv) if nric is None else nric
    return QPGains(qd_max=margin * limits.qd_max, qdd_max=margin * limits.qdd_max, q_min=jnp.asarray(lo),
                   q_max=jnp.asarray(hi), gain=_vec("gain", gain, None),
                   cost=jnp.concatenate([_vec("position_cost", position_cost, 3), _vec("orientation_cost", orientation_cost, 3)]),
                   damping=_vec("damping", damping, None), config_gain=_vec("config_gain", config_gain, None),
                   posture_cost=_vec("posture_cost", posture_cost, None, allow_zero=True),
                   posture_gain=_vec("posture_gain", dt * NULL_GAIN, None), Ka=_vec("Ka", ka, nv),
                   Kp=_vec("Kp", kp, nv), Ki=_vec("Ki", ki, nv))


def displacement_bounds(gains: QPGains, q, dq_prev, dt: float) -> tuple[jax.Array, jax.Array]:
    """(l, u) on dq: Pink's velocity, acceleration (with braking) and configuration limits.

    Args:
      gains: the `QPGains`.
      q: (nv,) joint angles [rad].
      dq_prev: (nv,) last displacement dt qd_ref [rad].
      dt: control period [s].

    Returns:
      ((nv,), (nv,)) [rad]; may be empty (l > u) when braking and acceleration disagree.
    """
    a, dt2 = gains.qdd_max, dt * dt
    up, down = jnp.maximum(gains.q_max - q, 0.0), jnp.maximum(q - gains.q_min, 0.0)
    ub = jnp.minimum(jnp.minimum(dt * gains.qd_max, dq_prev + a * dt2),
                     jnp.minimum(dt * jnp.sqrt(2 * a * up), gains.config_gain * up))
    lb = jnp.maximum(jnp.maximum(-dt * gains.qd_max, dq_prev - a * dt2),
                     jnp.maximum(-dt * jnp.sqrt(2 * a * down), -gains.config_gain * down))
    return lb, ub


def ik_qp(J, e_ahead, q, q_rest, gains: QPGains) -> tuple[jax.Array, jax.Array]:
    """The QP objective (H, c) of the module docstring.

    Args:
      J: (6, nv) Jacobian.
      e_ahead: (6,) pose error to the target one period ahead [m, rad].
      q: (nv,) joint angles [rad].
      q_rest: (nv,) rest posture [rad] (used for nv > 6).
      gains: the `QPGains`.

    Returns:
      (H (nv, nv), c (nv,)).
    """
    WJ = gains.cost[:, None] * J
    H = WJ.T @ WJ + gains.damping * jnp.eye(J.shape[1], dtype=J.dtype)
    c = -WJ.T @ (gains.cost * gains.gain * e_ahead)
    if J.shape[1] > J.shape[0]:
        H = H + gains.posture_cost**2 * jnp.eye(J.shape[1], dtype=J.dtype)
        c = c + gains.posture_cost**2 * gains.posture_gain * (q - q_rest)
    return H, c


@full_precision
def qp_ik_step(nominal: Robot, real: Robot | None, gains: QPGains, config: BaselineConfig,
               state: TrackingState, target: TargetSample) -> tuple[TrackingState, StepLog]:
    """One period of the limits-aware QP IK, then the reference is tracked (`track_reference`). Pure.

    .. math::
        \\dot q_{ref} = \\Delta q^* / \\Delta t, \\quad q_{ref} \\leftarrow q_{ref} + \\Delta q^*,
        \\quad \\ddot q_{ref} = (\\dot q_{ref,t} - \\dot q_{ref,t-1}) / \\Delta t

    Args:
      nominal: the nominal arm.
      real: the real plant, or None.
      gains: the `QPGains`.
      config: static configuration (backend, dt).
      state: the `TrackingState`.
      target: the `TargetSample` at this step.

    Returns:
      (next `TrackingState`, `StepLog`).
    """
    dt = config.dt
    t = robot_terms(nominal, state.q, state.qd, config.backend)
    e, _ = pose_error(target, t, state.qd)
    pd_des, _ = task_rates(target)
    H, c = ik_qp(t.J, e + dt * pd_des, state.q, state.q_rest, gains)
    lb, ub = displacement_bounds(gains, state.q, dt * state.qd, dt)
    qd_ref = box_qp(H, c, lb, ub) / dt
    qdd_ref = (qd_ref - state.qd) / dt
    (qr, qdr, integral), log = track_reference(nominal, real, gains, config, state, state.q, qd_ref, qdd_ref, target)
    q_next = state.q + dt * qd_ref
    if real is None:
        qr, qdr = q_next, qd_ref
    return state._replace(q=q_next, qd=qd_ref, qr=qr, qdr=qdr, integral=integral), log


def qp_ik(nominal: Robot, real: Robot | None = None, gains: QPGains | None = None,
          config: BaselineConfig | None = None) -> Controller:
    """The JAX QP IK as a `Controller`.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None to judge the reference motion.
      gains: the `QPGains` (they carry the limits: `make_qp_gains(limits, nominal)`).
      config: static configuration (default: `BaselineConfig()`).

    Returns:
      The `Controller(init, step, dt)`.

    Raises:
      ValueError: without gains (the QP needs the limits).
    """
    if gains is None:
        raise ValueError("the qp peer needs its limits: pass gains=make_qp_gains(limits, nominal)")
    config = BaselineConfig() if config is None else config
    return Controller(init=tracking_init(nominal, real, gains, config),
                      step=functools.partial(qp_ik_step, nominal, real, gains, config), dt=config.dt)
