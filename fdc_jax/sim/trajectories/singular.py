"""Singular paths: straight task-space lines through exactly singular poses, and the joint-path crossings."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import DT
from fdc_jax.control.targets import Trajectory
from fdc_jax.model import ik, so3
from fdc_jax.model.robot import Robot
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim.trajectories.joint_paths import from_joint_path
from fdc_jax.sim.trajectories.timing import A2, A3, _robot, _times, _traj, sweep



class SingularSpec(NamedTuple):
    """A joint path q(sigma) = q_singular + sigma d + sigma^2 c through a singular posture (sigma = 0)."""

    kind: str  # 'wrist' | 'elbow' | 'shoulder'
    q_singular: np.ndarray  # (nv,) exactly singular posture, q4 = 0 [rad]
    d: np.ndarray  # (nv,) first-order direction [rad]; d4 free since q4(0) = 0
    c: np.ndarray  # (nv,) second-order term [rad] (elbow: q3 = -A sigma^2 touches the stretch)
    t_start: float  # [s] motion starts (sigma = -1 held before)
    t_move: float  # [s] motion length; sigma = 0 at t_start + (i + 1/2) t_move / passes
    passes: int  # 1: -1 -> +1; 2: -1 -> +1 -> -1 (meets the singularity twice)


def shoulder_q2(q3: float) -> float:
    """q2 putting the wrist point above the base axis: a2 sin q2 + a3 sin(q2 + q3) = 0.

    Args:
      q3: elbow angle [rad].

    Returns:
      q2 [rad].
    """
    return float(np.arctan2(-A3 * np.sin(q3), A2 + A3 * np.cos(q3)))


def singular_crossing(robot: Robot, spec: SingularSpec, duration: float, dt: float = DT) -> Trajectory:
    """The task-space trajectory of `spec` over [0, duration]; q0 = q(sigma(0)).

    Args:
      robot: the arm.
      spec: the `SingularSpec` joint path.
      duration: length [s].
      dt: sample period [s].

    Returns:
      The `Trajectory`.
    """
    t = _times(duration, dt)
    sg, dsg, ddsg = sweep(t, spec.t_start, spec.t_move, spec.passes)
    qs, d, c = (np.asarray(x, dtype=np.float64) for x in (spec.q_singular, spec.d, spec.c))
    tangent = d + 2 * c * sg[:, None]  # dq / dsigma
    q = qs + d * sg[:, None] + c * sg[:, None] ** 2
    qd = tangent * dsg[:, None]
    qdd = tangent * ddsg[:, None] + 2 * c * dsg[:, None] ** 2
    return from_joint_path(robot, q, qd, qdd, dt)


_chain_terms = jax.jit(functools.partial(robot_terms, backend="chain"))  # one compile, not op by op per line

LOST_BLEND = 0.5  # tan of the angle between a singular line and the arm's reachable twists
LINE_SCALE = 0.2  # [m] per rad: weighs rotation against translation in twist norms


def _weighted(x):
    return np.concatenate([x[:3], LINE_SCALE * x[3:]])


def singular_line(robot: Robot, spec: SingularSpec, duration: float, dt: float = DT,
                  blend: float = LOST_BLEND) -> Trajectory:
    """A straight task-space line through the singular pose of `spec`, partly along the lost twist.

    With P*, R* the tcp pose at spec.q_singular and J* its Jacobian there, the twist direction is
    u = r + blend * n (unit vectors in the norm |(v, 0.2 m * w)|): r = J* spec.d is a motion the arm
    can make, n the left singular vector of J* for its zero singular value, the motion it cannot.
    The pose is p = P* + sigma L u_v, R = exp(sigma L u_w) R*, a line in position and a geodesic in
    orientation, with L = |J* d| (so sigma = +-1 lies about as far as the joint step d reaches) and
    sigma(t) the minimum-jerk passes of `sweep`: v = sigma' L u_v, w = sigma' L u_w (world frame),
    a, dw likewise with sigma''. The nominal robot starts at the IK solution of sigma(0) nearest
    q* - d. Near sigma = 0 no joint motion produces the commanded twist, so exact tracking would
    need unbounded joint rates: the case the paper's impedance reshaping is for. The lost side of
    an elbow line leaves the workspace (sign of n chosen so that the start is reachable).

    Args:
      robot: the arm.
      spec: the `SingularSpec` (q_singular, d, timing).
      duration: length [s].
      dt: sample period [s].
      blend: weight of the lost twist n in u.

    Returns:
      The `Trajectory`.
    """
    with jax.enable_x64(True):
        r64 = ik.as_float64(robot)
        qs = np.asarray(spec.q_singular, dtype=np.float64)
        terms = jax.device_get(_chain_terms(r64, jnp.asarray(qs), jnp.zeros(robot.nv)))
    J, P, Rs = (np.asarray(x, dtype=np.float64) for x in (terms.J, terms.p, terms.R))
    W = np.diag([1, 1, 1, LINE_SCALE, LINE_SCALE, LINE_SCALE])
    U, _, _ = np.linalg.svd(W @ J)
    r = W @ J @ np.asarray(spec.d, dtype=np.float64)
    L = float(np.linalg.norm(r))
    n = U[:, -1]
    t = _times(duration, dt)
    sg, dsg, ddsg = sweep(t, spec.t_start, spec.t_move, spec.passes)
    last_err = None
    for sign in (1.0, -1.0):
        u = r / L + sign * blend * n
        u = np.linalg.solve(W, u / np.linalg.norm(u)) * L  # back to (m, rad) per unit sigma
        p = P + sg[:, None] * u[:3]
        R = so3.axis_angle(u[3:] / max(np.linalg.norm(u[3:]), 1e-300), sg * np.linalg.norm(u[3:])) @ Rs
        try:
            q0 = ik.solve_ik(robot, p[0], R[0], qs - np.asarray(spec.d) * abs(sg[0])).q
        except ValueError as exc:
            last_err = exc
            continue
        v, w = dsg[:, None] * u[:3], dsg[:, None] * u[3:]
        a, dw = ddsg[:, None] * u[:3], ddsg[:, None] * u[3:]
        return _traj(t, p, R, v, w, a, dw, q0)
    raise ValueError(f"singular_line: the start of the {spec.kind} line is out of reach ({last_err})")


def _deg(*x):
    return np.deg2rad(np.asarray(x, dtype=np.float64))


WRIST_SPEC = SingularSpec("wrist", _deg(0, -10, -110, 0, 0, 0), _deg(10, 5, -5, 10, 30, -10),
                          np.zeros(6), 0.0, 1.0, 1)
ELBOW_SPEC = SingularSpec("elbow", _deg(0, -50, 0, 0, -90, 0), _deg(10, -10, 0, 0, -10, 10),
                          _deg(0, 0, -30, 0, 0, 0), 0.0, 1.0, 2)
SHOULDER_SPEC = SingularSpec("shoulder", np.array([0, shoulder_q2(-np.pi / 2), -np.pi / 2, 0, -np.pi / 2, 0]),
                             _deg(20, -15, 0, 10, -10, 10), np.zeros(6), 0.0, 1.0, 2)


def wrist_fig5(robot: Robot | None = None, duration: float = 4.0, dt: float = DT) -> Trajectory:
    """Fig. 5: the fifth joint stretches through q5 = 0, where axes 4 and 6 become parallel.

    A `singular_line` through the tcp pose at q* = (0, -10, -110, 0, 0, 0) deg, reachable part along
    J* d with d = (10, 5, -5, 10, 30, -10) deg (the tool swinging from q5 = -30 to +30 deg); sigma:
    -1 -> +1 in one minimum-jerk pass over `duration`, at the singular pose at duration / 2.

    Args:
      robot: the arm (default: the Indy7).
      duration: length [s].
      dt: sample period [s].

    Returns:
      The `Trajectory`.
    """
    return singular_line(_robot(robot), WRIST_SPEC._replace(t_move=duration), duration, dt)


def singular_paths(robot: Robot | None = None, duration: float = 6.0, dt: float = DT
                   ) -> dict[str, Trajectory]:
    """Fig. 8: wrist, elbow and shoulder paths, each meeting its singularity twice.

    Each is a `singular_line` out and back: sigma -1 -> +1 -> -1 in two minimum-jerk passes over
    `duration`, at the singular pose (sigma = 0) at duration / 4 and 3 duration / 4.

    - 'wrist': q* = (0, -10, -110, 0, 0, 0) deg (q5 = 0), d as in `wrist_fig5`;
    - 'elbow': q* = (0, -50, 0, 0, -90, 0) deg (q3 = 0, arm stretched), d = (10, -10, 0, 0, -10, 10):
      the lost twist is the stretch, so the far half of the line lies outside the workspace;
    - 'shoulder': q* = (0, 37.87, -90, 0, -90, 0) deg (wrist point above the base axis),
      d = (20, -15, 0, 10, -10, 10) deg.

    Args:
      robot: the arm (default: the Indy7).
      duration: length of each path [s].
      dt: sample period [s].

    Returns:
      {"wrist" | "elbow" | "shoulder": `Trajectory`}.
    """
    robot = _robot(robot)
    return {s.kind: singular_line(robot, s._replace(t_move=duration), duration, dt)
            for s in (WRIST_SPEC._replace(passes=2), ELBOW_SPEC._replace(c=np.zeros(6)), SHOULDER_SPEC)}


