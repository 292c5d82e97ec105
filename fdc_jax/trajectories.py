"""Task-space pose trajectories at the control period: the paper's test paths, random families, files.

Every builder returns a `Trajectory` sampled at ``dt`` (default 0.5 ms, the 2 kHz of section IV)
with analytic velocities and accelerations. Two constructions are used:

- closed form in task space (regulation, non-singular path): p(t) and R(t) = exp(phi(t) n) R0,
  products of rotations about fixed world axes, so w and dw follow from phi', phi'';
- straight task-space lines through exactly singular poses (the singular paths, `singular_line`):
  p = P* + sigma L u_v, R = exp(sigma L u_w) R*, where (P*, R*) is the tcp pose at a singular
  posture q* and the twist u leans partly (tan = 0.5) into the direction J(q*) cannot produce. No
  joint motion follows such a line exactly through sigma = 0, which is what makes the paper's
  singular cases hard; `singular_crossing` keeps the milder alternative, the forward kinematics of
  a joint path through q*, which an exact-IK controller can follow.

Singular postures have q4 = 0, where the three conditions of the Indy7's det J are exact:
wrist q5 = 0 (axes 4 and 6 parallel), elbow q3 = 0 (arm stretched), shoulder
a2 sin q2 + a3 sin(q2 + q3) = 0 (wrist point above the base axis). The timing law is the
minimum-jerk quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, rest to rest; sigma runs -1 -> +1
(one pass) or -1 -> +1 -> -1 (two passes, C2 at the turn).

Built-in trajectories (nominal model, default arguments; joint angles in degrees; q* the singular
posture met at sigma = 0, d the joint step that sets the reachable part of the line and its length):

============  ==============================  ===================================  ========  ============
name          q* (singular posture)           d (reachable direction)              duration  crossings
============  ==============================  ===================================  ========  ============
regulation    -, home start                   constant target home + 5 cm on x,y,z  0.5 s    -
nonsingular   -, home start                   figure-eight 8 x 15 x 4 cm, tilt      6 s       min |det J|
                                              8 deg about x, 5 about y                        0.042
wrist_fig5    (0,-10,-110,0,0,0)              (10,5,-5,10,30,-10)                  4 s       1 (2.0 s)
wrist         as wrist_fig5                   as wrist_fig5, out and back          6 s       2 (1.5, 4.5 s)
elbow         (0,-50,0,0,-90,0)               (10,-10,0,0,-10,10); the lost side   6 s       2 (1.5, 4.5 s)
                                              leaves the workspace
shoulder      (0,37.87,-90,0,-90,0)           (20,-15,0,10,-10,10)                 6 s       2 (1.5, 4.5 s)
============  ==============================  ===================================  ========  ============

Files (`load_npz`, `save_npz`): ``t`` (T,) [s], ``p`` (T, 3) [m], ``quat`` (T, 4) [w, x, y, z];
optional ``v``, ``w`` (T, 3) [m/s, rad/s, world frame], ``a``, ``dw`` (T, 3), ``q0`` (nv,) [rad].
"""

from __future__ import annotations

import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from fdc_jax import ik, so3
from fdc_jax.dynamics import robot_terms, site_pose
from fdc_jax.robot import Robot, load_robot
from fdc_jax.targets import Trajectory

DT = 0.0005  # [s] control period (2 kHz)
A2, A3 = 0.45, 0.35  # [m] Indy7 upper arm and forearm (shoulder condition a2 s2 + a3 s23 = 0)
_CHUNK = 2048  # samples per compiled kinematics call (one compilation for every length)
_DEG = np.pi / 180.0


def _robot(robot: Robot | None) -> Robot:
    return load_robot() if robot is None else robot


def _times(duration: float, dt: float) -> np.ndarray:
    if not (dt > 0 and duration > 0):
        raise ValueError(f"duration ({duration}) and dt ({dt}) must be positive")
    return dt * np.arange(int(round(duration / dt)) + 1)


