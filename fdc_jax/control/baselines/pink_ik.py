"""The Pink peer: Pink's QP differential IK (on Pinocchio) with FDC's limits, replayed on our plants.

Pink (github.com/stephane-caron/pink) solves, each control period, the QP of
`fdc_jax.control.baselines.qp_ik` in its own terms: a `FrameTask` on the end-effector frame (target
the pose one period ahead, p + dt v, exp(dt w) R; error log(T_bt) in the body frame, Jacobian
-Jlog6 J_b), a `PostureTask` for nv > 6, and the limits `ConfigurationLimit`, `VelocityLimit`,
`AccelerationLimit` (|qdd| <= qdd_max and the braking bound |qd| <= sqrt(2 qdd_max d) to the joint
range), solved by qpsolvers' daqp. It runs in a Python loop over the trajectory (`pink_reference`):
its joint reference does not depend on the plant (like DLS's, it is integrated open loop), so the
plant is then rolled out over the recorded reference by the same `track_reference` as the other
peers (`replay`): the same plants, NRIC and `Metrics`. Pink, Pinocchio, qpsolvers and daqp are the
optional `peers` extra.
"""

from __future__ import annotations

import functools
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.baselines.common import BaselineConfig, track_reference
from fdc_jax.control.baselines.qp_ik import QPGains
from fdc_jax.control.controller import Controller, StepLog
from fdc_jax.control.targets import TargetSample, Trajectory
from fdc_jax.model import so3
from fdc_jax.model.pinocchio_model import to_pinocchio
from fdc_jax.model.robot import Robot

PINK_SOLVER = "daqp"
# daqp's default primal tolerance (1e-6) is absolute, on dq = dt qd: at 2 kHz that is 2e-3 rad/s of
# velocity, or 8 rad/s^2 of acceleration, a slack the solver may take on bounds that are themselves
# 5-40 rad/s^2. 1e-12 keeps the bounds to 1e-5 of the limits.
PINK_PRIMAL_TOL = 1e-12  # [rad]


class PinkReference(NamedTuple):
    """Pink's joint reference over a trajectory."""

    q: np.ndarray  # (T, nv) q_ref at each step [rad]; NaN from a failed solve on
    qd: np.ndarray  # (T, nv) qd_ref commanded at each step [rad/s]
    failed_step: int  # first step whose QP had no solution (-1 if none)
    wall_s: float  # [s] time of the Python loop


def pink_available() -> str | None:
    """Why the Pink peer cannot run here (one line), or None."""
    try:
        import pink  # noqa: F401
        import pinocchio  # noqa: F401
        import qpsolvers
    except ImportError as exc:
        return f"the pink peer needs the optional peers extra (pip install -e .[peers]): {exc}"
    if PINK_SOLVER not in qpsolvers.available_solvers:
        return f"the pink peer needs the QP solver {PINK_SOLVER} (pip install -e .[peers])"
    return None


def pink_problem(nominal: Robot, gains: QPGains, q0):
    """Pink's configuration, tasks and limits for `nominal` with `gains`, at q0.

    Args:
      nominal: the nominal arm.
      gains: the `QPGains` (costs, gains, limits).
      q0: (nv,) start posture [rad].

    Returns:
      (configuration, frame_task, tasks, limits, acceleration_limit).
    """
    import pink
    from pink.limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
    model, frame = to_pinocchio(nominal)
    configuration = pink.Configuration(model, model.createData(), np.asarray(q0, dtype=np.float64))
    g = jax.device_get(gains)
    cost = np.asarray(g.cost)
    task = pink.FrameTask(frame, position_cost=float(cost[0]), orientation_cost=float(cost[3]),
                          gain=float(g.gain), lm_damping=0.0)
    tasks = [task]
    if nominal.nv > 6:
        posture = pink.PostureTask(cost=float(g.posture_cost), gain=float(g.posture_gain))
        posture.set_target(np.asarray(q0, dtype=np.float64))
        tasks.append(posture)
    accel = AccelerationLimit(model, np.asarray(g.qdd_max, dtype=np.float64))
    limits = [ConfigurationLimit(model, config_limit_gain=float(g.config_gain)),
              VelocityLimit(model, np.asarray(g.qd_max, dtype=np.float64)), accel]
    return configuration, task, tasks, limits, accel


