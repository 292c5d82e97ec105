"""What the peers of FDC share: static configuration, the tracking state, the reference-following loop."""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from fdc_jax.control.config import DT, STARTS, Start, check_choice, check_dt
from fdc_jax.control.controller import StepLog
from fdc_jax.control.impedance import pose_error
from fdc_jax.control.nric import follow_reference, held_integral
from fdc_jax.control.nullspace import has_null_space, null_space_projector_T, posture_torque
from fdc_jax.control.targets import TargetSample
from fdc_jax.model.robot import Robot, RobotTerms
from fdc_jax.model.terms import check_backend, robot_terms

PLANTS = ("real", "nominal")
# Self-motion of a redundant arm (nv > 6) in the velocity-level peers: the pull of
# `fdc_jax.control.nullspace.posture_torque` read as a joint velocity, -k (q - q_rest), k in 1/s.
# 1 1/s: the posture error decays in about a second, a decade below the 10 1/s task loops.
NULL_GAIN = 1.0  # [1/s]


class _Replace:
    def replace(self, **fields):
        """A copy with fields replaced (no validation: for traced values inside jit/vmap)."""
        return dataclasses.replace(self, **fields)


@dataclasses.dataclass(frozen=True)
class BaselineConfig:
    """Static switches of the baseline steps (each value compiles its own program)."""

    dt: float = DT  # [s] control period
    backend: str = "auto"  # robot-term backend, see fdc_jax.model.terms
    adaptive: bool = False  # DLS: manipulability-adaptive damping instead of a constant lambda
    internal_dt: float = 0.02  # [s] JT: virtual-model step, independent of dt (as cartesian_controllers)
    iterations: int = 10  # JT: virtual-model steps per control period
    start: Start = "rest"  # "held": the real plant starts holding q0, like ControllerConfig.start
    null_gain: float = NULL_GAIN  # [1/s] self-motion pull to the rest posture q0 (nv > 6 only), ours

    def __post_init__(self):
        check_dt(self.dt)
        check_choice("start", self.start, STARTS)
        if not (self.internal_dt > 0 and math.isfinite(self.internal_dt)):
            raise ValueError(f"internal_dt must be a finite positive time step [s], got {self.internal_dt}")
        check_backend(self.backend)
        if not (self.null_gain >= 0 and math.isfinite(self.null_gain)):
            raise ValueError(f"null_gain must be a finite gain >= 0 [1/s], got {self.null_gain}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"iterations must be a positive integer, got {self.iterations!r}")

    def replace(self, **fields) -> "BaselineConfig":
        return dataclasses.replace(self, **fields)


class TrackingState(NamedTuple):
    """A joint reference and the real plant that follows it (DLS and JT)."""

    q: jax.Array  # (nv,) joint reference q_ref [rad] (JT: the virtual arm)
    qd: jax.Array  # (nv,) last reference velocity qd_ref [rad/s], for differencing
    v: jax.Array  # (nv,) JT: virtual-arm velocity in internal time [rad/s] (DLS: unused, zero)
    e_prev: jax.Array  # (6,) JT: last internal pose error, for the D term (DLS: unused, zero)
    qr: jax.Array  # (nv,) real-plant joint angles (a copy of q without a real plant)
    qdr: jax.Array  # (nv,) real-plant joint velocities
    integral: jax.Array  # (nv,) NRIC integral of q_ref - q_r [rad s]
    q_rest: jax.Array | None = None  # (nv,) rest posture of the null-space term (nv > 6): q0


def init_tracking_state(q0: jax.Array) -> TrackingState:
    """Reference and real plant at rest at q0 (also the rest posture); integrals and the JT memory zero.

    Args:
      q0: (nv,) start posture [rad].

    Returns:
      The `TrackingState`.
    """
    z = jnp.zeros_like(q0)
    return TrackingState(q=q0, qd=z, v=z, e_prev=jnp.zeros(6, q0.dtype), qr=q0, qdr=z, integral=z, q_rest=q0)


def tracking_init(nominal: Robot, real: Robot | None, gains, config: BaselineConfig):
    """The `Controller.init` of a joint-reference peer.

    `init_tracking_state`, or with config.start "held" and a real plant, the NRIC integral that
    holds it at q0 (`held_integral`).

    Args:
      nominal: the nominal arm.
      real: the real plant, or None.
      gains: the peer's gains (Ka, Ki used).
      config: the peer's static configuration.

    Returns:
      init(q0 (nv,)) -> `TrackingState`.
    """
    def init(q0):
        state = init_tracking_state(q0)
        if real is not None and config.start == Start.HELD:
            state = state._replace(integral=held_integral(nominal, real, q0, gains.Ka, gains.Ki, config.backend))
        return state
    return init


def pseudo_inverse_solve(J, u) -> jax.Array:
    """x = J^+ u: J^{-1} u by a plain solve for a square J (nv = 6), else J^T (J J^T)^{-1} u.

    The Moore-Penrose inverse of a full-row-rank 6 x nv Jacobian: the least-norm joint velocity.
    Neither is damped: both blow up at a singularity (the behaviour of the undamped peers). The
    branch is on the static shape, so a 6-joint arm runs exactly the plain solve.

    Args:
      J: (6, nv) Jacobian.
      u: (6,) task vector.

    Returns:
      (nv,) x.
    """
    if not has_null_space(J):
        return jnp.linalg.solve(J, u)
    return J.T @ jnp.linalg.solve(J @ J.T, u)


def null_space_velocity(J, q, q_rest, k) -> jax.Array:
    """N (-k (q - q_rest)): the posture pull of FDC's null-space term, as a joint velocity [rad/s].

    .. math::
        \\dot q_N = N \\dot q_0, \\quad \\dot q_0 = -k (q - q_{rest}), \\quad N = I - J^+ J

    N is `fdc_jax.control.nullspace.null_space_projector_T` with the identity metric (M = I: the
    kinematic projector, J^+ the pseudo-inverse, with its relative floor near a singularity), so
    J qd_N = 0: the term moves no task coordinate. Ours (the paper's arm has no null space); only
    for nv > 6 (callers skip it statically otherwise).

    Args:
      J: (6, nv) Jacobian.
      q: (nv,) joint angles [rad].
      q_rest: (nv,) rest posture [rad].
      k: () pull [1/s].

    Returns:
      (nv,) qd_N [rad/s].
    """
    eye = jnp.eye(J.shape[1], dtype=J.dtype)
    return null_space_projector_T(J, eye).T @ posture_torque(q, jnp.zeros_like(q), q_rest, k, 0.0)


def task_rates(target: TargetSample) -> tuple[jax.Array, jax.Array]:
    """Desired task velocity (v, w) and acceleration (a, dw).

    Args:
      target: the `TargetSample`.

    Returns:
      ((6,) [m/s, rad/s], (6,) [m/s^2, rad/s^2]).
    """
    return jnp.concatenate([target.v, target.w]), jnp.concatenate([target.a, target.dw])


def no_reshaping(terms: RobotTerms) -> tuple[jax.Array, jax.Array]:
    """The reshaping log of a peer without it: joint damping b = 0, spring scale sat = 1.

    Args:
      terms: `RobotTerms` (det_J gives the shape and dtype).

    Returns:
      (b, sat), each shaped like terms.det_J.
    """
    return jnp.zeros_like(terms.det_J), jnp.ones_like(terms.det_J)  # b = 0, sat = 1


def track_reference(nominal: Robot, real: Robot | None, gains, config: BaselineConfig,
                    state: TrackingState, q_ref, qd_ref, qdd_ref, target: TargetSample):
    """Follow a joint reference like FDC follows q_n: eq. (9) feedforward plus NRIC, eq. (6).

    tau = M_n(q_ref) qdd_ref + C_n(q_ref, qd_ref) qd_ref + g_n(q_ref) + tau_a
    (`fdc_jax.control.nric.follow_reference`). Without a real plant the reference is the judged
    motion.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None.
      gains: the peer's gains (NRIC Ka, Kp, Ki).
      config: the peer's static configuration.
      state: the `TrackingState`.
      q_ref: (nv,) joint reference [rad].
      qd_ref: (nv,) reference velocity [rad/s].
      qdd_ref: (nv,) reference acceleration [rad/s^2].
      target: the `TargetSample` at this step.

    Returns:
      ((qr, qdr, integral) next, StepLog).
    """
    tn = robot_terms(nominal, q_ref, qd_ref, config.backend)
    tau_ff = tn.M @ qdd_ref + tn.coriolis + tn.gravity
    b, sat = no_reshaping(tn)
    if real is None:
        e, _ = pose_error(target, tn, qd_ref)
        log = StepLog(q=q_ref, qd=qd_ref, qdd=qdd_ref, q_n=q_ref, qd_n=qd_ref, qdd_n=qdd_ref, e_pos=e[:3],
                      e_rot=e[3:], det_J=tn.det_J, tau=tau_ff, b=b, sat=sat, gov=jnp.zeros_like(sat))
        return (q_ref, qd_ref, state.integral), log
    r = follow_reference(real, gains.Ka, gains.Kp, gains.Ki, config.dt, config.backend, state.qr, state.qdr,
                         state.integral, q_ref, qd_ref, tau_ff, target)
    log = StepLog(q=state.qr, qd=state.qdr, qdd=r.qdd, q_n=q_ref, qd_n=qd_ref, qdd_n=qdd_ref, e_pos=r.e[:3],
                  e_rot=r.e[3:], det_J=r.det_J, tau=r.tau, b=b, sat=sat, gov=jnp.zeros_like(sat))
    return (r.qr, r.qdr, r.integral), log