def _traj(t, p, R, v, w, a, dw, q0) -> Trajectory:
    """A `Trajectory` of the default JAX float type from float64 NumPy fields."""
    return Trajectory(*(jnp.asarray(x) for x in (t, p, R, v, w, a, dw, q0)))


# --------------------------------------------------------------------------------------------
# Timing laws and rotations
# --------------------------------------------------------------------------------------------

def min_jerk(tau):
    """Minimum-jerk s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and s', s'' (tau clipped to [0, 1])."""
    tau = np.clip(tau, 0.0, 1.0)
    return (tau**3 * (10 - 15 * tau + 6 * tau**2), 30 * tau**2 * (1 - tau) ** 2,
            60 * tau * (1 - 3 * tau + 2 * tau**2))


def sweep(t, t_start: float, t_move: float, passes: int):
    """sigma(t) from -1 to +1 (and back, for each further pass) over [t_start, t_start + t_move].

    Each pass is a minimum-jerk segment of length t_move / passes, so sigma is C2 and at rest at
    both ends; it crosses 0 at t_start + (i + 1/2) t_move / passes. Returns (sigma, sigma', sigma'').
    """
    seg = t_move / passes
    u = (np.asarray(t) - t_start) / seg
    i = np.clip(np.floor(u), 0, passes - 1)
    s, ds, dds = min_jerk(u - i)
    sign = np.where(i % 2 == 0, 1.0, -1.0)
    return sign * (2 * s - 1), sign * 2 * ds / seg, sign * 2 * dds / seg**2


def _rodrigues(phi, n):
    """exp(phi [n]x) for angles phi (T,) about the unit axis n (3,): (T, 3, 3)."""
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    s, c = np.sin(phi)[:, None, None], np.cos(phi)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def _home_pose(robot: Robot):
    p, R = joint_path_kinematics(robot, ik.HOME[None])[:2]
    return p[0], R[0]


# --------------------------------------------------------------------------------------------
# Forward kinematics of joint paths, chunked so that one compilation serves every length
# --------------------------------------------------------------------------------------------

def _vee_skew(M):
    """vee((M - M^T) / 2) over the last two axes."""
    return 0.5 * jnp.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0],
                            M[..., 1, 0] - M[..., 0, 1]], axis=-1)


def _pose_rates(robot: Robot, q, qd, qdd):
    """(p, R, v, w, a, dw, det J) of the site along (q, qd, qdd): first and second forward-mode
    derivatives of the kinematics, v = J_v qd, a = J_v qdd + Jdot_v qd, and likewise w, dw."""
    def rate(q, qd):
        return jax.jvp(lambda x: site_pose(robot, x), (q,), (qd,))

    ((p, R), (v, dR)), (_, (a, ddR)) = jax.jvp(rate, (q, qd), (qd, qdd))
    det = jnp.linalg.det(ik.site_jacobian(robot, q))
    return p, R, v, _vee_skew(dR @ R.T), a, _vee_skew(ddR @ R.T), det


_pose_rates_chunk = jax.jit(jax.vmap(_pose_rates, in_axes=(None, 0, 0, 0)))


def _chunked(fn, robot: Robot | None, *arrays):
    """Apply a jitted vmapped kernel in chunks of `_CHUNK` rows (float64), concatenated (NumPy)."""
    n = arrays[0].shape[0]
    outs = []
    with jax.enable_x64(True):
        r64 = None if robot is None else ik.as_float64(robot)
        for k in range(0, n, _CHUNK):
            part = [np.asarray(x[k:k + _CHUNK], dtype=np.float64) for x in arrays]
            m = part[0].shape[0]
            part = [np.concatenate([x, np.repeat(x[-1:], _CHUNK - m, axis=0)]) for x in part]
            outs.append([np.asarray(y)[:m] for y in fn(r64, *part)])
    return [np.concatenate(col) for col in zip(*outs)]


