"""Random singularity-crossing families: wrist, elbow and shoulder lines drawn from a seed."""

from __future__ import annotations


import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import DT
from fdc_jax.control.targets import Trajectory
from fdc_jax.model.robot import Robot
from fdc_jax.sim.trajectories.joint_paths import joint_path_kinematics
from fdc_jax.sim.trajectories.paper_paths import nonsingular
from fdc_jax.sim.trajectories.singular import SingularSpec, shoulder_q2, singular_line
from fdc_jax.sim.trajectories.timing import _CHUNK, _DEG, _robot, _times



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
    """n random `SingularSpec`s, reproducible from `key`.

    Kind uniform over `kinds` (drawn per slot, kept while redrawing). Posture: q1, q6 in +-90, q2 in
    +-60, q3 in [-150, -30], |q5| in [30, 150] deg, q4 = 0, then per kind: wrist q5 = 0; elbow
    q3 = 0, |q2| in [25, 70]; shoulder q2 from `shoulder_q2`. Direction d: +-15 deg per joint, then
    wrist |d5| in [15, 40], shoulder |d2| in [10, 25], elbow d3 = d4 = 0 and q3 = -A sigma^2 with
    A in [15, 35] deg. Timing: one pass of 40-90 % of `duration` from a random start, snapped to dt
    so that sigma = 0 falls on a sample.
    Rejected and redrawn if a joint leaves +-170 deg, the tcp drops below 0.15 m, or
    |det J| < 2e-3 |sigma|^k anywhere (k = 2 for the elbow's touch, 1 for crossings), so that the
    designed crossing is the only singularity on the path.

    Args:
      key: a JAX PRNG key or an int seed.
      n: number of specs.
      duration: trajectory length [s].
      dt: sample period [s].
      robot: the arm (default: the Indy7).
      kinds: a non-empty subset of `KINDS`.

    Returns:
      A list of n `SingularSpec`.

    Raises:
      ValueError: for bad `kinds`, n < 1 or duration < 10 dt.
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

    Args:
      key: a JAX PRNG key or an int seed.
      n: number of trajectories.
      duration: trajectory length [s].
      dt: sample period [s].
      robot: the arm (default: the Indy7).
      kinds: a non-empty subset of `KINDS`.

    Returns:
      The stacked `Trajectory`.

    Raises:
      ValueError: as `random_singular_specs`.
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


def random_nonsingular(key, n: int, duration: float = 6.0, dt: float = DT,
                       robot: Robot | None = None) -> Trajectory:
    """n random non-singular figure-eights about home (the family of Fig. 7's path), stacked.

    `nonsingular` with each amplitude of Fig. 7's (4, 7.5, 2 cm) scaled by U(0.5, 1.2), tilts
    U(2, 10) deg about x and y, and 1 or 2 loops: motions away from singularities for training a
    tuner not to trade their accuracy away; the Fig. 7 path itself is not among them.

    Args:
      key: a JAX PRNG key or an int seed.
      n: number of trajectories.
      duration: trajectory length [s].
      dt: sample period [s].
      robot: the arm (default: the Indy7).

    Returns:
      The stacked `Trajectory`.
    """
    rng = _rng(key)
    out = []
    for _ in range(n):
        amp = np.array([0.04, 0.075, 0.02]) * rng.uniform(0.5, 1.2, 3)
        tilt = rng.uniform(2.0, 10.0, 2)
        out.append(nonsingular(robot, duration, dt, amplitude=tuple(amp), tilt=tuple(tilt),
                               cycles=int(rng.integers(1, 3))))
    return stack(out)


def stack(trajs) -> Trajectory:
    """Stack equal-length trajectories along a new leading axis.

    Args:
      trajs: iterable of `Trajectory`, each T samples.

    Returns:
      The `Trajectory` with fields (n, T, ...).

    Raises:
      ValueError: for no trajectories or different lengths.
    """
    trajs = list(trajs)
    if not trajs:
        raise ValueError("stack: no trajectories")
    lengths = {int(tr.t.shape[0]) for tr in trajs}
    if len(lengths) != 1:
        raise ValueError(f"stack: trajectories have different lengths {sorted(lengths)}")
    return jax.tree.map(lambda *x: jnp.stack(x), *trajs)


