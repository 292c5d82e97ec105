"""Study inputs: design points, gain sets from them, model variants, trajectories."""

from __future__ import annotations


import math
import warnings
from pathlib import Path
from typing import Mapping

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from fdc_jax.common.devices import host_device
from fdc_jax.control.gains import Gains
from fdc_jax.model.robot import NOMINAL_MODEL, Robot, float32_note, load_robot, with_payload
from fdc_jax.control.gains import GAIN_FIELDS
from fdc_jax.studies.config import VARIABLES, Design, TrajectorySpec
from fdc_jax.control.targets import Trajectory


def design_points(design: Design) -> np.ndarray:
    """Gain-set parameter values, axes in config order; deterministic in design.seed.

    Args:
      design: the `Design` (kind "grid", "uniform" or "sobol"; axes; n or points; seed).

    Returns:
      (N, n_axes) parameter values in each axis's units.
    """
    d = len(design.axes)
    if design.kind == "grid":
        grids = [np.linspace(0.0, 1.0, ax.points or design.points) for ax in design.axes]
        u = np.stack(np.meshgrid(*grids, indexing="ij"), axis=-1).reshape(-1, d)
    elif design.kind == "uniform":
        u = np.random.default_rng(design.seed).random((design.n, d))
    else:
        from scipy.stats import qmc
        with warnings.catch_warnings():  # n not a power of 2 loses some balance; allowed
            warnings.simplefilter("ignore", UserWarning)
            u = qmc.Sobol(d, scramble=True, seed=design.seed).random(design.n)
    return np.stack([ax.values(u[:, i]) for i, ax in enumerate(design.axes)], axis=1)


def design_gains(base: Gains, names, values: np.ndarray, dt: float) -> Gains:
    """Batched gains (leading axis N, NumPy leaves) from parameter values.

    k_scale multiplies K (and D, keeping D / (dt K)); damping_ratio r sets D = r dt K; b0, a and
    f_cut replace the base values; ka_scale, kp_scale, ki_scale multiply Ka, Kp, Ki.

    Args:
      base: the `Gains` the values change.
      names: the parameter names, one per column (a subset of `VARIABLES`).
      values: (N, len(names)) parameter values.
      dt: control period [s].

    Returns:
      The `Gains`, each leaf with leading axis N.

    Raises:
      ValueError: for an unknown parameter name.
    """
    n = values.shape[0]
    col = {name: values[:, i] for i, name in enumerate(names)}
    bad = set(col) - set(VARIABLES)
    if bad:
        raise ValueError(f"unknown gain parameters {sorted(bad)}")
    ones = np.ones(n)
    b = {k: np.asarray(getattr(base, k), dtype=np.float64) for k in GAIN_FIELDS}
    ks = col.get("k_scale", ones)[:, None]
    K = ks * b["K"]
    D = col["damping_ratio"][:, None] * dt * K if "damping_ratio" in col else ks * b["D"]
    return Gains(K=K, D=D, b0=col.get("b0", ones * b["b0"]), a=col.get("a", ones * b["a"]),
                 f_cut=col.get("f_cut", ones * b["f_cut"]),
                 Ka=col.get("ka_scale", ones)[:, None] * b["Ka"],
                 Kp=col.get("kp_scale", ones)[:, None] * b["Kp"],
                 Ki=col.get("ki_scale", ones)[:, None] * b["Ki"])


def payload_body(robot: Robot, body: str = "payload") -> int:
    """Id of the payload body, -1 if the model has none.

    Args:
      robot: the arm.
      body: the payload body's name.

    Returns:
      The MuJoCo body id.
    """
    return int(mujoco.mj_name2id(robot.mj_model(), mujoco.mjtObj.mjOBJ_BODY, body))


def model_variant(robot: Robot, payload, inertia_scale, set_payload: bool, scale: bool) -> Robot:
    """The robot with its links' mass, inertia and rotor armature scaled, then the payload set.

    Mass, inertia and armature are multiplied by `inertia_scale` (payload excluded), then the payload
    mass is set to `payload` [kg]. Traceable, so it vmaps over variants.

    Args:
      robot: the arm.
      payload: () payload mass [kg].
      inertia_scale: () factor on link mass, inertia and armature.
      set_payload: static; set the payload mass.
      scale: static; apply `inertia_scale`.

    Returns:
      The variant `Robot`.
    """
    if scale:
        m = robot.model
        pb = payload_body(robot)
        s = jnp.where(jnp.arange(m.body_mass.shape[0]) == pb, 1.0, inertia_scale).astype(m.body_mass.dtype)
        robot = robot.replace_model(body_mass=m.body_mass * s, body_inertia=m.body_inertia * s[:, None],
                                    dof_armature=m.dof_armature * inertia_scale)
    if set_payload:
        robot = with_payload(robot, payload)
    return robot