def joint_path_kinematics(robot: Robot, q, qd=None, qdd=None):
    """NumPy (p, R, v, w, a, dw, det J) along joint samples q, qd, qdd (N, nv); qd, qdd default 0."""
    q = np.asarray(q, dtype=np.float64)
    qd = np.zeros_like(q) if qd is None else qd
    qdd = np.zeros_like(q) if qdd is None else qdd
    return _chunked(_pose_rates_chunk, robot, q, qd, qdd)


def from_joint_path(robot: Robot, q, qd, qdd, dt: float = DT) -> Trajectory:
    """The site trajectory of a joint path q, qd, qdd (T, nv): v = J_v qd, a = J_v qdd + Jdot_v qd, ...

    Exact (forward-mode) derivatives of the forward kinematics; q0 = q[0].
    """
    q = np.asarray(q, dtype=np.float64)
    p, R, v, w, a, dw, _ = joint_path_kinematics(robot, q, qd, qdd)
    return _traj(dt * np.arange(len(q)), p, R, v, w, a, dw, q[0])


# --------------------------------------------------------------------------------------------
# Closed-form task-space paths: Fig. 4 and Fig. 7
# --------------------------------------------------------------------------------------------

def regulation(robot: Robot | None = None, offset=(0.05, 0.05, 0.05), duration: float = 0.5,
               dt: float = DT) -> Trajectory:
    """Fig. 4 pose regulation: start at home, constant target home + `offset` [m], same orientation.

    The target is a step at t = 0 (8.66 cm for the default offset); v = w = a = dw = 0; q0 = home.
    """
    p0, R0 = _home_pose(_robot(robot))
    t = _times(duration, dt)
    n, z = len(t), np.zeros((len(t), 3))
    p = np.broadcast_to(p0 + np.asarray(offset, dtype=np.float64), (n, 3))
    return _traj(t, p, np.broadcast_to(R0, (n, 3, 3)), z, z, z, z, ik.HOME)


def _phase(t, duration: float, ramp: float, cycles: int):
    """Phase theta(t) with rate omega r(t), r a minimum-jerk ramp 0 -> 1 -> 0; theta(T) = 2 pi cycles."""
    omega = 2 * np.pi * cycles / (duration - ramp)
    tau_in, tau_out = t / ramp, (t - (duration - ramp)) / ramp
    s_in, ds_in, _ = min_jerk(tau_in)
    s_out, ds_out, _ = min_jerk(tau_out)
    integ = lambda x: np.clip(x, 0, 1) ** 4 * (2.5 - 3 * np.clip(x, 0, 1) + np.clip(x, 0, 1) ** 2)
    th = np.where(t < ramp, ramp * integ(tau_in), 0.5 * ramp + (t - ramp))
    th = np.where(t > duration - ramp, duration - 1.5 * ramp + ramp * (np.clip(tau_out, 0, 1)
                                                                   - integ(tau_out)), th)
    r = s_in - s_out
    dr = (ds_in - ds_out) / ramp
    return omega * th, omega * r, omega * dr


