"""The Drake peer: Drake's DoDifferentialInverseKinematics with FDC's limits, replayed on our plants.

Drake (drake.mit.edu) solves, each control period, from the current q and v_current (the last
commanded velocity):

.. math::
    \\min_{v, \\alpha} -100 \\alpha + \\| P (v - K (q_{nom} - q)) \\|^2 \\quad \\text{s.t.} \\quad
    J v = \\alpha V, \\; 0 \\le \\alpha \\le 1, \\; q_{min} \\le q + v \\Delta t \\le q_{max},
    \\; |v| \\le \\dot q_{max}, \\; |v - v_{current}| \\le \\ddot q_{max} \\Delta t,

with V = ComputePoseDiffInCommonFrame(X_WE, X_WE^+) / dt the dead-beat twist to the target pose one
period ahead (its pose form), P a basis of the null space of J (nv > 6 only) and K = null_gain I
with q_nom = q0: the same self-motion pull as the other peers. Unlike the QP of
`fdc_jax.control.baselines.qp_ik`, it keeps the commanded direction and scales its speed (alpha),
and it has no braking bound to the joint ranges. The limits are `QPGains`' (0.95 x the judged
ones). Where Drake finds no solution (status kNoSolutionFound: while the arm moves, v = 0 is outside
the acceleration box about v_current, and the segment J v = alpha V, alpha in [0, 1], can miss the
box when the commanded direction turns faster than the box lets v follow; or OSQP stopped
unconverged), the reference brakes, v -> 0 by at most qdd_max dt per period (ours; the steps are
counted). Like Pink's, the reference does not depend on the plant, so it is computed in
a Python loop (`drake_reference`) and followed on the plant by
`fdc_jax.control.baselines.pink_ik.replay`. Drake is the optional `drake` extra.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import jax
import numpy as np

from fdc_jax.control.baselines.common import NULL_GAIN
from fdc_jax.control.baselines.qp_ik import QPGains
from fdc_jax.control.targets import Trajectory
from fdc_jax.model import so3
from fdc_jax.model.drake_model import to_drake
from fdc_jax.model.robot import Robot

# Drake solves the QP with OSQP here (no commercial solver). OSQP's default tolerances (1e-3 on v)
# are of the size of the acceleration box qdd_max dt itself at 2 kHz (2e-3 to 1e-2 rad/s): measured,
# Drake then exceeds its acceleration bound by up to 51 % on a Panda elbow crossing. These keep the
# bounds to 1e-14 of the box there, at about 3 ms per period.
DRAKE_OSQP_OPTIONS = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": 1, "max_iter": 100000}


class DrakeReference(NamedTuple):
    """Drake's joint reference over a trajectory."""

    q: np.ndarray  # (T, nv) q_ref at each step [rad]
    qd: np.ndarray  # (T, nv) qd_ref commanded at each step [rad/s]
    stuck_steps: int  # steps Drake reported kStuck (alpha below its threshold: almost no motion)
    braked_steps: int  # steps without a solution, braked instead (ours)
    wall_s: float  # [s] time of the Python loop


def drake_available() -> str | None:
    """Why the Drake peer cannot run here (one line), or None."""
    try:
        import pydrake.multibody.inverse_kinematics  # noqa: F401
    except ImportError as exc:
        return f"the drake peer needs the optional drake extra (pip install -e .[drake]): {exc}"
    return None


def drake_problem(nominal: Robot, gains: QPGains, q0, dt: float, null_gain: float = NULL_GAIN):
    """Drake's plant, end-effector frame, context and parameters for `nominal` with `gains`.

    Args:
      nominal: the nominal arm.
      gains: the `QPGains` (limits).
      q0: (nv,) start posture, also q_nom [rad].
      dt: control period [s].
      null_gain: K of the joint-centering term [1/s] (nv > 6).

    Returns:
      (plant, frame, context, parameters).
    """
    from pydrake.multibody.inverse_kinematics import DifferentialInverseKinematicsParameters
    plant, frame = to_drake(nominal)
    g, nv = jax.device_get(gains), nominal.nv
    params = DifferentialInverseKinematicsParameters(nv, nv)
    params.set_time_step(dt)
    vm, am = (np.asarray(x, dtype=np.float64) for x in (g.qd_max, g.qdd_max))
    params.set_joint_velocity_limits((-vm, vm))
    params.set_joint_acceleration_limits((-am, am))
    params.set_joint_position_limits((np.asarray(g.q_min, np.float64), np.asarray(g.q_max, np.float64)))
    params.set_nominal_joint_position(np.asarray(q0, dtype=np.float64))
    params.set_joint_centering_gain(null_gain * np.eye(nv))
    from pydrake.solvers import OsqpSolver
    options = params.get_mutable_solver_options()
    for key, value in DRAKE_OSQP_OPTIONS.items():
        options.SetOption(OsqpSolver.id(), key, value)
    return plant, frame, plant.CreateDefaultContext(), params


def drake_reference(nominal: Robot, gains: QPGains, traj: Trajectory, dt: float,
                    null_gain: float = NULL_GAIN) -> DrakeReference:
    """Drake's differential IK over `traj`, one period at a time, from traj.q0 (a Python loop).

    Args:
      nominal: the nominal arm.
      gains: the `QPGains`.
      traj: the `Trajectory` (T samples at dt).
      dt: control period [s].
      null_gain: joint-centering gain [1/s] (nv > 6).

    Returns:
      The `DrakeReference`.

    Raises:
      ImportError: without the `drake` extra.
    """
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.inverse_kinematics import (DifferentialInverseKinematicsStatus,
                                                      DoDifferentialInverseKinematics)
    plant, frame, context, params = drake_problem(nominal, gains, traj.q0, dt, null_gain)
    a_dt = dt * np.asarray(jax.device_get(gains.qdd_max), dtype=np.float64)
    p, R, v, w = (np.asarray(x, dtype=np.float64) for x in (traj.p, traj.R, traj.v, traj.w))
    T, nv = p.shape[0], nominal.nv
    Q, QD = np.empty((T, nv)), np.empty((T, nv))
    q, qd = np.asarray(traj.q0, dtype=np.float64).copy(), np.zeros(nv)
    stuck = braked = 0
    start = time.perf_counter()
    for k in range(T):
        plant.SetPositions(context, q)
        plant.SetVelocities(context, qd)
        target = RigidTransform(RotationMatrix(np.asarray(so3.exp(dt * w[k])) @ R[k]), p[k] + dt * v[k])
        result = DoDifferentialInverseKinematics(plant, context, target, frame, params)
        if result.joint_velocities is None:
            qd, braked = np.clip(0.0, qd - a_dt, qd + a_dt), braked + 1
        else:
            qd = np.asarray(result.joint_velocities, dtype=np.float64).ravel()
            stuck += result.status == DifferentialInverseKinematicsStatus.kStuck
        Q[k], QD[k] = q, qd
        q = q + dt * qd
    return DrakeReference(Q, QD, int(stuck), int(braked), time.perf_counter() - start)
