"""The paths of a one-command study on any arm: training and held-out sets drawn from seeds.

For the Indy7 the study takes the library's exact singular crossings
(`fdc_jax.sim.trajectories.random_singular`: wrist, elbow and shoulder lines through q4 = 0
postures). For any other arm, its own seeded random singular paths
(`fdc_jax.sim.trajectories.arm_paths.random_paths`, crossings and lines through the kinds
`fdc_jax.model.singularities` finds). Where an arm has no kind found or its paths cannot be
built, joint-space sweeps through its least manipulable postures (ours):

1. M postures uniform in the joint ranges (the model's `jnt_range` shrunk by `RANGE_KEEP`, +-170
   deg where a joint has none); the singularity measure |det J| (6 joints) or
   w = sqrt(det J J^T) (`fdc_jax.model.robot.singularity_measure`) at each;
2. per path, the least measure of `POOL` of them as q*, and a random unit direction d;
3. q(t) = q* + sigma(t) A d, sigma the minimum-jerk sweep -1 -> +1 (`timing.sweep`) over
   `MOVE_FRACTION` of the duration, A as large as keeps the peak |qdot_j| <= `SPEED` qd_max_j and
   |qddot_j| <= `SPEED` qddot_max_j (min-jerk peaks 1.875 D / T and 5.774 D / T^2 for a distance
   D) and the joints inside their ranges;
4. the task-space trajectory is its forward kinematics (`from_joint_path`), so it passes through
   the low-measure posture at mid-path with speeds set from the arm's limits.

Every set comes from its own stream of `numpy.random.default_rng([seed, STREAM])`, so the
training and held-out sets never share a draw and each is deterministic in the seed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdc_jax.control.config import DT

TRAIN_STREAM, HOLDOUT_STREAM, PAYLOAD_STREAM = 0x7A1, 0x4E1D, 0x9A7
RANGE_KEEP = 0.9  # fraction of each joint range the paths keep
POOL = 16  # postures per path among which the least measure is q*
CANDIDATES = 512  # postures drawn per set
SPEED = 0.6  # fraction of qd_max and qddot_max a path's own peaks reach
MOVE_FRACTION = 0.8  # the sweep's share of the duration, centred
_MIN_JERK_V, _MIN_JERK_A = 1.875, 5.7735  # peak speed and acceleration of a unit min-jerk move, x D/T, D/T^2


def is_indy7(robot) -> bool:
    """Whether `robot` is the library's Indy7 model (whose exact singular families exist)."""
    from fdc_jax.model.robot import NOMINAL_MODEL
    return Path(robot.path).resolve() == Path(NOMINAL_MODEL).resolve()


def joint_ranges(robot) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (nv,) [rad] of the model's joint ranges shrunk to `RANGE_KEEP` about their middle."""
    m = robot.mj_model()
    lo, hi = np.full(robot.nv, -np.deg2rad(170.0)), np.full(robot.nv, np.deg2rad(170.0))
    jids = [int(m.dof_jntid[i]) for i in range(robot.nv)]
    for i, j in enumerate(jids):
        if m.jnt_limited[j]:
            lo[i], hi[i] = m.jnt_range[j]
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * RANGE_KEEP
    return mid - half, mid + half


def joint_sweep(qs, d, limits, lo, hi, duration: float, dt: float = DT):
    """(q, qd, qdd) (T, nv) [rad, rad/s, rad/s^2] of q(t) = qs + sigma(t) A d (step 3 of the module
    docstring): the largest A that keeps SPEED x the limits and the ranges [lo, hi]."""
    from fdc_jax.sim.trajectories.timing import sweep
    t = dt * np.arange(int(round(duration / dt)) + 1)
    T = MOVE_FRACTION * duration
    qd_max, qdd_max = np.asarray(limits.qd_max), np.asarray(limits.qdd_max)
    ad = np.maximum(np.abs(d), 1e-12)
    A = SPEED * min(np.min(qd_max * T / (_MIN_JERK_V * 2 * ad)), np.min(qdd_max * T ** 2 / (_MIN_JERK_A * 2 * ad)))
    room = np.minimum(hi - qs, qs - lo) / ad  # both ends of the sweep, qs -+ A d, inside the ranges
    A = min(A, float(np.min(room)))
    s, ds, dds = sweep(t, (duration - T) / 2, T, 1)
    return qs + s[:, None] * A * d, ds[:, None] * A * d, dds[:, None] * A * d