def pink_reference(nominal: Robot, gains: QPGains, traj: Trajectory, dt: float) -> PinkReference:
    """Pink's QP IK over `traj`, one period at a time, from traj.q0 (a Python loop).

    Args:
      nominal: the nominal arm.
      gains: the `QPGains`.
      traj: the `Trajectory` (T samples at dt).
      dt: control period [s].

    Returns:
      The `PinkReference`.

    Raises:
      ImportError: without the `peers` extra.
    """
    import pinocchio as pin
    from pink import solve_ik
    from pink.exceptions import PinkError
    from qpsolvers.exceptions import QPError
    configuration, task, tasks, limits, accel = pink_problem(nominal, gains, traj.q0)
    damping = float(gains.damping)
    p, R, v, w = (np.asarray(x, dtype=np.float64) for x in (traj.p, traj.R, traj.v, traj.w))
    T, nv = p.shape[0], nominal.nv
    Q, QD = np.full((T, nv), np.nan), np.full((T, nv), np.nan)
    failed = -1
    start = time.perf_counter()
    for k in range(T):
        task.set_target(pin.SE3(np.asarray(so3.exp(dt * w[k])) @ R[k], p[k] + dt * v[k]))
        try:
            qd = solve_ik(configuration, tasks, dt, solver=PINK_SOLVER, damping=damping, limits=limits,
                          safety_break=False, primal_tol=PINK_PRIMAL_TOL)
        except (PinkError, QPError, ValueError):
            failed = k
            break
        Q[k], QD[k] = configuration.q, qd
        accel.set_last_integration(qd, dt)
        configuration.integrate_inplace(qd, dt)
    return PinkReference(Q, QD, failed, time.perf_counter() - start)


class ReplayState(NamedTuple):
    """A recorded joint reference being followed by the plant."""

    k: jax.Array  # () step index
    q: jax.Array  # (nv,) q_ref of the next step [rad]
    qd: jax.Array  # (nv,) last qd_ref [rad/s]
    qr: jax.Array  # (nv,) real-plant joint angles (the reference without a real plant)
    qdr: jax.Array  # (nv,) real-plant joint velocities
    integral: jax.Array  # (nv,) NRIC integral of q_ref - q_r [rad s]


def replay_step(nominal: Robot, real: Robot | None, gains, config: BaselineConfig, q_ref, qd_ref,
                state: ReplayState, target: TargetSample) -> tuple[ReplayState, StepLog]:
    """Follow step k of a recorded reference: `track_reference` at (q_ref[k], qd_ref[k]). Pure.

    qdd_ref = (qd_ref[k] - qd_ref[k-1]) / dt, as the QP peers difference it. A NaN in the
    reference (a failed solve) makes the state non-finite, which the rollout flags as diverged.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None.
      gains: NRIC gains (Ka, Kp, Ki).
      config: static configuration (backend, dt).
      q_ref: (T, nv) recorded joint reference [rad].
      qd_ref: (T, nv) recorded reference velocity [rad/s].
      state: the `ReplayState`.
      target: the `TargetSample` at this step.

    Returns:
      (next `ReplayState`, `StepLog`).
    """
    k = state.k
    q, qd = q_ref[k], qd_ref[k]
    qdd = (qd - state.qd) / config.dt
    (qr, qdr, integral), log = track_reference(nominal, real, gains, config, state, q, qd, qdd, target)
    q_next = q_ref[jnp.minimum(k + 1, q_ref.shape[0] - 1)]
    if real is None:
        qr, qdr = q + config.dt * qd, qd
    return ReplayState(k=k + 1, q=q_next, qd=qd, qr=qr, qdr=qdr, integral=integral), log


def replay(nominal: Robot, real: Robot | None, gains, config: BaselineConfig, q_ref, qd_ref) -> Controller:
    """A recorded reference (`pink_reference`) followed on the plant, as a `Controller`.

    Args:
      nominal: the nominal arm.
      real: the real plant, or None to judge the reference motion.
      gains: NRIC gains (Ka, Kp, Ki), e.g. the `QPGains`.
      config: static configuration.
      q_ref: (T, nv) joint reference [rad].
      qd_ref: (T, nv) reference velocity [rad/s].

    Returns:
      The `Controller(init, step, dt)`.
    """
    def init(q0):
        z = jnp.zeros_like(q0)
        return ReplayState(k=jnp.zeros((), jnp.int32), q=q0, qd=z, qr=q0, qdr=z, integral=z)

    return Controller(init=init, step=functools.partial(replay_step, nominal, real, gains, config, q_ref, qd_ref),
                      dt=config.dt)