PAYLOAD_STREAM = 0x9A710AD  # keeps the payload draw apart from the paths drawn with the same seed


def path_payloads(payload_kg: tuple[float, float] | None, n: int, seed: int) -> np.ndarray | None:
    """A payload mass per path, uniform in [lo, hi] kg, deterministic in (seed, n).

    The one draw of the tuning runs and of the tuner comparison (`TrajectorySpec.payload_kg`), so a
    tuner and the sweeps it is compared with see the same payload on each training path.

    Args:
      payload_kg: (lo, hi) in kg, or None for no payload change.
      n: number of paths.
      seed: the spec's seed (`TrajectorySpec.random_seed`).

    Returns:
      (n,) float64 masses [kg], or None where payload_kg is None.
    """
    if payload_kg is None:
        return None
    lo, hi = payload_kg
    return np.random.default_rng([int(seed), PAYLOAD_STREAM]).uniform(lo, hi, int(n))


def payload_bands(kg, inside, kg_range, n: int = 3) -> dict:
    """Fraction of paths inside per payload band: (lo, hi) in kg split in n equal parts (the last one
    closed), keyed inside_A-Bkg; NaN for a band without paths. kg and inside are (paths,)."""
    edges = np.linspace(kg_range[0], kg_range[1], n + 1)
    out = {}
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        sel = (kg >= a) & ((kg < b) if i < n - 1 else (kg <= b))
        out[f"inside_{a:g}-{b:g}kg"] = float(np.asarray(inside)[sel].mean()) if sel.any() else float("nan")
    return out


def study_robot(study, dtype=None) -> Robot:
    """The nominal arm of a study.

    Args:
      study: the study section (`nominal_model`, default models/indy7.xml; end effector `site`; `nv`).
      dtype: float dtype of the model (default: JAX's default float).

    Returns:
      The `Robot`.

    Raises:
      ValueError: as `load_robot`.
    """
    robot = load_robot(study.nominal_model or NOMINAL_MODEL, site=study.site, dtype=dtype, nv=study.nv)
    if note := float32_note(robot):
        import warnings
        warnings.warn(f"study {study.name}: {note}", stacklevel=2)
    return robot


ARM_SPEED_FRACTION = 0.5  # peak joint rate of another arm's builtin and random paths / its limits
ARM_KIND_STARTS = 256  # starts of another arm's singularity search
_ARM_KINDS: dict = {}  # (model, site) -> its singular kinds, found once per process


def is_paper_arm(robot: Robot | None) -> bool:
    """True for the Indy7 of models/indy7.xml (or no robot): the arm of the paper's paths."""
    return robot is None or Path(robot.path).resolve() == Path(NOMINAL_MODEL).resolve()


def arm_kinds(robot: Robot):
    """The arm's singular kinds (`find_singularities`, `ARM_KIND_STARTS` starts, seed 0), cached per model."""
    from fdc_jax.model.singularities import find_singularities
    key = (robot.path, robot.site)
    if key not in _ARM_KINDS:
        _ARM_KINDS[key] = find_singularities(robot, ARM_KIND_STARTS, 0)
    return _ARM_KINDS[key]


def _arm_limits(robot: Robot, limits):
    if limits is not None:
        return limits
    from fdc_jax.control.limits import limits_beside, load_limits
    beside = limits_beside(robot.path)
    if not beside.is_file():
        raise ValueError(f"trajectories: the builtin and random paths of {Path(robot.path).name} are timed by "
                         f"its limits: give them, or put {beside.name} beside the model")
    return load_limits(beside, robot.nv)


