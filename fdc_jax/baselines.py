"""Baselines for FDC: inverse-Jacobian H-infinity PID, damped least squares, Jacobian transpose.

Each controller is a pure step of the same form as `fdc_jax.controller.fdc_step`,

    step(nominal, real, gains, config, state, target) -> (state, StepLog),

which ``functools.partial(step, nominal, real, gains, config)`` turns into the ``(state, target)``
step that `fdc_jax.rollout.rollout` scans. `real` is the real plant (models/indy7_real.xml) or None.

- ``"hinf"``: the H-infinity optimal PID of [21], [22] behind Table I, eqs. (26)-(27). Eq. (26) is
  missing from the paper's text; implemented is the inverse-dynamics form of [22] (Park and Chung),
  tau = M_n qdd_ref + C_n(q, qd) qd_ref + g_n + K (qd_ref - qd), with the reference of eq. (27),
  i.e. a PID in the composite error (`hinf_pid_torque`). It maps the task-space reference through
  J^{-1} (a plain solve: near a singularity it blows up, which is what the comparison shows) and
  drives the plant (real if given, else the nominal model) directly. It has no joint-position
  reference: its logs carry q_n = q and (qd_n, qdd_n) = (qd_ref, qdd_ref).
- ``"dls"``, ``"dls_adaptive"``: closed-loop damped-least-squares inverse kinematics with constant or
  manipulability-adaptive damping, integrated at the control period into a joint reference.
- ``"jt"``: the Jacobian-transpose "forward dynamics solver" of the ROS cartesian_controllers
  package: a light virtual arm pulled by a Cartesian PD spring, explicit Euler with 10 % velocity
  damping per internal step.

The joint references of "dls" and "jt" are followed like FDC's nominal trajectory: the feedforward
tau = M_n qdd_ref + C_n qd_ref + g_n (eq. 9 at the reference) plus the NRIC torque of eq. (6) on the
real plant, or, without a real plant, the reference itself is the judged motion (like FDC
nominal-only). In every `StepLog`, q/qd/qdd are the judged robot (the plant when there is one, else
the reference) and q_n/qd_n/qdd_n the joint reference; b = 0 and sat = 1 (no joint damping, no
spring saturation).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax import so3
from fdc_jax.controller import StepLog
from fdc_jax.dynamics import BACKENDS, RobotTerms, robot_terms
from fdc_jax.gains import DT, NV, Limits, _vec
from fdc_jax.impedance import pose_error
from fdc_jax.metrics import Metrics
from fdc_jax.nric import nric_auxiliary_torque, real_plant_step
from fdc_jax.robot import Robot
from fdc_jax.rollout import rollout
from fdc_jax.targets import TargetSample, Trajectory

PLANTS = ("real", "nominal")
NRIC_KA = (400.0, 400.0, 400.0, 400.0, 600.0, 600.0)  # eq. (25) [N m s/rad]
NRIC_KP = (10.0, 10.0, 10.0, 10.0, 20.0, 20.0)  # eq. (25) [1/s]
NRIC_KI = 8.0  # eq. (25) [1/s^2]

# ---- Defaults (see `default_gains`) --------------------------------------------------------
# H-infinity PID, task space: critically damped composite error, Ki = Kp^2 / 4, so that e obeys
# e'' + Kp e' + Ki e = 0 (double pole at -Kp/2) once qd_ref - qd has converged. Kp = 10 1/s, eq.
# (25)'s NRIC Kp on J1-J4 and a decade below the joint loop K/M (100-2400 1/s on the real plant):
# on a 7 cm, 0.33 m/s line from home it tracks like FDC+SPD with NRIC (1.45 vs 1.83 mm max,
# 0.98 vs 1.28 mm mean on the real plant), as in Table I.
HINF_KP = 10.0  # [1/s]
# Joint gain on qd_ref - qd. Real plant: eq. (25)'s Ka, the same velocity gain NRIC closes around
# the same plant. Nominal plant: its wrist is 400x lighter (M_66 = 6e-4 kg m^2), where Ka would make
# the explicit step unstable (dt K / M_ii = 500 >> 2), so K = 200 1/s * diag M_n(home).
HINF_K_REAL = NRIC_KA
HINF_K_NOMINAL = (231.0, 655.0, 165.0, 36.7, 13.0, 0.12)  # [N m s/rad]
# DLS: CLIK gain 100 1/s (dt K = 0.05, the error halves in 7 ms); lambda = 0.05 bounds
# |qd| <= |u| / (2 lambda) = 10 |u| near a singularity; the adaptive form starts damping where eq.
# (17)'s joint damping does, |det J| < a = 1/25 m^3, up to lambda_max = 0.1.
DLS_K_IK = 100.0  # [1/s]
DLS_LAMBDA = 0.05
DLS_ADAPTIVE_LAMBDA_MAX = 0.1
DLS_ADAPTIVE_W0 = 1 / 25  # [m^3]
# Jacobian transpose, cartesian_controllers' values: pd_gains of its example configuration
# (p = 1 translation, 0.5 rotation, d = 0), forward_dynamics link_mass 0.1 kg with 1e-6 kg m^2,
# 1 kg and 1 kg m^2 at the end effector, 0.9 velocity factor, 10 iterations of 0.02 s per cycle.
JT_P = (1.0, 1.0, 1.0, 0.5, 0.5, 0.5)
JT_MAX_DISTANCE = 1.0  # [m] position error clamp of cartesian_motion_controller
JT_MAX_ANGLE = 1.0  # [rad] orientation error clamp


# --------------------------------------------------------------------------------------------
# Gains and configuration
# --------------------------------------------------------------------------------------------

def _pytree(*fields):
    return functools.partial(jax.tree_util.register_dataclass, data_fields=list(fields), meta_fields=[])


class _Replace:
    def replace(self, **fields):
        """A copy with fields replaced (no validation: for traced values inside jit/vmap)."""
        return dataclasses.replace(self, **fields)


@_pytree("K", "Kp", "Ki")
@dataclasses.dataclass(frozen=True)
class HinfGains(_Replace):
    """H-infinity PID, eqs. (26)-(27); diagonal matrices as their diagonals."""

    K: jax.Array  # (6,) joint gain on qd_ref - qd [N m s/rad] (eq. 26)
    Kp: jax.Array  # (6,) task-space proportional [1/s] (eq. 27)
    Ki: jax.Array  # (6,) task-space integral [1/s^2] (eq. 27)


@_pytree("K_ik", "lam", "w0", "Ka", "Kp", "Ki")
@dataclasses.dataclass(frozen=True)
class DLSGains(_Replace):
    """Damped least squares plus the NRIC tracking of eq. (6)."""

    K_ik: jax.Array  # (6,) closed-loop IK gain on the pose error [1/s]
    lam: jax.Array  # () damping lambda (constant) or lambda_max (adaptive), in J's units [m]
    w0: jax.Array  # () manipulability below which the adaptive damping acts [m^3]
    Ka: jax.Array  # (6,) NRIC gain [N m s/rad] (eq. 6)
    Kp: jax.Array  # (6,) NRIC proportional [1/s]
    Ki: jax.Array  # (6,) NRIC integral [1/s^2]


@_pytree("P", "D", "link_mass", "link_inertia", "ee_mass", "ee_inertia", "decay", "Ka", "Kp", "Ki")
@dataclasses.dataclass(frozen=True)
class JTGains(_Replace):
    """Jacobian-transpose forward-dynamics solver (cartesian_controllers) plus NRIC tracking."""

    P: jax.Array  # (6,) Cartesian spring [N/m] x3, [N m/rad] x3
    D: jax.Array  # (6,) Cartesian damper on the differenced error [N s/m] x3, [N m s/rad] x3
    link_mass: jax.Array  # () virtual point mass at each moving link frame [kg]
    link_inertia: jax.Array  # () its isotropic rotational inertia [kg m^2]
    ee_mass: jax.Array  # () virtual point mass at the end effector [kg]
    ee_inertia: jax.Array  # () its isotropic rotational inertia [kg m^2]
    decay: jax.Array  # () velocity factor per internal step (0.9: 10 % damping)
    Ka: jax.Array  # (6,) NRIC gain [N m s/rad] (eq. 6)
    Kp: jax.Array  # (6,) NRIC proportional [1/s]
    Ki: jax.Array  # (6,) NRIC integral [1/s^2]


def make_hinf_gains(Kp=HINF_KP, Ki=None, K=HINF_K_REAL) -> HinfGains:
    """Validated `HinfGains`; Ki defaults to the critically damped Kp^2 / 4.

    Raises ValueError naming the field for wrong shapes, non-finite or non-positive values, and
    for Kp^2 <= 2 Ki (the stability condition of the H-infinity PID [22]).
    """
    Kp = _vec("Kp", Kp, NV)
    Ki = Kp**2 / 4 if Ki is None else _vec("Ki", Ki, NV, allow_zero=True)
    if np.any(np.asarray(Kp) ** 2 <= 2 * np.asarray(Ki)):
        raise ValueError(f"gain 'Ki' must satisfy Kp^2 > 2 Ki, got Kp^2/Ki = "
                         f"{(np.asarray(Kp) ** 2 / np.asarray(Ki)).round(3).tolist()}")
    return HinfGains(K=_vec("K", K, NV), Kp=Kp, Ki=jnp.asarray(Ki))


def make_dls_gains(K_ik=DLS_K_IK, lam=DLS_LAMBDA, w0=DLS_ADAPTIVE_W0, Ka=NRIC_KA, Kp=NRIC_KP,
                   Ki=NRIC_KI, dt: float = DT) -> DLSGains:
    """Validated `DLSGains`. lam = 0 is the plain (pseudo-)inverse. Needs dt K_ik < 2 (stable CLIK)."""
    K_ik = _vec("K_ik", K_ik, NV)
    if np.any(dt * np.asarray(K_ik) >= 2):
        raise ValueError(f"gain 'K_ik' must satisfy dt*K_ik < 2 at dt = {dt}, got {np.asarray(K_ik).tolist()}")
    return DLSGains(K_ik=K_ik, lam=_vec("lam", lam, None, allow_zero=True), w0=_vec("w0", w0, None),
                    Ka=_vec("Ka", Ka, NV, allow_zero=True), Kp=_vec("Kp", Kp, NV, allow_zero=True),
                    Ki=_vec("Ki", Ki, NV, allow_zero=True))


def make_jt_gains(P=JT_P, D=0.0, link_mass=0.1, link_inertia=1e-6, ee_mass=1.0, ee_inertia=1.0,
                  decay=0.9, Ka=NRIC_KA, Kp=NRIC_KP, Ki=NRIC_KI) -> JTGains:
    """Validated `JTGains` (defaults: cartesian_controllers' solver and example PD gains, eq. (25))."""
    decay_ = _vec("decay", decay, None)
    if not float(decay_) <= 1.0:
        raise ValueError(f"gain 'decay' must be in (0, 1], got {float(decay_)}")
    return JTGains(P=_vec("P", P, NV, allow_zero=True), D=_vec("D", D, NV, allow_zero=True),
                   link_mass=_vec("link_mass", link_mass, None), link_inertia=_vec("link_inertia", link_inertia, None),
                   ee_mass=_vec("ee_mass", ee_mass, None), ee_inertia=_vec("ee_inertia", ee_inertia, None),
                   decay=decay_, Ka=_vec("Ka", Ka, NV, allow_zero=True), Kp=_vec("Kp", Kp, NV, allow_zero=True),
                   Ki=_vec("Ki", Ki, NV, allow_zero=True))


@dataclasses.dataclass(frozen=True)
class BaselineConfig:
    """Static switches of the baseline steps (each value compiles its own program)."""

    dt: float = DT  # [s] control period
    backend: str = "auto"  # robot-term backend, see fdc_jax.dynamics
    adaptive: bool = False  # DLS: manipulability-adaptive damping instead of a constant lambda
    internal_dt: float = 0.02  # [s] JT: virtual-model step, independent of dt (as cartesian_controllers)
    iterations: int = 10  # JT: virtual-model steps per control period

    def __post_init__(self):
        for name in ("dt", "internal_dt"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite positive time step [s], got {v}")
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend '{self.backend}': expected one of {', '.join(BACKENDS)}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"iterations must be a positive integer, got {self.iterations!r}")

    def replace(self, **fields) -> "BaselineConfig":
        return dataclasses.replace(self, **fields)


# --------------------------------------------------------------------------------------------
# Shared pieces
# --------------------------------------------------------------------------------------------

class TrackingState(NamedTuple):
    """A joint reference and the real plant that follows it (DLS and JT)."""

    q: jax.Array  # (nv,) joint reference q_ref [rad] (JT: the virtual arm)
    qd: jax.Array  # (nv,) last reference velocity qd_ref [rad/s], for differencing
    v: jax.Array  # (nv,) JT: virtual-arm velocity in internal time [rad/s] (DLS: unused, zero)
    e_prev: jax.Array  # (6,) JT: last internal pose error, for the D term (DLS: unused, zero)
    qr: jax.Array  # (nv,) real-plant joint angles (a copy of q without a real plant)
    qdr: jax.Array  # (nv,) real-plant joint velocities
    integral: jax.Array  # (nv,) NRIC integral of q_ref - q_r [rad s]


class HinfState(NamedTuple):
    """The plant and the integral of the task-space error of eq. (27)."""

    q: jax.Array  # (nv,) plant joint angles [rad]
    qd: jax.Array  # (nv,) plant joint velocities [rad/s]
    integral: jax.Array  # (6,) int e dt [m s] x3, [rad s] x3


def init_tracking_state(q0: jax.Array) -> TrackingState:
    """Reference and real plant at rest at q0; integrals and the JT memory zero."""
    z = jnp.zeros_like(q0)
    return TrackingState(q=q0, qd=z, v=z, e_prev=jnp.zeros(6, q0.dtype), qr=q0, qdr=z, integral=z)


def init_hinf_state(q0: jax.Array) -> HinfState:
    """Plant at rest at q0, integral zero."""
    return HinfState(q=q0, qd=jnp.zeros_like(q0), integral=jnp.zeros(6, q0.dtype))


def _task(target: TargetSample) -> tuple[jax.Array, jax.Array]:
    """Desired task velocity (v, w) and acceleration (a, dw), each (6,)."""
    return jnp.concatenate([target.v, target.w]), jnp.concatenate([target.a, target.dw])


def _no_reshaping(terms: RobotTerms) -> tuple[jax.Array, jax.Array]:
    return jnp.zeros_like(terms.det_J), jnp.ones_like(terms.det_J)  # b = 0, sat = 1


def track_reference(nominal: Robot, real: Robot | None, gains, config: BaselineConfig,
                    state: TrackingState, q_ref, qd_ref, qdd_ref, target: TargetSample):
    """Follow a joint reference like FDC follows q_n: eq. (9) feedforward plus NRIC, eq. (6).

    tau = M_n(q_ref) qdd_ref + C_n(q_ref, qd_ref) qd_ref + g_n(q_ref) + tau_a. Without a real
    plant the reference is the judged motion. Returns ((qr, qdr, integral) next, StepLog).
    """
    tn = robot_terms(nominal, q_ref, qd_ref, config.backend)
    tau_ff = tn.M @ qdd_ref + tn.coriolis + tn.gravity
    b, sat = _no_reshaping(tn)
    if real is None:
        e, _ = pose_error(target, tn, qd_ref)
        log = StepLog(q=q_ref, qd=qd_ref, qdd=qdd_ref, q_n=q_ref, qd_n=qd_ref, qdd_n=qdd_ref, e_pos=e[:3],
                      e_rot=e[3:], det_J=tn.det_J, tau=tau_ff, b=b, sat=sat)
        return (q_ref, qd_ref, state.integral), log
    tr = robot_terms(real, state.qr, state.qdr, config.backend)
    e_nr, edot_nr = q_ref - state.qr, qd_ref - state.qdr
    tau_r = tau_ff + nric_auxiliary_torque(e_nr, edot_nr, state.integral, gains.Ka, gains.Kp, gains.Ki)
    qr_next, qdr_next, qdd_r = real_plant_step(real, tr, state.qr, state.qdr, tau_r, config.dt)
    e, _ = pose_error(target, tr, state.qdr)
    log = StepLog(q=state.qr, qd=state.qdr, qdd=qdd_r, q_n=q_ref, qd_n=qd_ref, qdd_n=qdd_ref, e_pos=e[:3],
                  e_rot=e[3:], det_J=tr.det_J, tau=tau_r, b=b, sat=sat)
    return (qr_next, qdr_next, state.integral + config.dt * e_nr), log


# --------------------------------------------------------------------------------------------
# 1. Inverse-Jacobian H-infinity optimal PID, eqs. (26)-(27)
# --------------------------------------------------------------------------------------------

def coriolis_matrix_times(robot: Robot, q, qd, x, backend: str = "auto") -> jax.Array:
    """C(q, qd) x for the Christoffel-symbol C (the one with Mdot - 2C skew), forward mode.

    The bias c(q, v) = C(q, v) v is a quadratic form Gamma(v, v) in v, with the symmetric bilinear
    form Gamma(a, b) = C(q, a) b = C(q, b) a; so C(q, qd) x = Gamma(qd, x) = (dc/dv at qd)[x] / 2.
    """
    c = lambda v: robot_terms(robot, q, v, backend).coriolis  # noqa: E731
    return 0.5 * jax.jvp(c, (qd,), (x,))[1]


def terms_and_jacobian_rate(robot: Robot, q, qd, backend: str = "auto") -> tuple[RobotTerms, jax.Array]:
    """`robot_terms` at (q, qd) and Jdot (6, nv) = dJ/dq . qd, the rate of the Jacobian, in one pass."""
    terms, rates = jax.jvp(lambda p: robot_terms(robot, p, qd, backend), (q,), (qd,))
    return terms, rates.J


def task_reference(target: TargetSample, e, edot, integral, Kp, Ki) -> tuple[jax.Array, jax.Array]:
    """Eq. (27), task space: pd_ref = pd_des + Kp e + Ki int e, pdd_ref = pdd_des + Kp edot + Ki e."""
    pd_des, pdd_des = _task(target)
    return pd_des + Kp * e + Ki * integral, pdd_des + Kp * edot + Ki * e


def hinf_pid_torque(terms: RobotTerms, C_qd_ref, qd_ref, qdd_ref, qd, K) -> jax.Array:
    """Eq. (26), the H-infinity optimal PID of [22] in inverse-dynamics form [N m].

    .. math::
        \\tau = M_n \\ddot q_{ref} + C_n(q, \\dot q) \\dot q_{ref} + g_n + K (\\dot q_{ref} - \\dot q)

    With eq. (27), qd_ref - qd = J^{-1}(edot + Kp e + Ki int e): K acts on the composite error, so
    without the model terms this is a PID with gains (K Kp, K Ki, K) in the task error.
    """
    return terms.M @ qdd_ref + C_qd_ref + terms.gravity + K * (qd_ref - qd)


def hinf_step(nominal: Robot, real: Robot | None, gains: HinfGains, config: BaselineConfig,
              state: HinfState, target: TargetSample) -> tuple[HinfState, StepLog]:
    """One period of the inverse-Jacobian H-infinity PID (eqs. 26-27) on the plant. Pure.

    qd_ref = J^{-1} pd_ref and qdd_ref = J^{-1} (pdd_ref - Jdot qd_ref) by plain solves (eq. 27
    prints J^{-1} pdd_ref - Jdot qd_ref; the form here is the derivative of J qd_ref = pd_ref). The
    controller knows only the nominal model; the plant is `real` if given, else the nominal model.
    """
    dt, bk = config.dt, config.backend
    tn, Jdot = terms_and_jacobian_rate(nominal, state.q, state.qd, bk)
    e, edot = pose_error(target, tn, state.qd)
    pd_ref, pdd_ref = task_reference(target, e, edot, state.integral, gains.Kp, gains.Ki)
    qd_ref = jnp.linalg.solve(tn.J, pd_ref)
    qdd_ref = jnp.linalg.solve(tn.J, pdd_ref - Jdot @ qd_ref)
    C_qd_ref = coriolis_matrix_times(nominal, state.q, state.qd, qd_ref, bk)
    tau = hinf_pid_torque(tn, C_qd_ref, qd_ref, qdd_ref, state.qd, gains.K)

    plant = nominal if real is None else real
    tp = tn if real is None else robot_terms(real, state.q, state.qd, bk)
    q_next, qd_next, qdd = real_plant_step(plant, tp, state.q, state.qd, tau, dt)
    e_p, _ = pose_error(target, tp, state.qd)
    b, sat = _no_reshaping(tp)
    log = StepLog(q=state.q, qd=state.qd, qdd=qdd, q_n=state.q, qd_n=qd_ref, qdd_n=qdd_ref, e_pos=e_p[:3],
                  e_rot=e_p[3:], det_J=tp.det_J, tau=tau, b=b, sat=sat)
    return HinfState(q_next, qd_next, state.integral + dt * e), log


# --------------------------------------------------------------------------------------------
# 2. Damped least squares
# --------------------------------------------------------------------------------------------

def manipulability_damping(w, lam_max, w0) -> jax.Array:
    """lambda^2 = lambda_max^2 (1 - (w / w0)^2) for w < w0, else 0 (w = sqrt(det J J^T) = |det J|).

    The squared-ratio schedule of Chiaverini, written in Nakamura's manipulability measure w.
    Continuous in w; its w-derivative jumps at w = w0 and is zero above.
    """
    return jnp.where(w < w0, lam_max**2 * (1.0 - (w / w0) ** 2), 0.0)


def damped_least_squares(J, u, lam2) -> jax.Array:
    """qd = J^T (J J^T + lambda^2 I)^{-1} u; lambda = 0 gives the plain inverse J^{-1} u."""
    return J.T @ jnp.linalg.solve(J @ J.T + lam2 * jnp.eye(J.shape[0], dtype=J.dtype), u)


def dls_step(nominal: Robot, real: Robot | None, gains: DLSGains, config: BaselineConfig,
             state: TrackingState, target: TargetSample) -> tuple[TrackingState, StepLog]:
    """One period of closed-loop DLS IK, then the reference is tracked (`track_reference`). Pure.

    .. math::
        \\dot q_{ref} = J^T (J J^T + \\lambda^2 I)^{-1} (v_{des} + K_{ik} e),
        \\quad q_{ref} \\leftarrow q_{ref} + \\Delta t\\, \\dot q_{ref},
        \\quad \\ddot q_{ref} = (\\dot q_{ref,t} - \\dot q_{ref,t-1}) / \\Delta t

    with J, e at q_ref and lambda^2 constant or `manipulability_damping` (config.adaptive).
    """
    t = robot_terms(nominal, state.q, state.qd, config.backend)
    e, _ = pose_error(target, t, state.qd)
    pd_des, _ = _task(target)
    if config.adaptive:
        lam2 = manipulability_damping(jnp.abs(t.det_J), gains.lam, gains.w0)
    else:
        lam2 = gains.lam**2
    qd_ref = damped_least_squares(t.J, pd_des + gains.K_ik * e, lam2)
    qdd_ref = (qd_ref - state.qd) / config.dt
    (qr, qdr, integral), log = track_reference(nominal, real, gains, config, state, state.q, qd_ref, qdd_ref, target)
    q_next = state.q + config.dt * qd_ref
    if real is None:
        qr, qdr = q_next, qd_ref
    return state._replace(q=q_next, qd=qd_ref, qr=qr, qdr=qdr, integral=integral), log


# --------------------------------------------------------------------------------------------
# 3. Jacobian transpose: the forward-dynamics solver of cartesian_controllers
# --------------------------------------------------------------------------------------------

def virtual_model(robot: Robot, link_mass, link_inertia, ee_mass, ee_inertia) -> Robot:
    """The solver's virtual arm on `robot`'s kinematics: a copy of its model with new inertias.

    A point mass `link_mass` with isotropic inertia `link_inertia` at the frame origin of every
    jointed body, and `ee_mass`, `ee_inertia` at the end-effector site (merged into the site's
    body: combined mass, COM and principal inertia, the two-mass term mu (|d|^2 I - d d^T) along d).
    No armature. Traceable in the four arguments (vmap over them).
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
    """x scaled down to norm `max_norm` if longer. Gradient zero along x once clamped."""
    n = so3.safe_norm(x)
    return x * jnp.where(n > max_norm, max_norm / jnp.where(n > max_norm, n, 1.0), 1.0)


def jt_virtual_step(virtual: Robot, gains: JTGains, h: float, backend: str, target: TargetSample, q, v, e_prev):
    """One internal step of the forward-dynamics solver; returns (q, v, e).

    .. math::
        f = P e + D (e - e_{prev}) / h, \\quad \\ddot q = M_v^{-1} J^T f, \\quad
        q \\leftarrow q + h \\dot q, \\quad \\dot q \\leftarrow 0.9 (\\dot q + h \\ddot q)

    (cartesian_controllers' order: the position advances with the old velocity). e is clamped to
    1 m and 1 rad like cartesian_motion_controller's. No gravity, no Coriolis in the virtual arm.
    """
    t = robot_terms(virtual, q, v, backend)
    e = jnp.concatenate([clamp_norm(target.p - t.p, JT_MAX_DISTANCE),
                         clamp_norm(so3.orientation_error(target.R, t.R), JT_MAX_ANGLE)])
    f = gains.P * e + gains.D * (e - e_prev) / h
    qdd = jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(t.M), t.J.T @ f)
    return q + h * v, gains.decay * (v + h * qdd), e


def jt_step(nominal: Robot, real: Robot | None, gains: JTGains, config: BaselineConfig,
            state: TrackingState, target: TargetSample) -> tuple[TrackingState, StepLog]:
    """One control period of the Jacobian-transpose solver, then the reference is tracked. Pure.

    `config.iterations` internal steps of `config.internal_dt` toward the current target give the
    commanded posture q_ref; qd_ref and qdd_ref are its backward differences over dt. With the
    defaults the virtual arm runs 10 x 0.02 s / 0.5 ms = 400 times faster than real time, which is
    what lets a 1 N/m spring on a 1 kg arm track at all. Two departures from the ROS package: the
    virtual arm is not reset to the measured joint positions each cycle (it is the reference, like
    FDC's nominal plant), and no joint-limit clamp is applied. e_prev starts at zero, as in its PD
    (a non-zero D kicks on the first step if the robot starts off the target).
    """
    virtual = virtual_model(nominal, gains.link_mass, gains.link_inertia, gains.ee_mass, gains.ee_inertia)
    body = lambda _, c: jt_virtual_step(virtual, gains, config.internal_dt, config.backend, target, *c)  # noqa: E731
    q_ref, v, e_prev = jax.lax.fori_loop(0, config.iterations, body, (state.q, state.v, state.e_prev))
    qd_ref = (q_ref - state.q) / config.dt
    qdd_ref = (qd_ref - state.qd) / config.dt
    (qr, qdr, integral), log = track_reference(nominal, real, gains, config, state, q_ref, qd_ref, qdd_ref, target)
    return TrackingState(q=q_ref, qd=qd_ref, v=v, e_prev=e_prev, qr=qr, qdr=qdr, integral=integral), log


# --------------------------------------------------------------------------------------------
# Registry and entry point
# --------------------------------------------------------------------------------------------

class Baseline(NamedTuple):
    """What a CLI needs to run a baseline by name."""

    step: Callable  # (nominal, real, gains, config, state, target) -> (state, StepLog)
    init_state: Callable  # q0 -> state
    make_gains: Callable  # (dt, plant) -> default gains
    config: BaselineConfig  # default static configuration


def _hinf_defaults(dt: float = DT, plant: str = "real") -> HinfGains:
    return make_hinf_gains(K=HINF_K_REAL if plant == "real" else HINF_K_NOMINAL)


def _dls_defaults(dt: float = DT, plant: str = "real") -> DLSGains:
    return make_dls_gains(lam=DLS_LAMBDA, dt=dt)


def _dls_adaptive_defaults(dt: float = DT, plant: str = "real") -> DLSGains:
    return make_dls_gains(lam=DLS_ADAPTIVE_LAMBDA_MAX, w0=DLS_ADAPTIVE_W0, dt=dt)


def _jt_defaults(dt: float = DT, plant: str = "real") -> JTGains:
    return make_jt_gains()


BASELINES = {
    "hinf": Baseline(hinf_step, init_hinf_state, _hinf_defaults, BaselineConfig()),
    "dls": Baseline(dls_step, init_tracking_state, _dls_defaults, BaselineConfig()),
    "dls_adaptive": Baseline(dls_step, init_tracking_state, _dls_adaptive_defaults, BaselineConfig(adaptive=True)),
    "jt": Baseline(jt_step, init_tracking_state, _jt_defaults, BaselineConfig()),
}


def _baseline(name: str) -> Baseline:
    if name not in BASELINES:
        raise ValueError(f"unknown baseline '{name}': expected one of {', '.join(BASELINES)}")
    return BASELINES[name]


def default_gains(name: str, dt: float = DT, plant: str = "real"):
    """The default gains of baseline `name`; `plant` ("real" or "nominal") is what the step drives."""
    if plant not in PLANTS:
        raise ValueError(f"unknown plant '{plant}': expected one of {', '.join(PLANTS)}")
    return _baseline(name).make_gains(dt, plant)


def default_config(name: str, **overrides) -> BaselineConfig:
    """The static configuration of baseline `name`, with fields overridden."""
    return _baseline(name).config.replace(**overrides)


def make_step(name: str, nominal: Robot, real: Robot | None, gains, config: BaselineConfig | None = None):
    """The `(state, target) -> (state, StepLog)` step of baseline `name`, for `rollout`."""
    b = _baseline(name)
    return functools.partial(b.step, nominal, real, gains, b.config if config is None else config)


def simulate_baseline(name: str, nominal: Robot, gains, traj: Trajectory, limits: Limits,
                      real: Robot | None = None, config: BaselineConfig | None = None, decimation: int = 1,
                      checkpoint: bool = False) -> tuple[Metrics, StepLog]:
    """Run baseline `name` over one trajectory for one gain set (like `fdc_jax.rollout.simulate`)."""
    b = _baseline(name)
    config = b.config if config is None else config
    step = functools.partial(b.step, nominal, real, gains, config)
    return rollout(step, b.init_state(traj.q0), traj, limits, config.dt, decimation, checkpoint)


simulate_baseline_jit = jax.jit(simulate_baseline, static_argnames=("name", "config", "decimation", "checkpoint"))
