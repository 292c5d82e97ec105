"""`studies/gradient_check.py`: does the gradient the tuner follows predict how its judged objective changes? AD against finite differences.
On the first `n_paths` (`--paths`) training paths of a `compare_tuners.py` config (its seed, duration, plant,
limit scale, saturation, governor and margin), at each gain set of `POINTS`, for each log-parameter
(f_cut, b0, a):

- the judged slope: central differences of each path's objective J_k = e_k + mu g_k of
  `fdc_jax.studies.judge.objective` (log tracking, peak excesses g_k) under the study's own controller,
  steps h = 0.01 and 0.1 in the log-parameter;
- the slope the gradient tuner sees: the forward-mode derivative of the same J_k through the
  controller it trains on, for each of `VARIANTS` (`--variants`, default all): the smooth
  spring-force saturation with the exact governor clip, as `fdc_jax.studies.tune` trained until
  now; the smooth saturation with the smooth governor; the judged controller itself; and either
  of those two with the real plant's Coulomb friction tanh(qdot / v) widened from
  v = 0.01 to 0.1 rad/s (`Robot.friction_velocity`), a smooth surrogate of the plant.

Writes DIR/slopes.csv (one row per point, path and parameter) and DIR/summary.md (per variant: sign
agreement with the h = 0.1 difference, its correlation, the median relative error, on all rows and
on those where a path leaves the limits), with the device and wall time.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from fdc_jax.studies.judge import PARAMS

# (f_cut [N], b0, a): the paper's gains, the real-plant gradient tuner's iterates at steps 20, 30, 60
# and its pick, and the real-plant Sobol pick (studies/results/compare_tuners_nric/)
POINTS = {"paper": (300.0, 50.0, 0.04), "grad step 20": (3136.8, 5.92, 0.0715),
          "grad step 30": (5031.6, 10.31, 0.1044), "grad step 60": (2544.7, 26.41, 0.1220),
          "grad pick": (2478.0, 28.0, 0.125), "sobol pick": (442.0, 56.0, 0.089)}
# (saturation, governor, Coulomb friction width of the real plant [rad/s]); None: the judged one
VARIANTS = {"smooth sat + clip": ("smooth", "clip", None), "smooth sat + smooth gov": ("smooth", "smooth", None),
            "judged (exact)": (None, None, None), "exact + friction v x10": (None, None, 0.1),
            "smooth sat + friction v x10": ("smooth", "clip", 0.1)}
STEPS = (0.01, 0.1)


def shown(path) -> str:
    """A path as written in the results: relative to the working directory where it can be."""
    p = Path(path).resolve()
    return str(p.relative_to(Path.cwd())) if p.is_relative_to(Path.cwd()) else str(p)


def slopes(cfg: dict, n_paths: int, variant_names, stages=None) -> tuple:
    """The judged (finite-difference) and AD slopes of the module docstring on the first `n_paths` training
    paths of compare_tuners config `cfg`: (slopes table, the paths' indices, refs, scale). With `stages`
    (`fdc_jax.studies.stages.Stages`), the judged values and each variant's slopes are recorded as they end,
    and those recorded before are taken instead of computed (a resume after a kill)."""
    from fdc_jax.studies.stages import Stages
    stages = stages or Stages(Path("."), {}, resume=False, enabled=False)
    import jax
    import jax.numpy as jnp
    import pandas as pd
    from fdc_jax.control.config import mode
    from fdc_jax.control.gains import paper
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.model.real_plant import real_plant_for
    from fdc_jax.model.robot import load_robot
    from fdc_jax.sim.rollout import simulate
    from fdc_jax.sim.trajectories import random_nonsingular, random_singular
    from fdc_jax.common.devices import vmap_sharded

    seed, dur, scale, mu = cfg["seed"], cfg["duration"], cfg["scales"][0], cfg["mu"]
    nominal = load_robot()
    real = real_plant_for(nominal)[0] if cfg.get("nric") else None
    trajs = random_singular(seed + 11, cfg["n_train"], duration=dur)
    if cfg.get("nonsingular_train"):
        ns = random_nonsingular(seed + 13, cfg["nonsingular_train"], duration=dur)
        trajs = jax.tree_util.tree_map(lambda a, b: np.concatenate([np.asarray(a), np.asarray(b)]), trajs, ns)
    n = int(trajs.t.shape[0])
    pick = np.unique(np.linspace(0, n - 1, min(n_paths, n)).round().astype(int))  # crossings and figure-eights
    trajs = jax.tree_util.tree_map(lambda x: jnp.asarray(np.asarray(x)[pick]), trajs)
    lim = paper_limits()
    limits = lim.scaled(scale)
    judged = mode("JD+CFS", saturation=cfg.get("saturation", "continuous"), nric=real is not None,
                  governor=cfg.get("governor", "none"), margin=cfg["margin"])
    base = paper()

    def metrics(control, theta, traj, plant=real):
        g = base.replace(f_cut=jnp.exp(theta[0]), b0=jnp.exp(theta[1]), a=jnp.exp(theta[2]))
        from fdc_jax.control.fdc import fdc
        return simulate(fdc(nominal, plant, g, control, limits), traj, limits, decimation=traj.t.shape[0])[0]

    def path_J(control, theta, traj, refs, plant=real):
        m = metrics(control, theta, traj, plant)
        e = jnp.log(jnp.maximum(m.pos_err_rms_mm / refs[0], 1e-9)) + jnp.log(jnp.maximum(m.rot_err_rms_deg / refs[1],
                                                                                          1e-9))
        if cfg.get("tracking", "ratio") != "log":
            e = m.pos_err_rms_mm / refs[0] + m.rot_err_rms_deg / refs[1]
        g = jax.nn.relu(m.qd_ratio_max - 1.0) + jax.nn.relu(m.qdd_ratio_max - 1.0)
        return jnp.stack([e + mu * g, g])

    pts = np.log(np.array(list(POINTS.values())))
    shifts = [np.zeros(3)] + [s * h * np.eye(3)[i] for h in STEPS for i in range(3) for s in (1, -1)]
    if (saved := stages.get("judged")) is None:
        # refs as compare_tuners: the paper's gains on these paths under the judged controller
        m0 = vmap_sharded(lambda tr: metrics(judged, jnp.asarray(pts[0]), tr), (True,))(trajs)
        refs = [float(np.mean(m0.pos_err_rms_mm)), float(np.mean(m0.rot_err_rms_deg))]
        # judged values at every point and every +-h step along every parameter
        thetas = jnp.asarray(np.concatenate([pts + d for d in shifts]))
        val = vmap_sharded(lambda tr, th: jax.vmap(lambda t: path_J(judged, t, tr, jnp.asarray(refs)))(th),
                           (True, False))
        stages.put("judged", saved := {"refs": refs, "V": np.asarray(val(trajs, thetas)).tolist()})
    refs = jnp.asarray(saved["refs"])
    V = np.asarray(saved["V"], float).reshape(len(pick), len(shifts), len(pts), 2)
    rows = []
    fd = {}
    for j, h in enumerate(STEPS):
        for i in range(3):
            k = 1 + 6 * j + 2 * i
            fd[(h, i)] = (V[:, k] - V[:, k + 1]) / (2 * h)  # (paths, points, 2)
    ad = {}
    variants = {k: VARIANTS[k] for k in variant_names}
    for name, (sat, gov, v) in variants.items():
        ctl = judged if sat is None else judged.replace(saturation=sat, governor=gov)
        plant = real if v is None or real is None else dataclasses.replace(real, friction_velocity=v)
        tangents = jnp.asarray(np.repeat(np.eye(3)[None], len(pts), 0).reshape(-1, 3))
        th_rep = jnp.asarray(np.repeat(pts, 3, axis=0))

        def jvp_one(tr, th, tg, ctl=ctl, plant=plant):
            return jax.vmap(lambda t, d: jax.jvp(lambda x: path_J(ctl, x, tr, refs, plant), (t,), (d,))[1])(th, tg)
        t0 = time.perf_counter()
        if (done := stages.get(f"ad {name}")) is None:
            stages.put(f"ad {name}", done := np.asarray(vmap_sharded(jvp_one, (True, False, False))(
                trajs, th_rep, tangents)).tolist())
        ad[name] = np.asarray(done, float).reshape(len(pick), len(pts), 3, 2)
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    for p, path in enumerate(pick):
        for q, point in enumerate(POINTS):
            for i, par in enumerate(PARAMS):
                row = {"point": point, "path": int(path), "param": par, "J": V[p, 0, q, 0], "excess": V[p, 0, q, 1]}
                for h in STEPS:
                    row[f"fd_J_h{h}"], row[f"fd_excess_h{h}"] = fd[(h, i)][p, q]
                for name in variants:
                    row[f"ad_J {name}"], row[f"ad_excess {name}"] = ad[name][p, q, i]
                rows.append(row)
    return pd.DataFrame(rows), pick, refs, scale


def summarize(df, variant_names):
    """Per slope (J, excess), row subset (all, paths outside) and variant: sign agreement with the h = 0.1
    difference, the correlation and the median relative error."""
    import pandas as pd
    variants = list(dict.fromkeys(variant_names))
    summary = []
    for what in ("J", "excess"):
        ref = df[f"fd_{what}_h0.1"].to_numpy()
        for subset, mask in (("all rows", np.abs(ref) > 1e-6), ("paths outside", (df.excess > 0).to_numpy())):
            for name in variants:
                a = df[f"ad_{what} {name}"].to_numpy()[mask]
                r = ref[mask]
                summary.append({"slope of": what, "rows": f"{subset} ({int(mask.sum())})", "variant": name,
                                "same sign as h=0.1": float(np.mean(np.sign(a) == np.sign(r))) if len(r) else np.nan,
                                "correlation": float(np.corrcoef(a, r)[0, 1]) if len(r) > 2 else np.nan,
                                "median |ad - fd| / |fd|": float(np.median(np.abs(a - r) / np.maximum(np.abs(r), 1e-12)))
                                if len(r) else np.nan})
    return pd.DataFrame(summary)