def load_trajectories(spec: TrajectorySpec, dt: float, duration: float,
                      robot: Robot | None = None, limits=None) -> dict[str, Trajectory]:
    """The trajectories a spec names, in order builtin, files, random (NumPy leaves), built on the
    host CPU when the default device is an accelerator.

    On the Indy7 (models/indy7.xml, or no robot) builtin and random are the paper's paths
    (`singular_paths`, `random_singular`). Any other arm gets its own (our addition): builtin entry i
    is an out-and-back line through the arm's singular kind i (`kind_lines`, named '<kind>-line':
    its kinds have no wrist/elbow/shoulder names), random its seeded `random_paths`; both peak at
    `ARM_SPEED_FRACTION` of its limits.

    Args:
      spec: the `TrajectorySpec`.
      dt: sample period [s].
      duration: length of builtin and random trajectories [s].
      robot: files are read for it (default the Indy7: their q0 has its nv, a missing q0 is its IK
        solution), and builtin and random paths are built for it.
      limits: the arm's `Limits` for timing another arm's paths (default: <model>_limits.json beside
        its model).

    Returns:
      {name: `Trajectory`}, names made unique with -1, -2, ...

    Raises:
      ValueError: as `load_npz` for a bad file; for another arm without limits, or with more builtin
        entries than singular kinds.
    """
    with host_device():
        return _load_trajectories(spec, dt, duration, robot, limits)


def _load_trajectories(spec, dt, duration, robot, limits) -> dict[str, Trajectory]:
    out: dict[str, Trajectory] = {}
    paper = is_paper_arm(robot)

    def add(name, traj):
        key, k = name, 1
        while key in out:
            key, k = f"{name}-{k}", k + 1
        out[key] = jax.tree_util.tree_map(np.asarray, traj)

    if spec.builtin and paper:
        from fdc_jax.sim.trajectories import singular_paths
        paths = singular_paths(duration=duration, dt=dt)
        for name in spec.builtin:
            add(name, paths[name])
    elif spec.builtin:
        from fdc_jax.sim.trajectories import kind_lines
        kinds = arm_kinds(robot)
        if len(spec.builtin) > len(kinds):
            raise ValueError(f"trajectories.builtin: {len(spec.builtin)} paths asked, {Path(robot.path).name} has "
                             f"{len(kinds)} singular kinds")
        for p in kind_lines(robot, _arm_limits(robot, limits), kinds[:len(spec.builtin)], duration, dt,
                            ARM_SPEED_FRACTION):
            add(p.name, p.traj)
    if spec.files:
        from fdc_jax.sim.trajectories import load_npz
        for f in spec.files:
            add(Path(f).stem, load_npz(f, dt=dt, robot=robot))
    if spec.random_n and not paper:
        from fdc_jax.sim.trajectories import random_paths
        for i, p in enumerate(random_paths(robot, _arm_limits(robot, limits), spec.random_seed, spec.random_n,
                                           duration, dt, arm_kinds(robot)[:4], ARM_SPEED_FRACTION)):
            add(f"random-{spec.random_seed}-{i}", p.traj)
    elif spec.random_n:
        from fdc_jax.sim.trajectories import random_singular
        batch = random_singular(spec.random_seed, spec.random_n, duration=duration, dt=dt)
        for i in range(spec.random_n):
            add(f"random-{spec.random_seed}-{i}", jax.tree_util.tree_map(lambda x: np.asarray(x)[i], batch))
    return out


def stack_trajectories(trajs: Mapping[str, Trajectory], dt: float, dtype) -> Trajectory:
    """Stack equal-length trajectories along a new leading axis.

    Args:
      trajs: {name: `Trajectory`}, each sampled every `dt`.
      dt: the study's sample period [s].
      dtype: float dtype of the stacked leaves.

    Returns:
      The `Trajectory` with leaves (n, T, ...), in `trajs` order.

    Raises:
      ValueError: naming a misfit (no trajectories, another length, another dt).
    """
    names = list(trajs)
    if not names:
        raise ValueError("no trajectories to run")
    T = np.asarray(trajs[names[0]].t).shape[0]
    for name in names:
        t = np.asarray(trajs[name].t)
        if t.shape[0] != T:
            raise ValueError(f"trajectory '{name}' has {t.shape[0]} samples, '{names[0]}' has {T}: "
                             f"a study needs equal lengths")
        if T > 1 and not math.isclose(float(t[1] - t[0]), dt, rel_tol=1e-6):
            raise ValueError(f"trajectory '{name}' is sampled every {t[1] - t[0]} s, the study's dt is {dt} s")
    return jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(a, dtype) for a in x]),
                                  *[trajs[n] for n in names])


def trajectory_digest(stacked: Trajectory) -> str:
    """16 hex digits of sha256 over the trajectory arrays: resuming needs the same trajectories.

    Args:
      stacked: the stacked `Trajectory`.

    Returns:
      The 16-character hex digest.
    """
    import hashlib
    h = hashlib.sha256()
    for x in jax.tree_util.tree_leaves(stacked):
        h.update(np.ascontiguousarray(x).tobytes())
    return h.hexdigest()[:16]


