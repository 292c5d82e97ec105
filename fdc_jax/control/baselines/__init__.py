"""Baselines for FDC: inverse-Jacobian H-infinity PID, damped least squares, Jacobian transpose.

One module per peer (`hinf`, `dls`, `jt`); each has a pure step of the same form as
`fdc_jax.control.fdc.fdc_step`, ``step(nominal, real, gains, config, state, target) -> (state,
StepLog)``, and a factory that packs it as a `Controller` (`hinf(...)`, `dls(...)`,
`dls_adaptive(...)`, `jt(...)`, or `controller(name, ...)`). `real` is the real plant
(models/indy7_real.xml) or None.

- ``"hinf"``: the H-infinity optimal PID of [21], [22] behind Table I, eqs. (26)-(27). Eq. (26) is
  missing from the paper's text; implemented is the inverse-dynamics form of [22] (Park and Chung),
  tau = M_n qdd_ref + C_n(q, qd) qd_ref + g_n + K (qd_ref - qd), with the reference of eq. (27),
  i.e. a PID in the composite error (`hinf_pid_torque`). It maps the task-space reference through
  J^{-1} (a plain solve: near a singularity it blows up, which is what the comparison shows) and
  drives the plant (real if given, else the nominal model) directly. It has no joint-position
  reference: its logs carry q_n = q and (qd_n, qdd_n) = (qd_ref, qdd_ref).
- ``"dls"``, ``"dls_adaptive"``: closed-loop damped-least-squares inverse kinematics with constant or
  manipulability-adaptive damping, integrated at the control period into a joint reference.
- ``"qp"``, ``"pink"``, ``"drake"`` (`QP_PEERS`, ours): QP differential IK keeping the joint limits
  (velocity, acceleration, the braking bound to the joint ranges), in JAX (`qp_ik`) and through
  Pink (`pink_ik`, a Python loop; the optional `peers` extra); Drake's DoDifferentialInverseKinematics
  (`drake_ik`, a Python loop; the optional `drake` extra): velocity, acceleration and position
  bounds, the commanded direction kept and its speed scaled.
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

from typing import Callable, NamedTuple

from fdc_jax.control.baselines.common import (PLANTS, BaselineConfig, TrackingState, init_tracking_state,
                                              task_rates, track_reference)
from fdc_jax.control.baselines.dls import (DLS_ADAPTIVE_LAMBDA_MAX, DLS_ADAPTIVE_W0, DLS_K_IK, DLS_LAMBDA, DLSGains,
                                           damped_least_squares, default_dls_adaptive_gains, default_dls_gains, dls,
                                           dls_adaptive, dls_step, make_dls_gains, manipulability_damping)
from fdc_jax.control.baselines.hinf import (HINF_K_NOMINAL, HINF_K_REAL, HINF_KP, HinfGains, HinfState,
                                            coriolis_matrix_times, default_hinf_gains, hinf, hinf_pid_torque,
                                            hinf_step, init_hinf_state, make_hinf_gains, task_reference,
                                            terms_and_jacobian_rate)
from fdc_jax.control.baselines.box_qp import box_qp, box_qp_residual
from fdc_jax.control.baselines.qp_ik import QPGains, displacement_bounds, ik_qp, make_qp_gains, qp_ik, qp_ik_step
from fdc_jax.control.baselines.jt import (JT_MAX_ANGLE, JT_MAX_DISTANCE, JT_P, JTGains, clamp_norm,
                                          default_jt_gains, jt, jt_step, jt_virtual_step, make_jt_gains,
                                          virtual_model)
from fdc_jax.control.config import DT
from fdc_jax.control.controller import Controller
from fdc_jax.model.robot import Robot


class Baseline(NamedTuple):
    """What a caller needs to run a peer by name."""

    step: Callable  # (nominal, real, gains, config, state, target) -> (state, StepLog)
    init_state: Callable  # q0 -> state
    make_gains: Callable  # plant -> default gains
    config: BaselineConfig  # default static configuration
    factory: Callable  # (nominal, real, gains, config) -> Controller


BASELINES = {
    "hinf": Baseline(hinf_step, init_hinf_state, default_hinf_gains, BaselineConfig(), hinf),
    "dls": Baseline(dls_step, init_tracking_state, default_dls_gains, BaselineConfig(), dls),
    "dls_adaptive": Baseline(dls_step, init_tracking_state, default_dls_adaptive_gains,
                             BaselineConfig(adaptive=True), dls_adaptive),
    "jt": Baseline(jt_step, init_tracking_state, default_jt_gains, BaselineConfig(), jt),
}


# The limits-aware QP differential-IK peers (ours, after Pink): their gains carry the judged limits
# (`make_qp_gains(limits, nominal)`), so they are rolled out by `fdc_jax.sim.qp_peers`.
QP_PEERS = ("qp", "pink", "drake")


def _baseline(name: str) -> Baseline:
    if name not in BASELINES:
        raise ValueError(f"unknown baseline '{name}': expected one of {', '.join(BASELINES)}")
    return BASELINES[name]


def default_gains(name: str, dt: float = DT, plant: str = "real", robot: Robot | None = None):
    """The default gains of baseline `name`.

    Args:
      name: a key of `BASELINES`.
      dt: control period [s].
      plant: "real" or "nominal", the plant the step drives.
      robot: the nominal arm, for joint-space gains of its size (default: a 6-joint arm).

    Returns:
      The baseline's gains pytree.

    Raises:
      ValueError: for an unknown `name` or `plant`.
    """
    if plant not in PLANTS:
        raise ValueError(f"unknown plant '{plant}': expected one of {', '.join(PLANTS)}")
    return _baseline(name).make_gains(plant=plant, robot=robot)


def default_config(name: str, **overrides) -> BaselineConfig:
    """The static configuration of baseline `name`, with fields overridden.

    Args:
      name: a key of `BASELINES`.
      **overrides: `BaselineConfig` fields to set.

    Returns:
      The `BaselineConfig`.

    Raises:
      ValueError: for an unknown `name`.
    """
    return _baseline(name).config.replace(**overrides)


def controller(name: str, nominal: Robot, real: Robot | None = None, gains=None,
               config: BaselineConfig | None = None) -> Controller:
    """Baseline `name` as a `Controller`.

    Args:
      name: a key of `BASELINES`.
      nominal: the nominal arm.
      real: the real plant, or None to judge the reference motion.
      gains: the baseline's gains (default: those for the plant driven).
      config: static configuration (default: the baseline's).

    Returns:
      The `Controller(init, step, dt)`.

    Raises:
      ValueError: for an unknown `name`.
    """
    b = _baseline(name)
    return b.factory(nominal, real, gains, b.config if config is None else config)
