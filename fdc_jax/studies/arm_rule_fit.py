"""The sizing rule's fit across arms (`studies/sizing_fit.py`): the grid, its paths and judge, and the fit.

Per arm at 1x and 0.5x its limits (eq. (24) for the Indy7): `lines_through` a wrist-side singular posture
(a |J|^2 descent over the last joints, `wrist_posture`) and a figure-eight, JD+CFS with the clip governor
(CONFIG, ours); `judge` = the geometric mean over the paths of the mean position error. The grid: (a, b0,
f_cut) sets, a x the arm's median |J|. `fit`: c_a, c_b, c_f of the rule of `fdc_jax.control.sizing` (ours)
on the grid landscapes (log-linear interpolation, `landscape`), least worst log ratio to the grid's best.
`heldout_rows`: on an arm the fit never saw (HELDOUT), what `fdc-jax gains` returns (the rule with the
fitted constants, then its refinement on the arm's own paths) against the grid's best and the Indy7's constants.
Run with float64 enabled (`jax_enable_x64`), as the driver does.
"""

from __future__ import annotations

import itertools
import json

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control import sizing
from fdc_jax.control.config import mode
from fdc_jax.control.limits import load_limits, paper_limits
from fdc_jax.model.ik import home_posture
from fdc_jax.model.robot import load_robot, singularity_measure
from fdc_jax.model.terms import robot_terms
from fdc_jax.studies.sizing_check import lines_through, run_batch

ARMS = ("indy7", "ur5e", "panda", "iiwa14")  # the fit's: models/<name>.xml, <name>_limits.json (indy7: eq. (24))
# arms the fit never saw: models/<name>.xml with models/<name>_limits.json
HELDOUT = ("gen3", "ur10e", "crx5ia", "m1013", "xarm7", "lite6", "z1", "sawyer")
SCALES = (1.0, 0.5)
A_REL = (0.0625, 0.125, 0.25, 0.5, 1.0)  # x median |J|
B0 = (0.5, 2.0, 8.0, 32.0, 128.0)  # [N m s/rad]
F_CUT = (100.0, 300.0, 1000.0, 3000.0, 10000.0, 30000.0)  # [N]
G_MAX = len(A_REL) * len(B0) * len(F_CUT)  # one batch shape for every call: one compile per arm
FIELDS = ("a", "b0", "f_cut")  # the grid's gains
CONFIG = mode("JD+CFS", saturation="continuous", governor="clip", margin=0.95)


def arm(name):
    robot = load_robot(f"models/{name}.xml", site="tcp", dtype=jnp.float64)
    return robot, paper_limits() if name == "indy7" else load_limits(f"models/{name}_limits.json", robot.nv)


def wrist_posture(robot, seed=0, n=64, steps=300, rounds=10):
    """sigma_min(J) < 1e-4 reached by moving only the last 3 (6-DOF) or 4 joints, nearest home. The descent
    runs in rounds of `steps` until one start gets there: its steps shrink with |J|, which is small on a
    small arm (the Lite 6's 0.010 at home against the UR5e's 0.082)."""
    free, (lo, hi) = jnp.arange(robot.nv) >= robot.nv - (3 if robot.nv == 6 else 4), sizing.joint_ranges(robot)
    m2 = lambda q: singularity_measure(robot_terms(robot, q, jnp.zeros_like(q), backend="chain").J) ** 2

    def descend(q):
        g = jnp.where(free, jax.grad(m2)(q), 0.0)
        q = q - 0.05 * jnp.minimum(1.0, 20 * jnp.sqrt(m2(q))) * g / (jnp.linalg.norm(g) + 1e-12)
        return jnp.clip(q, lo + 0.05, hi - 0.05)  # inside the joint ranges
    step, q = jax.jit(jax.vmap(descend)), jnp.asarray(np.clip(home_posture(robot) + np.random.default_rng(
        seed).normal(0, 0.4, (n, robot.nv)), lo + 0.05, hi - 0.05))
    sigma_min = jax.jit(jax.vmap(lambda x: jnp.linalg.svd(robot_terms(robot, x, 0 * x, backend="chain").J,
                                                          compute_uv=False)[-1]))
    for _ in range(rounds):
        for _ in range(steps):
            q = step(q)
        ok = np.flatnonzero(np.asarray(sigma_min(q)) < 1e-4)
        if len(ok):
            return np.asarray(q[ok[np.argmin(np.linalg.norm(np.asarray(q)[ok] - home_posture(robot), axis=1))]])
    raise ValueError(f"no wrist posture with sigma_min(J) < 1e-4 within {rounds * steps} steps of the last joints")


def paths(robot, seed=0):
    p = lines_through(robot, wrist_posture(robot, seed), seed, "wrist", tries=8)
    if len(p.names) != 3:
        raise ValueError(f"no reachable line through {np.round(p.info['q_star_deg'], 2)} deg")
    return p.trajs, p.info


def judge(robot, trajs, limits, gains, pad=G_MAX):
    """Geometric-mean error (inf if any path diverged), per-path errors and peaks, for a list of `Gains`
    (padded to `pad` sets: one batch shape, one compile)."""
    g = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *(gains + gains[:1] * (pad - len(gains))))
    m, n = jax.device_get(run_batch(robot, trajs, limits, g, CONFIG)), len(gains)
    err, div = np.asarray(m.pos_err_mean_mm)[:n], np.asarray(m.diverged)[:n]
    gm = np.where(div.any(1), np.inf, np.exp(np.log(np.maximum(err, 1e-9)).mean(1)))
    return gm, err, np.maximum(m.qd_ratio_max, m.qdd_ratio_max)[:n], div