def arm_family(robot, limits, n: int, seed: int, stream: int, duration: float, dt: float = DT):
    """n near-singular joint sweeps of the module docstring: (stacked `Trajectory`, names)."""
    import jax.numpy as jnp
    from fdc_jax.sim.trajectories import from_joint_path, joint_path_kinematics, stack
    rng = np.random.default_rng([int(seed), int(stream)])
    lo, hi = joint_ranges(robot)
    q = lo + rng.uniform(size=(CANDIDATES, robot.nv)) * (hi - lo)
    w = np.abs(joint_path_kinematics(robot, q)[-1])
    out = []
    for _ in range(n):
        pool = rng.choice(CANDIDATES, size=POOL, replace=False)
        qs = np.clip(q[pool[np.argmin(w[pool])]], lo, hi)
        d = rng.normal(size=robot.nv)
        out.append(from_joint_path(robot, *joint_sweep(qs, d / np.linalg.norm(d), limits, lo, hi, duration, dt), dt))
    trajs = stack(out)
    return type(trajs)(*(jnp.asarray(x) for x in trajs)), [f"sweep-{i}" for i in range(n)]


def _stream_seed(seed: int, stream: int) -> int:
    return int(np.random.default_rng([int(seed), int(stream)]).integers(2 ** 31))


def singular_kinds(robot, seed: int):
    """The arm's singular kinds (`fdc_jax.model.singularities.find_singularities`, 256 starts from
    `seed`, the four largest), or () for the Indy7, whose exact families need none."""
    if is_indy7(robot):
        return ()
    from fdc_jax.model.singularities import find_singularities
    return tuple(find_singularities(robot, 256, int(seed))[:4])


def study_path_set(robot, limits, n: int, seed: int, stream: int, duration: float, dt: float = DT, kinds=()):
    """A study's set of n crossings: (stacked `Trajectory`, names). The Indy7's exact singular
    lines (`random_singular`); for another arm its own seeded random singular paths
    (`fdc_jax.sim.trajectories.arm_paths.random_paths` on `kinds`, from `singular_kinds`), and
    `arm_family` where it has no kind or they cannot be built."""
    import jax
    import jax.numpy as jnp
    draw = _stream_seed(seed, stream)
    if is_indy7(robot):
        from fdc_jax.sim.trajectories import random_singular
        trajs = random_singular(draw, n, duration=duration, dt=dt, robot=robot)
        return jax.tree_util.tree_map(jnp.asarray, trajs), [f"crossing-{i}" for i in range(n)]
    if kinds:
        from fdc_jax.sim.trajectories import stack
        from fdc_jax.sim.trajectories.arm_paths import random_paths
        try:
            paths = random_paths(robot, limits, draw, n, duration, dt, kinds)
        except ValueError as exc:
            import warnings
            warnings.warn(f"{exc}: the study draws joint sweeps instead (fdc_jax.studies.arm_paths)", stacklevel=2)
        else:
            trajs = stack([p.traj for p in paths])
            return type(trajs)(*(jnp.asarray(x) for x in trajs)), [p.name for p in paths]
    return arm_family(robot, limits, n, seed, stream, duration, dt)


def payloads(payload_kg: tuple[float, float], n: int, seed: int) -> np.ndarray:
    """(n,) payload masses [kg], uniform in payload_kg, from the held-out stream's payload draw."""
    return np.random.default_rng([int(seed), PAYLOAD_STREAM]).uniform(payload_kg[0], payload_kg[1], int(n))