def nonsingular(robot: Robot | None = None, duration: float = 6.0, dt: float = DT,
                amplitude=(0.04, 0.075, 0.02), tilt=(8.0, 5.0), ramp: float = 1.0,
                cycles: int = 1) -> Trajectory:
    """Fig. 7 non-singular path: a closed figure-eight about home with a two-axis orientation wobble.

    p = p_home + (A_x sin 2th, A_y sin th, A_z sin 2th) [m], R = exp(b_x sin th e_x) exp(b_y sin 2th e_y)
    R_home, with tilt (b_x, b_y) [deg]. The phase th(t) rises from rest over `ramp` [s], runs at a
    constant rate and comes back to rest, closing `cycles` loops at t = duration. q0 = home.
    """
    robot = _robot(robot)
    p0, R0 = _home_pose(robot)
    t = _times(duration, dt)
    ramp = min(ramp, duration / 4)
    th, dth, ddth = _phase(t, duration, ramp, cycles)
    Ax, Ay, Az = amplitude
    s1, c1, s2, c2 = np.sin(th), np.cos(th), np.sin(2 * th), np.cos(2 * th)
    f = np.stack([Ax * s2, Ay * s1, Az * s2], axis=1)
    df = np.stack([2 * Ax * c2, Ay * c1, 2 * Az * c2], axis=1)
    ddf = np.stack([-4 * Ax * s2, -Ay * s1, -4 * Az * s2], axis=1)
    p = p0 + f
    v = df * dth[:, None]
    a = ddf * dth[:, None] ** 2 + df * ddth[:, None]
    # Orientation: R1(phi1) R2(phi2) R0 with phi1 = b_x sin th about e_x, phi2 = b_y sin 2th about e_y.
    bx, by = np.deg2rad(tilt)
    ex, ey = np.eye(3)[0], np.eye(3)[1]
    phi1, dphi1, ddphi1 = bx * s1, bx * c1 * dth, bx * (-s1 * dth**2 + c1 * ddth)
    phi2, dphi2, ddphi2 = by * s2, 2 * by * c2 * dth, by * (-4 * s2 * dth**2 + 2 * c2 * ddth)
    R1, R2 = _rodrigues(phi1, ex), _rodrigues(phi2, ey)
    R = R1 @ R2 @ R0
    w1 = dphi1[:, None] * ex
    u = R1 @ ey  # (T, 3) axis of the second rotation, world frame
    w = w1 + dphi2[:, None] * u
    dw = ddphi1[:, None] * ex + ddphi2[:, None] * u + dphi2[:, None] * np.cross(w1, u)
    q0 = ik.solve_ik(robot, p[0], R[0]).q
    return _traj(t, p, R, v, w, a, dw, q0)


# --------------------------------------------------------------------------------------------
# Singular paths: forward kinematics of joint paths through exactly singular postures
# --------------------------------------------------------------------------------------------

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
    """q2 [rad] putting the wrist point above the base axis: a2 sin q2 + a3 sin(q2 + q3) = 0."""
    return float(np.arctan2(-A3 * np.sin(q3), A2 + A3 * np.cos(q3)))


def singular_crossing(robot: Robot, spec: SingularSpec, duration: float, dt: float = DT) -> Trajectory:
    """The task-space trajectory of `spec` over [0, duration]; q0 = q(sigma(0))."""
    t = _times(duration, dt)
    sg, dsg, ddsg = sweep(t, spec.t_start, spec.t_move, spec.passes)
    qs, d, c = (np.asarray(x, dtype=np.float64) for x in (spec.q_singular, spec.d, spec.c))
    tangent = d + 2 * c * sg[:, None]  # dq / dsigma
    q = qs + d * sg[:, None] + c * sg[:, None] ** 2
    qd = tangent * dsg[:, None]
    qdd = tangent * ddsg[:, None] + 2 * c * dsg[:, None] ** 2
    return from_joint_path(robot, q, qd, qdd, dt)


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
    """
    with jax.enable_x64(True):
        r64 = ik.as_float64(robot)
        qs = np.asarray(spec.q_singular, dtype=np.float64)
        terms = jax.device_get(robot_terms(r64, jnp.asarray(qs), jnp.zeros(robot.nv), backend="chain"))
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
        R = _rodrigues(sg * np.linalg.norm(u[3:]), u[3:] / max(np.linalg.norm(u[3:]), 1e-300)) @ Rs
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
    """
    robot = _robot(robot)
    return {s.kind: singular_line(robot, s._replace(t_move=duration), duration, dt)
            for s in (WRIST_SPEC._replace(passes=2), ELBOW_SPEC._replace(c=np.zeros(6)), SHOULDER_SPEC)}


# --------------------------------------------------------------------------------------------
# Random singularity-crossing families
# --------------------------------------------------------------------------------------------

KINDS = ("wrist", "elbow", "shoulder")
_LIMIT = np.deg2rad(170.0)  # [rad] joint range kept along random paths (model: 175)
_MIN_Z = 0.15  # [m] lowest tcp height along random paths
_MIN_DET = 2e-3  # least |det J| / |sigma|^k along random paths, k = 2 elbow, 1 else (home: 0.055)


