"""A short refinement of derived gains on the arm's own study paths (ours, `fdc-jax gains`).

The sizing rule (`fdc_jax.control.sizing`) is fitted on a few arms; an arm unlike them (a light wrist
without rotor inertia, say) can want a, b0 or f_cut far from the rule's point. The refinement rolls
out a small set of gains around that point, a, b0 and f_cut times `A_FACTORS` x `B0_FACTORS` x
`F_CUT_FACTORS`, in one vmapped batch on paths the arm's own model gives
(`fdc_jax.sim.trajectories.arm_paths.arm_families`, seed `REFINE_SEED`): a crossing and a leaning
line through each of its first `MAX_KINDS` singular kinds and a non-singular line, at two speeds.
It keeps the set of least geometric-mean mean position error among the feasible ones: no path
diverged and every path's peak |qd_i| / qd_max_i and |qdd_i| / qdd_max_i at most 1. The gains'
K, D and NRIC gains are the rule's.

The paths are drawn from `REFINE_SEED`, never from the check's (`sizing_check.CHECK_SEED`) nor from
the seed 0 of the fit's paths (studies/sizing_fit.py), so the check it is reported on is held out.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np

from fdc_jax.control.config import ControllerConfig
from fdc_jax.control.gains import Gains
from fdc_jax.control.limits import Limits
from fdc_jax.model.robot import Robot
from fdc_jax.sim import trajectories as tj
from fdc_jax.sim.trajectories.arm_paths import arm_families
from fdc_jax.studies.sizing_check import CheckPaths, check_gains, scaled_gains

REFINE_SEED = 2  # the refinement's paths (the check's are `sizing_check.CHECK_SEED`, the fit's 0)
A_FACTORS = (0.25, 0.5, 1.0, 2.0)  # times the rule's a
B0_FACTORS = (0.25, 1.0, 4.0, 16.0)  # times the rule's b0
F_CUT_FACTORS = (0.5, 1.0, 2.0)  # times the rule's f_cut
DURATION = 2.0  # [s] every refinement path
SPEEDS = (0.5, 1.0)  # speed fractions of the limits (arm_families' speed_fraction)
MAX_KINDS = 2  # singular kinds the paths cross
N_STARTS = 64  # starts of the singularity search
FAMILIES = ("crossing", "line")  # per kind and speed; one non-singular line at the first speed
PEAK_MAX = 1.0  # a feasible set keeps every path's peak ratio at most this


def factor_sets(a=A_FACTORS, b0=B0_FACTORS, f_cut=F_CUT_FACTORS) -> dict[str, dict]:
    """{name: {"a": fa, "b0": fb, "f_cut": ff}}: the sets around the rule's point, by their factors."""
    return {f"a x{fa:g}, b0 x{fb:g}, f_cut x{ff:g}": {"a": fa, "b0": fb, "f_cut": ff}
            for fa, fb, ff in itertools.product(a, b0, f_cut)}


def refine_paths(robot: Robot, limits: Limits, seed: int = REFINE_SEED, duration: float = DURATION,
                 speeds=SPEEDS, max_kinds: int = MAX_KINDS, n_starts: int = N_STARTS) -> CheckPaths:
    """The refinement's paths of the arm (module docstring), stacked; deterministic in seed.

    Raises:
      ValueError: where the arm gives no path (`arm_families`).
    """
    from fdc_jax.model.singularities import find_singularities
    kinds = find_singularities(robot, n_starts, seed)[:max_kinds]
    paths = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a kind whose paths leave the ranges is skipped
        for i, f in enumerate(speeds):
            fam = FAMILIES + (("nonsingular",) if i == 0 else ())
            paths += [p._replace(name=f"{p.name} at {f:g} x limits")
                      for p in arm_families(robot, limits, seed, kinds=kinds, duration=duration, speed_fraction=f,
                                            families=fam, max_kinds=max_kinds)]
    info = {"seed": int(seed), "kinds": [k.name for k in kinds], "q_star_deg": [np.degrees(p.q_star).tolist()
                                                                                 for p in paths]}
    return CheckPaths(tj.stack([p.traj for p in paths]), tuple(p.name for p in paths), info)


def feasible(result: dict, peak_max: float = PEAK_MAX) -> bool:
    """Whether a `check_gains` entry kept every path undiverged and within peak_max x the limits."""
    return result["gm_err_mm"] is not None and all(
        not r["diverged"] and r["peak_ratio"] <= peak_max for r in result["paths"].values())


def refine(robot: Robot, gains: Gains, limits: Limits, config: ControllerConfig, paths: CheckPaths | None = None,
           sets: dict[str, dict] | None = None, seed: int = REFINE_SEED) -> dict | None:
    """The feasible set of least geometric-mean error around `gains` on the arm's refinement paths.

    Args:
      robot: the arm.
      gains: the rule's gains (the point the factors scale).
      limits: the limits the paths are timed by and the feasibility is judged against.
      config: the controller the gains are meant for.
      paths: the paths (default: `refine_paths(robot, limits, seed)`).
      sets: the factor sets (default: `factor_sets()`).
      seed: the paths' seed where `paths` is None.

    Returns:
      {"pick", "factors", "gm_err_mm", "rule_gm_err_mm", "feasible", "sets", "paths", "paths_info"};
      None where no set is feasible (the rule's gains are then kept).
    """
    paths = refine_paths(robot, limits, seed) if paths is None else paths
    sets = factor_sets() if sets is None else sets
    res = check_gains(robot, paths, limits, {k: scaled_gains(gains, f) for k, f in sets.items()}, config)
    ok = {k: v["gm_err_mm"] for k, v in res.items() if feasible(v)}
    if not ok:
        return None
    pick = min(ok, key=lambda k: (ok[k], k))  # ties by name: deterministic
    unit = next((k for k, f in sets.items() if all(float(v) == 1.0 for v in f.values())), None)
    return {"pick": pick, "factors": dict(sets[pick]), "gm_err_mm": ok[pick],
            "rule_gm_err_mm": None if unit is None else res[unit]["gm_err_mm"], "feasible": len(ok),
            "sets": len(sets), "paths": list(paths.names), "paths_info": paths.info}
