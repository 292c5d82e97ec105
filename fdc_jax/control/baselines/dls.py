"""Closed-loop damped-least-squares inverse kinematics, constant or manipulability-adaptive damping.

The joint reference is integrated at the control period and followed like FDC's nominal plant
(`fdc_jax.control.baselines.common.track_reference`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.baselines.common import (BaselineConfig, TrackingState, _Replace, null_space_velocity, tracking_init,
                                              task_rates, track_reference)
from fdc_jax.control.config import DT
from fdc_jax.control.controller import Controller, StepLog
from fdc_jax.control.gains import NV, TASK_DIM, _vec, nric_defaults, pytree_dataclass
from fdc_jax.control.nullspace import has_null_space
from fdc_jax.control.impedance import pose_error
from fdc_jax.control.targets import TargetSample
from fdc_jax.model.robot import Robot
from fdc_jax.model.linalg import full_precision
from fdc_jax.model.terms import robot_terms

# DLS: CLIK gain 100 1/s (dt K = 0.05, the error halves in 7 ms); lambda = 0.05 bounds
# |qd| <= |u| / (2 lambda) = 10 |u| near a singularity; the adaptive form starts damping where eq.
# (17)'s joint damping does, |det J| < a = 1/25 m^3, up to lambda_max = 0.1.
DLS_K_IK = 100.0  # [1/s]
DLS_LAMBDA = 0.05
DLS_ADAPTIVE_LAMBDA_MAX = 0.1
DLS_ADAPTIVE_W0 = 1 / 25  # [m^3]

@pytree_dataclass
class DLSGains(_Replace):
    """Damped least squares plus the NRIC tracking of eq. (6)."""

    K_ik: jax.Array  # (6,) closed-loop IK gain on the pose error [1/s]
    lam: jax.Array  # () damping lambda (constant) or lambda_max (adaptive), in J's units [m]
    w0: jax.Array  # () manipulability below which the adaptive damping acts [m^3]
    Ka: jax.Array  # (nv,) NRIC gain [N m s/rad] (eq. 6)
    Kp: jax.Array  # (nv,) NRIC proportional [1/s]
    Ki: jax.Array  # (nv,) NRIC integral [1/s^2]


def make_dls_gains(K_ik=DLS_K_IK, lam=DLS_LAMBDA, w0=DLS_ADAPTIVE_W0, Ka=None, Kp=None,
                   Ki=None, dt: float = DT, nv: int = NV) -> DLSGains:
    """Validated `DLSGains`. lam = 0 is the plain (pseudo-)inverse. Needs dt K_ik < 2 (stable CLIK).

    Args:
      K_ik: (6,) or one value, closed-loop IK gain on the pose error [1/s].
      lam: () damping lambda (constant) or lambda_max (adaptive), in J's units [m].
      w0: () manipulability below which the adaptive damping acts [m^3].
      Ka: (nv,) or one value, NRIC gain [N m s/rad] (eq. 6); None: `nric_defaults(nv)`.
      Kp: (nv,) or one value, NRIC proportional [1/s]; None: `nric_defaults(nv)`.
      Ki: (nv,) or one value, NRIC integral [1/s^2]; None: `nric_defaults(nv)`.
      dt: control period [s].
      nv: joints of the arm.

    Returns:
      The `DLSGains`.

    Raises:
      ValueError: naming the field for wrong shapes, non-finite or out-of-range values, and for
        dt K_ik >= 2.
    """
    ka, kp, ki = nric_defaults(nv)
    Ka, Kp, Ki = (ka if Ka is None else Ka), (kp if Kp is None else Kp), (ki if Ki is None else Ki)
    K_ik = _vec("K_ik", K_ik, TASK_DIM)
    if np.any(dt * np.asarray(K_ik) >= 2):
        raise ValueError(f"gain 'K_ik' must satisfy dt*K_ik < 2 at dt = {dt}, got {np.asarray(K_ik).tolist()}")
    return DLSGains(K_ik=K_ik, lam=_vec("lam", lam, None, allow_zero=True), w0=_vec("w0", w0, None),
                    Ka=_vec("Ka", Ka, nv, allow_zero=True), Kp=_vec("Kp", Kp, nv, allow_zero=True),
                    Ki=_vec("Ki", Ki, nv, allow_zero=True))


def manipulability_damping(w, lam_max, w0) -> jax.Array:
    """lambda^2 = lambda_max^2 (1 - (w / w0)^2) for w < w0, else 0 (w = sqrt(det J J^T) = |det J|).

    The squared-ratio schedule of Chiaverini, written in Nakamura's manipulability measure w.
    Continuous in w; its w-derivative jumps at w = w0 and is zero above.

    Args:
      w: () manipulability [m^3].
      lam_max: () largest damping lambda_max [m].
      w0: () manipulability where the damping starts [m^3].

    Returns:
      () lambda^2 [m^2].
    """
    return jnp.where(w < w0, lam_max**2 * (1.0 - (w / w0) ** 2), 0.0)


def damped_least_squares(J, u, lam2) -> jax.Array:
    """qd = J^T (J J^T + lambda^2 I)^{-1} u; lambda = 0 gives the plain inverse J^{-1} u.

    Args:
      J: (6, nv) Jacobian.
      u: (6,) task velocity [m/s, rad/s].
      lam2: () lambda^2 [m^2].

    Returns:
      (nv,) joint velocity qd [rad/s].
    """
    return J.T @ jnp.linalg.solve(J @ J.T + lam2 * jnp.eye(J.shape[0], dtype=J.dtype), u)


@full_precision
def dls_step(nominal: Robot, real: Robot | None, gains: DLSGains, config: BaselineConfig,
             state: TrackingState, target: TargetSample) -> tuple[TrackingState, StepLog]:
    """One period of closed-loop DLS IK, then the reference is tracked (`track_reference`). Pure.

    .. math::
        \\dot q_{ref} = J^T (J J^T + \\lambda^2 I)^{-1} (v_{des} + K_{ik} e),
        \\quad q_{ref} \\leftarrow q_{ref} + \\Delta t\\, \\dot q_{ref},
        \\quad \\ddot q_{ref} = (\\dot q_{ref,t} - \\dot q_{ref,t-1}) / \\Delta t

    with J, e at q_ref and lambda^2 constant or `manipulability_damping` (config.adaptive). For
    nv > 6 the damped pseudo-inverse leaves the self-motion free; ours, as FDC's null-space term,
    the posture pull `null_space_velocity` (rest posture q0, config.null_gain) is added to qd_ref.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None.
      gains: the `DLSGains`.
      config: static configuration (adaptive, backend, dt).
      state: the `TrackingState`.
      target: the `TargetSample` at this step.

    Returns:
      (next `TrackingState`, `StepLog`).
    """
    t = robot_terms(nominal, state.q, state.qd, config.backend)
    e, _ = pose_error(target, t, state.qd)
    pd_des, _ = task_rates(target)
    if config.adaptive:
        lam2 = manipulability_damping(jnp.abs(t.det_J), gains.lam, gains.w0)
    else:
        lam2 = gains.lam**2
    qd_ref = damped_least_squares(t.J, pd_des + gains.K_ik * e, lam2)
    if has_null_space(t.J):
        qd_ref = qd_ref + null_space_velocity(t.J, state.q, state.q_rest, config.null_gain)
    qdd_ref = (qd_ref - state.qd) / config.dt
    (qr, qdr, integral), log = track_reference(nominal, real, gains, config, state, state.q, qd_ref, qdd_ref, target)
    q_next = state.q + config.dt * qd_ref
    if real is None:
        qr, qdr = q_next, qd_ref
    return state._replace(q=q_next, qd=qd_ref, qr=qr, qdr=qdr, integral=integral), log


def default_dls_gains(plant: str = "real", dt: float = DT, robot: Robot | None = None) -> DLSGains:
    """Default gains, constant damping lambda = DLS_LAMBDA (the same for either plant).

    Args:
      plant: "real" or "nominal" (unused: the same gains).
      dt: control period [s].
      robot: the arm, for its nv (default: 6 joints, eq. (25)'s NRIC gains).

    Returns:
      The `DLSGains`.
    """
    return make_dls_gains(lam=DLS_LAMBDA, dt=dt, nv=NV if robot is None else robot.nv)


def default_dls_adaptive_gains(plant: str = "real", dt: float = DT, robot: Robot | None = None) -> DLSGains:
    """Default gains, adaptive damping up to DLS_ADAPTIVE_LAMBDA_MAX below w0 = DLS_ADAPTIVE_W0.

    Args:
      plant: "real" or "nominal" (unused: the same gains).
      dt: control period [s].
      robot: the arm, for its nv (default: 6 joints, eq. (25)'s NRIC gains).

    Returns:
      The `DLSGains`.
    """
    return make_dls_gains(lam=DLS_ADAPTIVE_LAMBDA_MAX, w0=DLS_ADAPTIVE_W0, dt=dt, nv=NV if robot is None else robot.nv)


def dls(nominal: Robot, real: Robot | None = None, gains: DLSGains | None = None,
        config: BaselineConfig | None = None) -> Controller:
    """Damped least squares (constant lambda) as a `Controller`.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None to judge the reference motion.
      gains: the `DLSGains` (default: `default_dls_gains` for the plant driven).
      config: static configuration (default: `BaselineConfig()`).

    Returns:
      The `Controller(init, step, dt)`.
    """
    gains = default_dls_gains(plant="nominal" if real is None else "real", robot=nominal) if gains is None else gains
    config = BaselineConfig() if config is None else config
    return Controller(init=tracking_init(nominal, real, gains, config), step=functools.partial(dls_step, nominal, real, gains, config), dt=config.dt)


def dls_adaptive(nominal: Robot, real: Robot | None = None, gains: DLSGains | None = None,
        config: BaselineConfig | None = None) -> Controller:
    """Damped least squares (adaptive lambda) as a `Controller`.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None to judge the reference motion.
      gains: the `DLSGains` (default: `default_dls_adaptive_gains` for the plant driven).
      config: static configuration (default: `BaselineConfig(adaptive=True)`).

    Returns:
      The `Controller(init, step, dt)`.
    """
    gains = default_dls_adaptive_gains(plant="nominal" if real is None else "real", robot=nominal) if gains is None else gains
    config = BaselineConfig(adaptive=True) if config is None else config
    return Controller(init=tracking_init(nominal, real, gains, config), step=functools.partial(dls_step, nominal, real, gains, config), dt=config.dt)
