"""Study paths of any arm, built from its own singular kinds (`fdc_jax.model.singularities`) and limits.

Our addition (the paper's paths are the Indy7's; `singular.py` keeps them). Every path is timed by
one joint path q(sigma) = q* + sigma d, sigma(t) the minimum-jerk passes of `sweep`, and the families
differ in what the controller is asked to follow:

- ``crossing``: the forward kinematics of q(sigma) through the singular posture q* (exactly
  trackable with bounded joint rates);
- ``line``: the straight task-space line through the singular pose (P*, R*) of q*, leaning
  (tan = `LOST_BLEND`) into the lost direction (`singular_line`): no joint motion follows it
  exactly through sigma = 0;
- ``near``: the same line through a posture `NEAR_OFFSET` rad off q* along the normal of the
  singular set, leaning into its weakest direction: a near miss;
- ``nonsingular``: a straight line (no lean) about a posture whose sigma_min stays above the median
  of the arm's random postures (the lower quartile where no such line is found);
- ``random``: a seeded draw of a kind, a member posture of it, a crossing direction, the family
  (crossing or line) and the start time.

Speed. The crossing direction d = A e (|e|_inf = 1) mixes the kind's normal (weight 1) with a random
tangent (weight `TANGENT`). With P passes over t_move, sigma' peaks at 3.75 P / t_move and sigma''
at 11.55 P^2 / t_move^2 (minimum jerk), so the reference joint motion peaks at

.. math::

    \\max_i \\frac{A |e_i| \\, 3.75 P}{t_{move} \\, \\dot q_{max,i}} = f, \\qquad
    \\max_i \\frac{A |e_i| \\, 11.55 P^2}{t_{move}^2 \\, \\ddot q_{max,i}} \\le f

with f the speed fraction: the swing A is capped at `MAX_SWING` and by the joint ranges, and t_move
is the shortest that keeps both peaks at f of the limits (at most the duration; where the duration
binds, A shrinks instead). For lines the fraction applies to the joint path whose tangent they
follow; their exact inverse kinematics is unbounded at sigma = 0 by design.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import DT
from fdc_jax.control.limits import Limits
from fdc_jax.control.targets import Trajectory
from fdc_jax.model import singularities as sing
from fdc_jax.model.robot import Robot
from fdc_jax.sim.trajectories.singular import LOST_BLEND, SingularSpec, singular_crossing, singular_line
from fdc_jax.sim.trajectories.timing import _times

FAMILIES = ("crossing", "line", "near", "nonsingular", "random")
MAX_SWING = np.deg2rad(30.0)  # [rad] largest joint swing |d|_inf of a path
TANGENT = 0.5  # weight of the random tangent in a crossing direction (normal: 1)
NEAR_OFFSET = 0.05  # [rad] a near line's posture off q* along the normal
PEAK_RATE = 3.75  # max |d sigma / d tau| of one minimum-jerk pass from -1 to +1
PEAK_ACCEL = 20.0 / np.sqrt(3.0)  # max |d2 sigma / d tau2| of that pass
ATTEMPTS = 50  # seeded redraws of a path whose start is out of reach or leaves the ranges


class ArmPath(NamedTuple):
    """One study path of an arm and what it was built from."""

    name: str  # unique within a family set, e.g. 'kind_0-crossing-0'
    kind: str  # the singular kind ('' for nonsingular)
    family: str  # one of FAMILIES
    q_star: np.ndarray  # (nv,) posture the path is built around [rad]
    seed: int  # the seed of its draw
    duration: float  # [s]
    speed_fraction: float  # peak joint rate (and at most acceleration) / the arm's limits
    traj: Trajectory


def timed_spec(robot: Robot, limits: Limits, kind: str, q_star, direction, duration: float,
               fraction: float, dt: float = DT, passes: int = 1, shift: float = 0.0) -> SingularSpec:
    """The `SingularSpec` through q_star along `direction`, timed so that its joint path peaks at
    `fraction` of the limits (module docstring), centred in [0, duration] with sigma = 0 on a sample.

    Args:
      robot: the arm.
      limits: its `Limits`.
      kind: the spec's label.
      q_star: (nv,) posture at sigma = 0 [rad].
      direction: (nv,) crossing direction (any scale).
      duration: path length [s].
      fraction: the speed fraction f in (0, 1].
      dt: sample period [s].
      passes: 1 (-1 -> +1) or 2 (out and back).
      shift: where the motion sits in the time left over: -1 earliest, 0 centred, +1 latest.

    Returns:
      The `SingularSpec` (c = 0).

    Raises:
      ValueError: for a fraction outside (0, 1], a zero direction, or q_star outside the ranges.
    """
    if not 0 < fraction <= 1:
        raise ValueError(f"speed fraction must be in (0, 1], got {fraction}")
    q_star = np.asarray(q_star, np.float64)
    e = np.asarray(direction, np.float64)
    if not np.max(np.abs(e)) > 0:
        raise ValueError("timed_spec: zero direction")
    e = e / np.max(np.abs(e))
    lo, hi = sing.model_ranges(robot)
    if np.any(q_star < lo) or np.any(q_star > hi):
        raise ValueError("timed_spec: q_star is outside the joint ranges")
    qd = fraction * np.asarray(limits.qd_max, np.float64)
    qdd = fraction * np.asarray(limits.qdd_max, np.float64)
    a = np.abs(e)
    room = np.min(np.where(a > 0, np.minimum(hi - q_star, q_star - lo) / np.maximum(a, 1e-300), np.inf))
    T = float(duration)
    swing = min(MAX_SWING, 0.95 * room, np.min(qd * T / (a * PEAK_RATE * passes + 1e-300)),
                np.min(qdd * T**2 / (a * PEAK_ACCEL * passes**2 + 1e-300)))
    if swing < 1e-6:
        raise ValueError("timed_spec: no room to swing inside the joint ranges")
    t_move = max(np.max(swing * a * PEAK_RATE * passes / qd), np.sqrt(np.max(swing * a * PEAK_ACCEL * passes**2 / qdd)))
    steps = min(int(np.ceil(t_move / dt / (2 * passes))) * 2 * passes, len(_times(duration, dt)) - 1)
    spare = len(_times(duration, dt)) - 1 - steps
    start = int(round(spare * (1 + float(np.clip(shift, -1, 1))) / 2))
    return SingularSpec(kind, q_star, swing * e, np.zeros_like(q_star), start * dt, steps * dt, passes)


def crossing_direction(kind: sing.SingularKind, rng: np.random.Generator) -> np.ndarray:
    """A unit direction across the kind's singular set: a normal (random mix for a 2-D normal space)
    plus `TANGENT` times a random unit direction inside the set."""
    n = rng.normal(size=len(kind.normal)) @ kind.normal
    n /= np.linalg.norm(n)
    t = rng.normal(size=n.shape)
    t -= kind.normal.T @ (kind.normal @ t)
    return n + TANGENT * t / max(np.linalg.norm(t), 1e-300)


def _inside(robot: Robot, spec: SingularSpec) -> bool:
    lo, hi = sing.model_ranges(robot)
    ends = spec.q_singular + np.array([[-1.0], [1.0]]) * spec.d
    return bool(np.all(ends >= lo) and np.all(ends <= hi))


def _path(robot, spec, family, duration, dt):
    if family == "crossing":
        return singular_crossing(robot, spec, duration, dt)
    traj = singular_line(robot, spec, duration, dt, blend=0.0 if family == "nonsingular" else LOST_BLEND)
    return _start_inside(robot, traj)


def _start_inside(robot: Robot, traj: Trajectory) -> Trajectory:
    """A line's start posture inside the joint ranges: IK from a seed inside them may converge to a
    posture outside (a Piper's wrist); turns of 2 pi bring a joint back where they can (the same
    pose), else ValueError, and the caller draws another path."""
    lo, hi = sing.model_ranges(robot)
    q0 = np.asarray(traj.q0, dtype=np.float64)
    turns = np.where(q0 < lo, np.ceil((lo - q0) / (2 * np.pi)), np.where(q0 > hi, -np.ceil((q0 - hi) / (2 * np.pi)), 0))
    q = q0 + 2 * np.pi * turns
    if np.any(q < lo - 1e-9) or np.any(q > hi + 1e-9):
        raise ValueError("the line's start posture is outside the joint ranges")
    return traj if not turns.any() else traj._replace(q0=jnp.asarray(q, dtype=traj.q0.dtype))


def _kind_path(robot, limits, kind, family, rng, duration, fraction, dt, q=None, shift=0.0, passes=1):
    """One path of `family` about the kind (q: a member posture, default its representative)."""
    q = kind.q if q is None else q
    for _ in range(ATTEMPTS):
        e = crossing_direction(kind, rng)
        across = kind.normal.T @ (kind.normal @ e)  # the normal part of e
        center = q + NEAR_OFFSET * across / np.linalg.norm(across) if family == "near" else q
        try:
            spec = timed_spec(robot, limits, kind.name, center, e, duration, fraction, dt, passes, shift)
            if _inside(robot, spec):
                return center, _path(robot, spec, family, duration, dt)
        except ValueError:
            continue
    raise ValueError(f"arm_families: no {family} path of {kind.name} in reach after {ATTEMPTS} draws")


def _nonsingular_path(robot, limits, rng, duration, fraction, dt):
    lo, hi = sing.joint_ranges(robot)
    trial = rng.uniform(lo, hi, (64, robot.nv))
    floors = np.quantile(sing.sigma_min(robot, trial), [0.5, 0.25])  # the median, later the lower quartile
    sig = np.linspace(-1.0, 1.0, 21)
    for attempt in range(2 * ATTEMPTS):
        floor = floors[attempt // ATTEMPTS]
        q = rng.uniform(lo, hi)
        try:
            spec = timed_spec(robot, limits, "", q, rng.normal(size=robot.nv), duration, fraction, dt)
        except ValueError:
            continue
        along = q + sig[:, None] * spec.d
        if _inside(robot, spec) and np.min(sing.sigma_min(robot, along)) >= floor:
            try:
                return q, _path(robot, spec, "nonsingular", duration, dt)
            except ValueError:
                continue
    raise ValueError(f"arm_families: no non-singular line in reach after {2 * ATTEMPTS} draws")


def arm_families(robot: Robot, limits: Limits, seed: int = 0, kinds=None, per_kind: int = 1,
                 duration: float = 2.0, speed_fraction: float = 0.5, dt: float = DT,
                 families=FAMILIES, max_kinds: int = 4, n_starts: int = 256) -> list[ArmPath]:
    """The study paths of an arm (module docstring), deterministic in seed.

    For each of the first `max_kinds` kinds: `per_kind` crossings, lines and near lines; then
    `per_kind` non-singular lines and `per_kind * max_kinds` random paths (those of `families`).

    Args:
      robot: the arm.
      limits: its `Limits`.
      seed: seed of every draw (and of the singularity search if `kinds` is None).
      kinds: the `SingularKind`s (default: `find_singularities(robot, n_starts, seed)`).
      per_kind: paths per kind and family.
      duration: length of every path [s].
      speed_fraction: peak joint rate / limits of the reference motion, in (0, 1].
      dt: sample period [s].
      families: a subset of `FAMILIES`.
      max_kinds: kinds used, largest count first.
      n_starts: starts of the search if `kinds` is None.

    Returns:
      The `ArmPath`s, equal in length.

    Raises:
      ValueError: for bad families, per_kind < 1, a limits length other than nv, no singular kind,
        or no path at all (a kind whose paths stay out of reach is skipped with a warning).
    """
    bad = [f for f in families if f not in FAMILIES]
    if bad or not families:
        raise ValueError(f"arm_families: families must be a non-empty subset of {FAMILIES}, got {families}")
    if int(per_kind) < 1:
        raise ValueError(f"arm_families: per_kind must be >= 1, got {per_kind}")
    if limits.nv != robot.nv:
        raise ValueError(f"arm_families: limits have {limits.nv} joints, the arm has {robot.nv}")
    if not 0 < speed_fraction <= 1:
        raise ValueError(f"arm_families: speed fraction must be in (0, 1], got {speed_fraction}")
    kinds = sing.find_singularities(robot, n_starts, seed) if kinds is None else tuple(kinds)
    kinds = kinds[:max_kinds]
    if not kinds:
        raise ValueError(f"arm_families: no singular posture found for {robot.name}")
    out: list[ArmPath] = []

    def add(kind, family, i, draw_seed, q, traj):
        out.append(ArmPath(f"{kind or 'nonsingular'}-{family}-{i}", kind, family, np.asarray(q), int(draw_seed),
                           float(duration), float(speed_fraction), traj))

    for ki, kind in enumerate(kinds):
        for family in ("crossing", "line", "near"):
            if family in families:
                for i in range(per_kind):
                    s = [int(seed), ki, FAMILIES.index(family), i]
                    try:
                        q, traj = _kind_path(robot, limits, kind, family, np.random.default_rng(s), duration,
                                             speed_fraction, dt)
                    except ValueError as exc:  # a kind whose paths leave the ranges or the workspace
                        warnings.warn(f"{exc}: skipped", stacklevel=2)
                        continue
                    add(kind.name, family, i, seed, q, traj)
    if "nonsingular" in families:
        for i in range(per_kind):
            q, traj = _nonsingular_path(robot, limits, np.random.default_rng([int(seed), 0x4E5, i]), duration,
                                        speed_fraction, dt)
            add("", "nonsingular", i, seed, q, traj)
    if "random" in families:
        for i, p in enumerate(random_paths(robot, limits, seed, per_kind * len(kinds), duration, dt, kinds,
                                           speed_fraction)):
            out.append(p._replace(name=f"{p.kind}-random-{i}"))
    if not out:
        raise ValueError(f"arm_families: no path of {robot.name} could be built")
    return out


def random_paths(robot: Robot, limits: Limits, seed: int, n: int, duration: float = 2.0, dt: float = DT,
                 kinds=None, speed_fraction: float = 0.5) -> list[ArmPath]:
    """n seeded random singular paths of the arm: a kind, a member posture of it, a direction, the
    family (crossing or line) and the start time drawn per path (module docstring).

    Args:
      robot: the arm.
      limits: its `Limits`.
      seed: the seed.
      n: number of paths.
      duration: length [s].
      dt: sample period [s].
      kinds: the `SingularKind`s (default: the first 4 of `find_singularities(robot, 256, seed)`).
      speed_fraction: as `arm_families`.

    Returns:
      n `ArmPath`s (family 'random').
    """
    kinds = tuple(sing.find_singularities(robot, 256, seed)[:4] if kinds is None else kinds)
    if not kinds:
        raise ValueError(f"random_paths: no singular posture found for {robot.name}")
    rng = np.random.default_rng([int(seed), 0x2A4D])
    out = []
    for i in range(int(n)):
        for attempt in range(ATTEMPTS):  # another kind, posture and family where one stays out of reach
            kind = kinds[int(rng.integers(len(kinds)))]
            q = kind.members[int(rng.integers(len(kind.members)))]
            family = ("crossing", "line")[int(rng.integers(2))]
            try:
                q, traj = _kind_path(robot, limits, kind, family, rng, duration, speed_fraction, dt, q=q,
                                     shift=float(rng.uniform(-1.0, 1.0)))
                break
            except ValueError:
                if attempt == ATTEMPTS - 1:
                    raise
        out.append(ArmPath(f"{kind.name}-random-{i}", kind.name, "random", q, int(seed), float(duration),
                           float(speed_fraction), traj))
    return out


def kind_lines(robot: Robot, limits: Limits, kinds, duration: float = 6.0, dt: float = DT,
               speed_fraction: float = 0.5, seed: int = 0) -> list[ArmPath]:
    """One out-and-back line through each kind's representative (two passes, as Fig. 8's paths).

    Args:
      robot: the arm.
      limits: its `Limits`.
      kinds: the `SingularKind`s, one line each.
      duration: length [s].
      dt: sample period [s].
      speed_fraction: as `arm_families`.
      seed: seed of the crossing directions.

    Returns:
      The `ArmPath`s (family 'line'), named '<kind>-line'.
    """
    out = []
    for i, kind in enumerate(kinds):
        rng = np.random.default_rng([int(seed), 0x11E, i])
        q, traj = _kind_path(robot, limits, kind, "line", rng, duration, speed_fraction, dt, passes=2)
        out.append(ArmPath(f"{kind.name}-line", kind.name, "line", q, int(seed), float(duration),
                           float(speed_fraction), traj))
    return out
