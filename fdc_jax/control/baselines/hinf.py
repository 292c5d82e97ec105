"""The inverse-Jacobian H-infinity optimal PID of [21], [22] behind Table I, eqs. (26)-(27).

Eq. (26) is missing from the paper's text; implemented is the inverse-dynamics form of [22] (Park
and Chung), tau = M_n qdd_ref + C_n(q, qd) qd_ref + g_n + K (qd_ref - qd), with the reference of
eq. (27), i.e. a PID in the composite error (`hinf_pid_torque`). It maps the task-space reference
through J^{-1} (a plain solve: near a singularity it blows up, which is what the comparison shows)
and drives the plant (real if given, else the nominal model) directly. It has no joint-position
reference: its logs carry q_n = q and (qd_n, qdd_n) = (qd_ref, qdd_ref).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.baselines.common import (BaselineConfig, _Replace, no_reshaping, null_space_velocity,
                                              pseudo_inverse_solve, task_rates)
from fdc_jax.control.config import Start
from fdc_jax.control.controller import Controller, StepLog
from fdc_jax.control.gains import NRIC_KA, NV, TASK_DIM, _vec, nric_defaults, pytree_dataclass
from fdc_jax.control.nullspace import has_null_space
from fdc_jax.control.impedance import pose_error
from fdc_jax.control.plants import real_plant_step
from fdc_jax.control.targets import TargetSample
from fdc_jax.model.robot import Robot, RobotTerms
from fdc_jax.model.terms import robot_terms
from fdc_jax.model.linalg import full_precision

# H-infinity PID, task space: critically damped composite error, Ki = Kp^2 / 4, so that e obeys
# e'' + Kp e' + Ki e = 0 (double pole at -Kp/2) once qd_ref - qd has converged. Kp = 10 1/s, eq.
# (25)'s NRIC Kp on J1-J4 and a decade below the joint loop K/M (100-2400 1/s on the real plant),
# so the task-space loop is the slow one. How it tracks against FDC+SPD with NRIC on the real
# plant: docs/paper.md, Table I.
HINF_KP = 10.0  # [1/s]
# Joint gain on qd_ref - qd. Real plant: eq. (25)'s Ka, the same velocity gain NRIC closes around
# the same plant. Nominal plant: its wrist is 400x lighter (M_66 = 6e-4 kg m^2), where Ka would make
# the explicit step unstable (dt K / M_ii = 500 >> 2), so K = 200 1/s * diag M_n(home).
HINF_K_REAL = NRIC_KA
HINF_K_NOMINAL = (231.0, 655.0, 165.0, 36.7, 13.0, 0.12)  # [N m s/rad]
# Another arm's nominal-plant K: the same rule, HINF_K_RATE * diag M_n at its home posture (ours).
HINF_K_RATE = 200.0  # [1/s]

@pytree_dataclass
class HinfGains(_Replace):
    """H-infinity PID, eqs. (26)-(27); diagonal matrices as their diagonals."""

    K: jax.Array  # (nv,) joint gain on qd_ref - qd [N m s/rad] (eq. 26)
    Kp: jax.Array  # (6,) task-space proportional [1/s] (eq. 27)
    Ki: jax.Array  # (6,) task-space integral [1/s^2] (eq. 27)


def make_hinf_gains(Kp=HINF_KP, Ki=None, K=HINF_K_REAL, nv: int = NV) -> HinfGains:
    """Validated `HinfGains`; Ki defaults to the critically damped Kp^2 / 4.

    Args:
      Kp: (6,) or one value, task-space proportional [1/s] (eq. 27).
      Ki: (6,) or one value, task-space integral [1/s^2] (eq. 27), or None for Kp^2 / 4.
      K: (nv,) or one value, joint gain on qd_ref - qd [N m s/rad] (eq. 26).
      nv: joints of the arm.

    Returns:
      The `HinfGains`.

    Raises:
      ValueError: naming the field for wrong shapes, non-finite or non-positive values, and for
        Kp^2 <= 2 Ki (the stability condition of the H-infinity PID [22]).
    """
    Kp = _vec("Kp", Kp, TASK_DIM)
    Ki = Kp**2 / 4 if Ki is None else _vec("Ki", Ki, TASK_DIM, allow_zero=True)
    if np.any(np.asarray(Kp) ** 2 <= 2 * np.asarray(Ki)):
        raise ValueError(f"gain 'Ki' must satisfy Kp^2 > 2 Ki, got Kp^2/Ki = "
                         f"{(np.asarray(Kp) ** 2 / np.asarray(Ki)).round(3).tolist()}")
    return HinfGains(K=_vec("K", K, nv), Kp=Kp, Ki=jnp.asarray(Ki))


class HinfState(NamedTuple):
    """The plant and the integral of the task-space error of eq. (27)."""

    q: jax.Array  # (nv,) plant joint angles [rad]
    qd: jax.Array  # (nv,) plant joint velocities [rad/s]
    integral: jax.Array  # (6,) int e dt [m s] x3, [rad s] x3
    q_rest: jax.Array | None = None  # (nv,) rest posture of the null-space term (nv > 6): q0


def init_hinf_state(q0: jax.Array) -> HinfState:
    """Plant at rest at q0 (also the rest posture), integral zero.

    Args:
      q0: (nv,) start posture [rad].

    Returns:
      The `HinfState`.
    """
    return HinfState(q=q0, qd=jnp.zeros_like(q0), integral=jnp.zeros(6, q0.dtype), q_rest=q0)


def held_hinf_integral(nominal: Robot, real: Robot, gains: HinfGains, q0: jax.Array, backend: str = "auto"):
    """The task integral of eq. (27) that holds the real plant at rest at q0 [m s, rad s].

    At rest on the target, eq. (26) leaves tau = g_n + K J^{-1} Ki int e; it holds the real plant
    when that equals g_r(q0): int e = J(q0) K^{-1} (g_r - g_n) / Ki (the held start of
    `fdc_jax.control.nric.held_integral`, through the task-space integral). For nv > 6, J^+ takes
    J^{-1}'s place and only the part of K^{-1} (g_r - g_n) in J's row space is held (the
    null-space part is not reachable through a task-space integral).

    Args:
      nominal: the nominal arm (the controller's model).
      real: the real plant.
      gains: the `HinfGains`.
      q0: (nv,) start posture [rad].
      backend: `robot_terms` backend.

    Returns:
      (6,) int e [m s] x3, [rad s] x3.
    """
    z = jnp.zeros_like(q0)
    tn = robot_terms(nominal, q0, z, backend)
    dg = robot_terms(real, q0, z, backend).gravity - tn.gravity
    return tn.J @ (dg / gains.K) / gains.Ki


def coriolis_matrix_times(robot: Robot, q, qd, x, backend: str = "auto") -> jax.Array:
    """C(q, qd) x for the Christoffel-symbol C (the one with Mdot - 2C skew), forward mode.

    The bias c(q, v) = C(q, v) v is a quadratic form Gamma(v, v) in v, with the symmetric bilinear
    form Gamma(a, b) = C(q, a) b = C(q, b) a; so C(q, qd) x = Gamma(qd, x) = (dc/dv at qd)[x] / 2.

    Args:
      robot: the arm.
      q: (nv,) joint angles [rad].
      qd: (nv,) joint velocities [rad/s].
      x: (nv,) the vector C multiplies [rad/s].
      backend: `robot_terms` backend.

    Returns:
      (nv,) C(q, qd) x [N m].
    """
    c = lambda v: robot_terms(robot, q, v, backend).coriolis  # noqa: E731
    return 0.5 * jax.jvp(c, (qd,), (x,))[1]


def terms_and_jacobian_rate(robot: Robot, q, qd, backend: str = "auto") -> tuple[RobotTerms, jax.Array]:
    """`robot_terms` at (q, qd) and Jdot = dJ/dq . qd, the rate of the Jacobian, in one pass.

    Args:
      robot: the arm.
      q: (nv,) joint angles [rad].
      qd: (nv,) joint velocities [rad/s].
      backend: `robot_terms` backend.

    Returns:
      (`RobotTerms`, Jdot (6, nv)).
    """
    terms, rates = jax.jvp(lambda p: robot_terms(robot, p, qd, backend), (q,), (qd,))
    return terms, rates.J


def task_reference(target: TargetSample, e, edot, integral, Kp, Ki) -> tuple[jax.Array, jax.Array]:
    """Eq. (27), task space: pd_ref = pd_des + Kp e + Ki int e, pdd_ref = pdd_des + Kp edot + Ki e.

    Args:
      target: the `TargetSample`.
      e: (6,) pose error [m, rad].
      edot: (6,) its rate [m/s, rad/s].
      integral: (6,) int e [m s, rad s].
      Kp: (6,) task-space proportional [1/s].
      Ki: (6,) task-space integral [1/s^2].

    Returns:
      (pd_ref (6,) [m/s, rad/s], pdd_ref (6,) [m/s^2, rad/s^2]).
    """
    pd_des, pdd_des = task_rates(target)
    return pd_des + Kp * e + Ki * integral, pdd_des + Kp * edot + Ki * e


def hinf_pid_torque(terms: RobotTerms, C_qd_ref, qd_ref, qdd_ref, qd, K) -> jax.Array:
    """Eq. (26), the H-infinity optimal PID of [22] in inverse-dynamics form [N m].

    .. math::
        \\tau = M_n \\ddot q_{ref} + C_n(q, \\dot q) \\dot q_{ref} + g_n + K (\\dot q_{ref} - \\dot q)

    With eq. (27), qd_ref - qd = J^{-1}(edot + Kp e + Ki int e): K acts on the composite error, so
    without the model terms this is a PID with gains (K Kp, K Ki, K) in the task error.

    Args:
      terms: nominal `RobotTerms` at (q, qd).
      C_qd_ref: (nv,) C_n(q, qd) qd_ref [N m] (`coriolis_matrix_times`).
      qd_ref: (nv,) reference joint velocity [rad/s].
      qdd_ref: (nv,) reference joint acceleration [rad/s^2].
      qd: (nv,) joint velocity [rad/s].
      K: (nv,) joint gain [N m s/rad].

    Returns:
      (nv,) tau [N m].
    """
    return terms.M @ qdd_ref + C_qd_ref + terms.gravity + K * (qd_ref - qd)


@full_precision
def hinf_step(nominal: Robot, real: Robot | None, gains: HinfGains, config: BaselineConfig,
              state: HinfState, target: TargetSample) -> tuple[HinfState, StepLog]:
    """One period of the inverse-Jacobian H-infinity PID (eqs. 26-27) on the plant. Pure.

    qd_ref = J^{-1} pd_ref and qdd_ref = J^{-1} (pdd_ref - Jdot qd_ref) by plain solves (eq. 27
    prints J^{-1} pdd_ref - Jdot qd_ref; the form here is the derivative of J qd_ref = pd_ref). The
    controller knows only the nominal model; the plant is `real` if given, else the nominal model.
    For nv > 6, J^{-1} becomes the (undamped) pseudo-inverse J^+ (`pseudo_inverse_solve`) and, ours
    as FDC's null-space term, qd_ref gains the posture pull `null_space_velocity` (rest posture q0,
    config.null_gain), which K then drives the plant along.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None.
      gains: the `HinfGains`.
      config: static configuration (backend, dt).
      state: the `HinfState`.
      target: the `TargetSample` at this step.

    Returns:
      (next `HinfState`, `StepLog`).
    """
    dt, bk = config.dt, config.backend
    tn, Jdot = terms_and_jacobian_rate(nominal, state.q, state.qd, bk)
    e, edot = pose_error(target, tn, state.qd)
    pd_ref, pdd_ref = task_reference(target, e, edot, state.integral, gains.Kp, gains.Ki)
    qd_ref = pseudo_inverse_solve(tn.J, pd_ref)
    qdd_ref = pseudo_inverse_solve(tn.J, pdd_ref - Jdot @ qd_ref)
    if has_null_space(tn.J):
        qd_ref = qd_ref + null_space_velocity(tn.J, state.q, state.q_rest, config.null_gain)
    C_qd_ref = coriolis_matrix_times(nominal, state.q, state.qd, qd_ref, bk)
    tau = hinf_pid_torque(tn, C_qd_ref, qd_ref, qdd_ref, state.qd, gains.K)

    plant = nominal if real is None else real
    tp = tn if real is None else robot_terms(real, state.q, state.qd, bk)
    q_next, qd_next, qdd = real_plant_step(plant, tp, state.q, state.qd, tau, dt)
    e_p, _ = pose_error(target, tp, state.qd)
    b, sat = no_reshaping(tp)
    log = StepLog(q=state.q, qd=state.qd, qdd=qdd, q_n=state.q, qd_n=qd_ref, qdd_n=qdd_ref, e_pos=e_p[:3],
                  e_rot=e_p[3:], det_J=tp.det_J, tau=tau, b=b, sat=sat, gov=jnp.zeros_like(sat))
    return state._replace(q=q_next, qd=qd_next, integral=state.integral + dt * e), log


def default_hinf_gains(plant: str = "real", robot: Robot | None = None) -> HinfGains:
    """Default gains for the plant driven: see HINF_K_REAL, HINF_K_NOMINAL.

    A 6-joint arm (or no robot) gets the Indy7's numbers above. Another arm gets, on the real
    plant, the NRIC Ka of `nric_defaults(nv)` and, on the nominal plant, HINF_K_RATE * diag M_n at
    its home posture (`fdc_jax.model.ik.home_posture`), the rule HINF_K_NOMINAL was made by.

    Args:
      plant: "real" or "nominal".
      robot: the nominal arm (for nv and, off six joints, its inertia).

    Returns:
      The `HinfGains`.
    """
    if robot is None or robot.nv == NV:
        return make_hinf_gains(K=HINF_K_REAL if plant == "real" else HINF_K_NOMINAL)
    if plant == "real":
        return make_hinf_gains(K=nric_defaults(robot.nv)[0], nv=robot.nv)
    from fdc_jax.model.ik import home_posture
    q = jnp.asarray(home_posture(robot), robot.model.body_mass.dtype)
    M = robot_terms(robot, q, jnp.zeros_like(q)).M
    return make_hinf_gains(K=HINF_K_RATE * np.diag(np.asarray(M)), nv=robot.nv)


def hinf(nominal: Robot, real: Robot | None = None, gains: HinfGains | None = None,
        config: BaselineConfig | None = None) -> Controller:
    """The H-infinity PID as a `Controller`.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None to drive the nominal model.
      gains: the `HinfGains` (default: `default_hinf_gains` for the plant driven).
      config: static configuration (default: `BaselineConfig()`).

    Returns:
      The `Controller(init, step, dt)`.
    """
    gains = default_hinf_gains(plant="nominal" if real is None else "real", robot=nominal) if gains is None else gains
    config = BaselineConfig() if config is None else config

    def init(q0):
        state = init_hinf_state(q0)
        if real is not None and config.start == Start.HELD:
            state = state._replace(integral=held_hinf_integral(nominal, real, gains, q0, config.backend))
        return state

    return Controller(init=init, step=functools.partial(hinf_step, nominal, real, gains, config), dt=config.dt)