def _rng(key) -> np.random.Generator:
    if isinstance(key, (int, np.integer)):
        return np.random.default_rng(int(key))
    data = jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else key
    return np.random.default_rng(np.asarray(data, dtype=np.uint32).ravel().tolist())


def _draw(rng: np.random.Generator, kind: str):
    """A random singular posture of `kind` and a crossing direction (d, c) [rad]."""
    u = lambda lo, hi: rng.uniform(lo, hi) * _DEG
    sgn = lambda: rng.choice([-1.0, 1.0])
    q = np.array([u(-90, 90), u(-60, 60), u(-150, -30), 0.0, sgn() * u(30, 150), u(-90, 90)])
    d = np.array([u(-15, 15) for _ in range(6)])
    c = np.zeros(6)
    if kind == "wrist":
        q[4], d[4] = 0.0, sgn() * u(15, 40)
    elif kind == "elbow":
        # q4 stays 0: with q4 != 0 the stretched-arm singularity moves off q3 = 0.
        q[1], q[2], d[2], d[3], c[2] = sgn() * u(25, 70), 0.0, 0.0, 0.0, -u(15, 35)
    else:
        q[1] = shoulder_q2(q[2])
        d[1] = sgn() * u(10, 25)
    return q, d, c


def random_singular_specs(key, n: int, duration: float = 2.0, dt: float = DT,
                          robot: Robot | None = None, kinds=KINDS) -> list[SingularSpec]:
    """n random `SingularSpec`s, reproducible from `key` (a JAX PRNG key or an int seed).

    Kind uniform over `kinds` (drawn per slot, kept while redrawing). Posture: q1, q6 in +-90, q2 in
    +-60, q3 in [-150, -30], |q5| in [30, 150] deg, q4 = 0, then per kind: wrist q5 = 0; elbow
    q3 = 0, |q2| in [25, 70]; shoulder q2 from `shoulder_q2`. Direction d: +-15 deg per joint, then
    wrist |d5| in [15, 40], shoulder |d2| in [10, 25], elbow d3 = d4 = 0 and q3 = -A sigma^2 with
    A in [15, 35] deg. Timing: one pass of 40-90 % of `duration` from a random start, snapped to dt
    so that sigma = 0 falls on a sample.
    Rejected and redrawn if a joint leaves +-170 deg, the tcp drops below 0.15 m, or
    |det J| < 2e-3 |sigma|^k anywhere (k = 2 for the elbow's touch, 1 for crossings), so that the
    designed crossing is the only singularity on the path.
    """
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise ValueError(f"random_singular_specs: kinds must be a non-empty subset of {KINDS}, got {kinds}")
    n_steps = len(_times(duration, dt)) - 1
    if n < 1 or n_steps < 10:
        raise ValueError(f"random_singular_specs: need n >= 1 and duration >= 10 dt, got n={n}, "
                         f"duration={duration}")
    robot = _robot(robot)
    rng = _rng(key)
    sig = np.linspace(-1, 1, 81)
    sig = sig[sig != 0]
    slot_kinds = [kinds[i] for i in rng.integers(len(kinds), size=n)]
    specs: list[SingularSpec | None] = [None] * n
    while None in specs:
        # Candidates for the open slots, round robin, in batches that fill one kinematics call.
        open_slots = [i for i, s in enumerate(specs) if s is None]
        batch = []
        for j in range(_CHUNK // len(sig)):
            slot = open_slots[j % len(open_slots)]
            qs, d, c = _draw(rng, slot_kinds[slot])
            half = int(rng.integers(int(0.2 * n_steps), int(0.45 * n_steps) + 1))
            start = int(rng.integers(0, n_steps - 2 * half + 1))
            batch.append((slot, SingularSpec(slot_kinds[slot], qs, d, c, start * dt, 2 * half * dt, 1)))
        q = np.concatenate([s.q_singular + sig[:, None] * s.d + sig[:, None] ** 2 * s.c for _, s in batch])
        p, *_, det = joint_path_kinematics(robot, q)
        for j, (slot, s) in enumerate(batch):
            rows = slice(j * len(sig), (j + 1) * len(sig))
            k = 2 if s.kind == "elbow" else 1
            if (specs[slot] is None and np.all(np.abs(q[rows]) <= _LIMIT)
                    and np.min(p[rows, 2]) >= _MIN_Z
                    and np.min(np.abs(det[rows]) / np.abs(sig) ** k) >= _MIN_DET):
                specs[slot] = s
    return specs


def random_singular(key, n: int, duration: float = 2.0, dt: float = DT,
                    robot: Robot | None = None, kinds=KINDS) -> Trajectory:
    """n random singularity-crossing trajectories of equal length, stacked: fields (n, T, ...).

    Each draw of `random_singular_specs` becomes a `singular_line` (q* and d as drawn); a draw whose
    line starts out of reach is replaced by a seeded redraw of the same kind. The same key gives the
    same family.
    """
    robot = _robot(robot)
    specs = random_singular_specs(key, n, duration, dt, robot, kinds)
    base = int(_rng(key).integers(2**31 - 1))
    out = []
    for i, spec in enumerate(specs):
        for attempt in range(100):  # a line whose start is out of reach is redrawn, same kind, seeded
            try:
                out.append(singular_line(robot, spec._replace(c=np.zeros(6)), duration, dt))
                break
            except ValueError:
                spec = random_singular_specs(base + 7919 * (i + 1) + attempt, 1, duration, dt, robot, (spec.kind,))[0]
        else:
            raise ValueError(f"random_singular: no reachable {spec.kind} line after 100 draws")
    return stack(out)


def stack(trajs) -> Trajectory:
    """Stack equal-length trajectories along a new leading axis."""
    trajs = list(trajs)
    if not trajs:
        raise ValueError("stack: no trajectories")
    lengths = {int(tr.t.shape[0]) for tr in trajs}
    if len(lengths) != 1:
        raise ValueError(f"stack: trajectories have different lengths {sorted(lengths)}")
    return jax.tree.map(lambda *x: jnp.stack(x), *trajs)


# --------------------------------------------------------------------------------------------
# det J along a path
# --------------------------------------------------------------------------------------------

class PathIK(NamedTuple):
    """The IK solution along a trajectory (NumPy float64)."""

    t: np.ndarray  # (N,) sample times [s]
    q: np.ndarray  # (N, nv) joint postures [rad]
    det_J: np.ndarray  # (N,) det J at q
    err: np.ndarray  # (N, 6) pose residual at q [m, rad]


def det_j_along(robot: Robot, traj: Trajectory, every: int = 1, check: bool = False) -> PathIK:
    """det J of the IK solution at every `every`-th sample (and the last), warm-started from q0.

    The postures are the branch the nominal robot follows if it tracks the path exactly. A float32
    trajectory rounds its poses by ~3e-8 m, which can put a pose that touches a singularity just
    out of reach; such samples keep a residual of that size (see `err`). With `check`, raises
    ValueError where the residual exceeds 1e-9 m / 1e-8 rad.
    """
    idx = np.unique(np.r_[np.arange(0, traj.t.shape[0], every), traj.t.shape[0] - 1])
    p, R = np.asarray(traj.p, dtype=np.float64)[idx], np.asarray(traj.R, dtype=np.float64)[idx]
    q, err, det = ik.ik_along(robot, p, R, np.asarray(traj.q0, dtype=np.float64), check=check)
    return PathIK(np.asarray(traj.t, dtype=np.float64)[idx], q, det, err)


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------

def quat_to_mat(quat) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) [w, x, y, z] (MuJoCo's convention)."""
    quat = np.asarray(quat, dtype=np.float64)
    out = np.empty((len(quat), 9))
    for k in range(len(quat)):
        mujoco.mju_quat2Mat(out[k], quat[k])
    return out.reshape(-1, 3, 3)


def mat_to_quat(R) -> np.ndarray:
    """Unit quaternions (N, 4) [w, x, y, z] with w >= 0 of rotation matrices (N, 3, 3)."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 9)
    out = np.empty((len(R), 4))
    for k in range(len(R)):
        mujoco.mju_mat2Quat(out[k], R[k])
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(out[:, :1] < 0, -out, out)


_log_chunk = jax.jit(jax.vmap(lambda r, R: (so3.log(R),), in_axes=(None, 0)))


def rotation_vectors(R) -> np.ndarray:
    """log R (N, 3) [rad] of rotations R (N, 3, 3), float64 NumPy (`so3.log`, one compilation)."""
    return _chunked(_log_chunk, None, np.asarray(R, dtype=np.float64))[0]


def _angular_rate(R, dt: float):
    """World angular velocity (T, 3) of samples R (T, 3, 3): log-map differences, like np.gradient."""
    nxt = np.concatenate([R[1:2], R[2:], R[-1:]])  # R_{k+1}, R_{T-1} at the end
    prv = np.concatenate([R[:1], R[:-2], R[-2:-1]])  # R_{k-1}, R_0 at the start
    span = np.full(len(R), 2 * dt)
    span[0] = span[-1] = dt
    rel = nxt @ np.swapaxes(prv, -1, -2)
    return rotation_vectors(rel) / span[:, None]


Q0_POS_TOL = 1e-4  # [m] a file's q0 must put the tcp this close to the first pose
Q0_ROT_TOL = 1e-3  # [rad]


def _fail(path, problem: str):
    raise ValueError(f"load_npz {os.fspath(path)}: {problem}")


def _field(data, path, key: str, shape: tuple, required: bool = True):
    """Array `key` of the archive, checked for a numeric dtype, its shape (-1: any) and NaN/inf."""
    if key not in data.files:
        if required:
            _fail(path, f"missing key '{key}'")
        return None
    try:
        x = data[key]
    except Exception as exc:  # corrupt member, pickled object array, ...
        _fail(path, f"key '{key}' is unreadable ({type(exc).__name__})")
    if x.dtype.kind not in "iuf":
        _fail(path, f"key '{key}' has non-numeric dtype {x.dtype}")
    if len(x.shape) != len(shape) or any(s not in (-1, xs) for s, xs in zip(shape, x.shape)):
        want = tuple("T" if s == -1 else s for s in shape)
        _fail(path, f"key '{key}' has shape {x.shape}, expected {want}".replace("'T'", "T"))
    if not np.all(np.isfinite(x)):
        _fail(path, f"key '{key}' contains NaN or inf")
    return x


def _read(path, nv: int) -> dict:
    """The checked arrays of the file, keyed by name; absent optional ones are None."""
    if not os.path.isfile(path):
        _fail(path, "file not found")
    try:
        with open(path, "rb") as fh:
            data = np.load(fh, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                _fail(path, "unreadable file (not an .npz archive)")
            with data:
                t = _field(data, path, "t", (-1,))
                n = t.shape[0]
                out = {"t": t}
                for key, shape, required in (("p", (n, 3), True), ("quat", (n, 4), True),
                                             ("v", (n, 3), False), ("w", (n, 3), False),
                                             ("a", (n, 3), False), ("dw", (n, 3), False),
                                             ("q0", (nv,), False)):
                    out[key] = _field(data, path, key, shape, required)
    except Exception as exc:  # zip, zlib, header and I/O errors of a damaged or foreign file
        if isinstance(exc, ValueError) and str(exc).startswith("load_npz "):
            raise
        _fail(path, f"unreadable file ({type(exc).__name__})")
    return out


def load_npz(path, dt: float = DT, robot: Robot | None = None) -> Trajectory:
    """Read a pose trajectory file (module docstring) sampled at `dt`; missing fields are derived.

    v, w default to central differences of p and of the log map of R (one-sided at the ends); a, dw
    to differences of v, w; q0 to the IK solution of the first pose from home. Raises ValueError
    with a one-line message naming the problem for a missing or unreadable file, missing keys,
    wrong shapes or dtypes, NaN/inf, fewer than 2 samples, non-increasing time, a step other than
    dt (relative 1e-9, or the resolution of the stored time), quaternions off unit norm by more than
    1e-6, a q0 that misses the first pose (1e-4 m, 1e-3 rad), and a first pose out of reach.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"load_npz: dt must be positive, got {dt}")
    robot = _robot(robot)
    f = _read(path, robot.nv)
    t_raw = f["t"]
    if t_raw.shape[0] < 2:
        _fail(path, f"too short: {t_raw.shape[0]} sample(s), need at least 2")
    steps = np.diff(t_raw.astype(np.float64))
    if np.any(steps <= 0):
        _fail(path, f"time is not strictly increasing (at sample {int(np.argmax(steps <= 0)) + 1})")
    res = float(np.spacing(np.max(np.abs(t_raw)).astype(t_raw.dtype))) if t_raw.dtype.kind == "f" else 0.0
    tol = 1e-9 * dt + 4 * res
    if np.max(np.abs(steps - dt)) > tol:
        k = int(np.argmax(np.abs(steps - dt)))
        _fail(path, f"time step {steps[k]:.9g} s at sample {k + 1} differs from dt = {dt:g} s")
    t, p, quat = (f[k].astype(np.float64) for k in ("t", "p", "quat"))
    norm = np.linalg.norm(quat, axis=1)
    if np.max(np.abs(norm - 1)) > 1e-6:
        k = int(np.argmax(np.abs(norm - 1)))
        _fail(path, f"quaternion at sample {k} has norm {norm[k]:.9g}, expected 1 (+-1e-6)")
    R = quat_to_mat(quat / norm[:, None])
    v = np.gradient(p, dt, axis=0) if f["v"] is None else f["v"].astype(np.float64)
    w = _angular_rate(R, dt) if f["w"] is None else f["w"].astype(np.float64)
    a = np.gradient(v, dt, axis=0) if f["a"] is None else f["a"].astype(np.float64)
    dw = np.gradient(w, dt, axis=0) if f["dw"] is None else f["dw"].astype(np.float64)
    if f["q0"] is not None:
        q0 = f["q0"].astype(np.float64)
        p_q0, R_q0 = joint_path_kinematics(robot, q0[None])[:2]
        dp = np.linalg.norm(p_q0[0] - p[0])
        dr = np.arccos(np.clip((np.trace(R_q0[0].T @ R[0]) - 1) / 2, -1, 1))
        if dp > Q0_POS_TOL or dr > Q0_ROT_TOL:
            _fail(path, f"q0 does not reach the first pose (off by {dp:.3g} m, {dr:.3g} rad)")
    else:
        try:
            q0 = ik.solve_ik(robot, p[0], R[0]).q
        except ValueError as exc:
            _fail(path, f"first pose out of reach ({str(exc).removeprefix('solve_ik: ')})")
    return _traj(t, p, R, v, w, a, dw, q0)


def save_npz(traj: Trajectory, path) -> None:
    """Write `traj` (one, unstacked) as t, p, quat [w, x, y, z], v, w, a, dw, q0.

    Time keeps its own dtype, so that `load_npz` judges the step at its resolution (a float32 time
    axis is off dt by up to an ulp); the other fields are written in float64.
    """
    if np.ndim(traj.t) != 1:
        raise ValueError(f"save_npz: expected one trajectory, got t of shape {np.shape(traj.t)}")
    f64 = lambda x: np.asarray(x, dtype=np.float64)
    np.savez(path, t=np.asarray(traj.t), p=f64(traj.p), quat=mat_to_quat(f64(traj.R)), v=f64(traj.v),
             w=f64(traj.w), a=f64(traj.a), dw=f64(traj.dw), q0=f64(traj.q0))