def landscape(arm_npz, sc):
    """log(gm / best) on the grid as a function of (a_rel, b0, f_cut), log-linear, clamped to the grid's box."""
    from scipy.interpolate import RegularGridInterpolator
    gm = np.log(arm_npz[f"gm_{sc}"].reshape(len(A_REL), len(B0), len(F_CUT)))
    gm = np.where(np.isfinite(gm), gm, np.max(gm[np.isfinite(gm)]) + 3) - np.min(gm[np.isfinite(gm)])
    f = RegularGridInterpolator([np.log(A_REL), np.log(B0), np.log(F_CUT)], gm)
    return lambda x: f(np.clip(np.log(x), np.log([A_REL[0], B0[0], F_CUT[0]]), np.log([A_REL[-1], B0[-1], F_CUT[-1]])))


def feat(arm_npz, sc):
    """The rule's b0 and f_cut at c_b = c_f = 1 for the arm at limit scale sc."""
    d = json.loads(str(arm_npz["sizing"]))  # recorded before NRIC's inputs and Lambda~: b0 and f_cut read none of them
    s = sizing.sizing_from_dict({"m_nric": d["m_home"], "m_eff": d["m_home"], "nric_coupling": 1.0,
                                 "lambda_typical": [1.0, 1.0], **d})
    v = sizing.sized_values(s._replace(qd_max=s.qd_max * sc, qdd_max=s.qdd_max * sc),
                            sizing.FITTED._replace(b0_scale=1.0, f_cut_scale=1.0))
    return v["b0"], v["f_cut"]


def fit(data, names):
    """(loss, c_a, c_b, c_f): the worst interpolated log ratio to the grid's best over names x SCALES, least."""
    c = np.array(list(itertools.product(*[np.geomspace(*r, 49) for r in
                                          ((A_REL[0], A_REL[-1]), (1e-3, 1e3), (1e-2, 1e4))])))
    loss = np.stack([landscape(data[n], sc)(c * [1.0, *feat(data[n], sc)])
                     for n, sc in itertools.product(names, SCALES)])
    i = int(np.argmin(loss.max(0) + 0.1 * loss.mean(0)))  # the worst arm and scale first, then the mean
    return (float(loss.max(0)[i]), *map(float, c[i]))


def _refined(robot, gains, limits, config):
    """(the pick's gains, `refine`'s record or None, its wall time [s]): `gains` refined on the arm's own
    paths (`sizing_refine`, seed `REFINE_SEED`, never this module's 0); the gains themselves where no set
    was feasible."""
    import time

    from fdc_jax.studies.sizing_check import scaled_gains
    from fdc_jax.studies.sizing_refine import REFINE_SEED, refine
    assert REFINE_SEED != 0, "the refinement must not draw the judging paths"
    t0 = time.perf_counter()
    r = refine(robot, gains, limits, config)
    return (gains if r is None else scaled_gains(gains, r["factors"])), r, time.perf_counter() - t0


def refine_rows(name, consts, fold, grid_npz):
    """The rule with `consts` for arm `name`, refined on the arm's own paths (`sizing_refine`, seed
    `REFINE_SEED`, never this module's 0) and judged on this module's paths against the grid's best."""
    (robot, lim), rows = arm(name), []
    trajs, _ = paths(robot)
    for sc in SCALES:
        g = sizing.sized_gains(sizing.arm_sizing(robot, lim.scaled(sc)), consts)
        picked, r, wall = _refined(robot, g, lim.scaled(sc), CONFIG)
        gm, err, peak, div = judge(robot, trajs, lim.scaled(sc), [g, picked], pad=2)
        best = float(np.min(grid_npz[f"gm_{sc}"]))
        rows.append({"arm": name, "scale": sc, "fold": fold, "rule_ratio": float(gm[0]) / best,
                     "refined_ratio": float(gm[1]) / best, "grid_best_mm": best,
                     "pick": None if r is None else r["pick"], "feasible": None if r is None else r["feasible"],
                     "refine_s": round(wall, 1), "refined_peak": float(peak[1].max()),
                     "refined_diverged": bool(div[1].any()), "refine_paths": None if r is None else r["paths"],
                     **{f: float(getattr(picked, f)) for f in FIELDS}})
    return rows


def heldout_rows(name, grid_npz):
    """On arm `name` (held out of the fit), per limit scale: the Indy7's constants, the rule's gains and their
    refinement as `fdc-jax gains` makes them (`recommendation`, `refine` at seed `REFINE_SEED`, never this
    module's 0), judged on this module's paths against the grid's best (`grid_npz`, the same paths)."""
    from fdc_jax.control.gains import paper
    from fdc_jax.studies.recommended import recommendation
    (robot, lim), rows = arm(name), []
    trajs, _ = paths(robot)
    for sc in SCALES:
        rec = recommendation(lim.scaled(sc), robot)
        assert rec.config == CONFIG, "the judge must run the controller `fdc-jax gains` recommends"
        picked, r, wall = _refined(robot, rec.gains, rec.limits, rec.config)
        sets = {"indy7_constants": paper(nv=robot.nv), "rule": rec.gains, "refined": picked}
        gm, err, peak, div = judge(robot, trajs, lim.scaled(sc), list(sets.values()), pad=len(sets))
        best = float(np.min(grid_npz[f"gm_{sc}"]))
        rows += [{"arm": name, "scale": sc, "gains": k, "ratio": float(v) / best, "gm_mm": float(v),
                  "grid_best_mm": best, "peak": float(pk.max()), "diverged": bool(dv.any()),
                  **{f: float(getattr(g, f)) for f in FIELDS},
                  **({"pick": None if r is None else r["pick"], "refine_s": round(wall, 1)} if k == "refined" else {})}
                 for (k, g), v, pk, dv in zip(sets.items(), gm, peak, div)]
    return rows
