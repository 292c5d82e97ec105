"""How derived gains do on a few held-out paths of their arm: the check `fdc-jax gains` prints (ours).

The paths are built from the arm's model alone: a straight task-space line through the posture of
least |J| that `fdc_jax.control.sizing.arm_sizing` drew (near a singular crossing; `singular_line`
leans it into the twist the arm loses there), at two speeds, and the Fig. 7 figure-eight about home
(non-singular). Each runs once with the gains given, with the controller they are meant for,
in one jitted batch (gain sets x paths).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import ControllerConfig
from fdc_jax.control.gains import Gains
from fdc_jax.control.limits import Limits
from fdc_jax.control.sizing import ArmSizing
from fdc_jax.model.robot import Robot
from fdc_jax.sim import trajectories as tj
from fdc_jax.sim.rollout import simulate

CHECK_DURATION = 2.0  # [s] every check path
STEP_DEG = 3.0  # [deg] joint step d of the line through the least-|J| posture (last 3 joints + 6)
WRIST_DEG = 6.0  # [deg]
AMPLITUDE = (0.02, 0.0375, 0.01)  # [m] the figure-eight: half the Fig. 7 path's, in 2 s
TILT = (4.0, 2.5)  # [deg]
TRIES = 6  # joint steps tried where a line's start is out of reach
CHECK_SEED = 1  # the held-out check's paths (the --refine study draws its own, `sizing_refine.REFINE_SEED`)


class CheckPaths(NamedTuple):
    """The held-out paths of one arm, stacked, and what they are."""

    trajs: object  # Trajectory with a leading (P,) axis
    names: tuple[str, ...]  # (P,)
    info: dict  # postures and steps [deg], for the record


def lines_through(robot: Robot, q_star, seed: int, label: str, tries: int = TRIES) -> CheckPaths:
    """A 2 s and a 1 s `singular_line` through `q_star` and the small figure-eight, `CHECK_DURATION` each.

    The joint step d of the lines is drawn from `seed` (uniform +-`STEP_DEG`, plus `WRIST_DEG` on the
    last three joints); a new d is drawn where a line's start is out of reach, and where `tries` draws
    all fail only the figure-eight is returned.
    """
    qs = np.asarray(q_star, dtype=np.float64)
    out, names, info = [], [], {"q_star_deg": np.degrees(qs).tolist(), "seed": seed}
    for k in range(tries):
        d = np.deg2rad(np.random.default_rng(1000 * seed + k).uniform(-STEP_DEG, STEP_DEG, robot.nv))
        d[-3:] += np.deg2rad(WRIST_DEG) * np.sign(d[-3:])
        specs = [tj.SingularSpec(label, qs, d, np.zeros(robot.nv), 0.0, CHECK_DURATION, 1),
                 tj.SingularSpec(label, qs, d, np.zeros(robot.nv), CHECK_DURATION / 4, CHECK_DURATION / 2, 1)]
        try:
            out = [tj.singular_line(robot, sp, CHECK_DURATION) for sp in specs]
        except ValueError:
            continue
        names = [f"{label} line 2 s", f"{label} line 1 s"]
        info["d_deg"] = np.degrees(d).tolist()
        break
    out.append(tj.nonsingular(robot, duration=CHECK_DURATION, amplitude=AMPLITUDE, tilt=TILT))
    names.append("figure-eight 2 s")
    return CheckPaths(tj.stack(out), tuple(names), info)


def check_paths(robot: Robot, s: ArmSizing, seed: int = CHECK_SEED) -> CheckPaths:
    """`lines_through` the drawn posture of least |J| of `s` (near a singular crossing)."""
    return lines_through(robot, s.q_least, seed, "least-|J|")


def _run(robot: Robot, trajs, limits: Limits, gains: Gains, config: ControllerConfig):
    P = trajs.t.shape[0]
    one = lambda g, i: simulate(robot, g, jax.tree_util.tree_map(lambda x: x[i], trajs), config, limits,
                                decimation=trajs.t.shape[1])[0]
    return jax.vmap(lambda g: jax.vmap(lambda i: one(g, i))(jnp.arange(P)))(gains)


run_batch = jax.jit(_run, static_argnames=("config",))
run_batch.__doc__ = """`Metrics` (G, P) of G stacked gain sets on P stacked paths, one jitted batch:
run_batch(robot, trajs, limits, gains, config)."""


def check_gains(robot: Robot, paths: CheckPaths, limits: Limits, gain_sets: dict[str, Gains],
                config: ControllerConfig) -> dict:
    """{name: {path: {err_mean_mm, err_max_mm, peak_ratio, diverged}, "gm_err_mm": ...}} per gain set.

    The geometric mean over paths is infinite if any path diverged. Peak ratio: the largest of
    |qd_i| / qd_max_i and |qdd_i| / qdd_max_i over the path.
    """
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *gain_sets.values())
    m = jax.device_get(run_batch(robot, paths.trajs, limits, stacked, config))
    out = {}
    for g, name in enumerate(gain_sets):
        rows = {}
        for p, path in enumerate(paths.names):
            rows[path] = {"err_mean_mm": float(m.pos_err_mean_mm[g, p]), "err_max_mm": float(m.pos_err_max_mm[g, p]),
                          "peak_ratio": float(max(m.qd_ratio_max[g, p], m.qdd_ratio_max[g, p])),
                          "diverged": bool(m.diverged[g, p])}
        errs = np.array([r["err_mean_mm"] for r in rows.values()])
        bad = any(r["diverged"] for r in rows.values())
        out[name] = {"paths": rows, "gm_err_mm": None if bad else float(np.exp(np.log(np.maximum(errs, 1e-12)).mean()))}
    return out


def scaled_gains(gains: Gains, factors: dict) -> Gains:
    """`gains` with a, b0 and f_cut times `factors` ({"a": ..., "b0": ..., "f_cut": ...})."""
    return gains.replace(**{k: getattr(gains, k) * float(factors[k]) for k in ("a", "b0", "f_cut")})
