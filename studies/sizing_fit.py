"""Fit and cross-validate the gain-sizing rule of `fdc_jax.control.sizing` (ours) on several arms.

    python studies/sizing_fit.py grid --out DIR [--arms indy7,ur5e,panda,iiwa14]   # one vmapped batch per arm
    python studies/sizing_fit.py fit --out DIR                                       # fit, leave-one-arm-out

Per arm and limit scale (1x, 0.5x its limits; the Indy7's are eq. (24)): three 2 s paths, a 2 s and a
1 s straight task-space line through a wrist-side singular posture (`singular_line`; the posture from a
quick |J|^2 descent over the last joints, here in the driver) and the Fig. 7 figure-eight (2 s).
JD+CFS with the clip governor (margin 0.95). Judge: the geometric mean over the paths of the mean
position error, a set counted only if no path diverged. `grid` runs a (a, b0, f_cut) grid, a relative
to the arm's median |J|, and writes DIR/<arm>.npz; `fit` fits c_a, c_b, c_f of the rule on the grid
landscapes (log-linear interpolation), leave-one-arm-out, rolls the derived gains out, and writes
DIR/fit.json and a table beside the Indy7-constant gains (the paper's b0, a, f_cut).
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from fdc_jax.control import sizing  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.control.limits import load_limits, paper_limits  # noqa: E402
from fdc_jax.model.robot import load_robot, singularity_measure  # noqa: E402
from fdc_jax.model.terms import robot_terms  # noqa: E402
from fdc_jax.sim import trajectories as tj  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402

ARMS = {"indy7": None, "ur5e": "models/ur5e_limits.json", "panda": "models/panda_limits.json",
        "iiwa14": "models/iiwa14_limits.json"}
SCALES = (1.0, 0.5)
A_REL = (0.03125, 0.0625, 0.125, 0.25, 0.5, 1.0, 2.0)  # x median |J|
B0 = (0.5, 1.5, 5.0, 15.0, 50.0, 150.0)  # [N m s/rad]
F_CUT = (30.0, 100.0, 300.0, 1000.0, 3000.0, 10000.0, 30000.0)  # [N]
G_MAX = len(A_REL) * len(B0) * len(F_CUT)  # one batch shape for every call: one compile per arm
CONFIG = mode("JD+CFS", saturation="continuous", governor="clip", margin=0.95)


def arm(name):
    robot = load_robot(f"models/{name}.xml", site="tcp", dtype=jnp.float64)
    lim = paper_limits() if ARMS[name] is None else load_limits(ARMS[name], robot.nv)
    return robot, lim


def wrist_posture(robot, seed=0, n=64, steps=300):
    """A posture with sigma_min(J) ~ 0 reached by moving only the last 3 (6-DOF) or 4 joints from near home."""
    from fdc_jax.model.ik import home_posture
    k = 3 if robot.nv == 6 else 4
    free = jnp.arange(robot.nv) >= robot.nv - k
    lo, hi = sizing.joint_ranges(robot)
    m2 = lambda q: singularity_measure(robot_terms(robot, q, jnp.zeros_like(q), backend="chain").J) ** 2
    q0 = np.clip(home_posture(robot) + np.random.default_rng(seed).normal(0, 0.4, (n, robot.nv)), lo + 0.05, hi - 0.05)

    def descend(q):
        g = jnp.where(free, jax.grad(m2)(q), 0.0)
        q = q - 0.05 * jnp.minimum(1.0, 20 * jnp.sqrt(m2(q))) * g / (jnp.linalg.norm(g) + 1e-12)
        return jnp.clip(q, lo + 0.05, hi - 0.05)  # inside the joint ranges

    step = jax.jit(jax.vmap(descend))
    q = jnp.asarray(q0)
    for _ in range(steps):
        q = step(q)
    smin = np.array([np.linalg.svd(np.asarray(robot_terms(robot, x, 0 * x, backend="chain").J), compute_uv=False)[-1]
                     for x in q])
    dist = np.linalg.norm(np.asarray(q) - home_posture(robot), axis=1)
    ok = np.flatnonzero(smin < 1e-4)
    return np.asarray(q[ok[np.argmin(dist[ok])]])


def paths(robot, seed=0, tries=8):
    """The three judging paths of one arm (a new `seed` gives new ones: held-out paths)."""
    qs = wrist_posture(robot, seed)
    for k in range(tries):  # a new joint step d where a line's start is out of reach
        d = np.deg2rad(np.random.default_rng(1000 * seed + k).uniform(-3, 3, robot.nv))
        d[-3:] += np.deg2rad(6) * np.sign(d[-3:])
        specs = [tj.SingularSpec("wrist", qs, d, np.zeros(robot.nv), 0.0, 2.0, 1),
                 tj.SingularSpec("wrist", qs, d, np.zeros(robot.nv), 0.5, 1.0, 1)]
        try:
            out = [tj.singular_line(robot, s, 2.0) for s in specs] + [tj.nonsingular(robot, duration=2.0, amplitude=(0.02, 0.0375, 0.01), tilt=(4.0, 2.5))]
        except ValueError:
            continue
        return tj.stack(out), {"q_singular_deg": np.degrees(qs).round(4).tolist(),
                               "d_deg": np.degrees(d).round(4).tolist()}
    raise ValueError(f"no reachable line through {np.degrees(qs).round(2)} deg")


@jax.jit
def batch(robot, trajs, limits, gains):
    T = trajs.t.shape[1]
    one = lambda g, i: simulate(robot, g, jax.tree_util.tree_map(lambda x: x[i], trajs), CONFIG, limits, decimation=T)[0]
    P = trajs.t.shape[0]
    return jax.vmap(lambda g: jax.vmap(lambda i: one(g, i))(jnp.arange(P)))(gains)


def judge(robot, trajs, limits, pts):
    """Geometric-mean error (inf if any path diverged), per-path errors and peaks, for (a, b0, f_cut) rows."""
    base = paper(nv=robot.nv)
    pts = np.asarray(pts, float)
    pad = np.concatenate([pts, np.repeat(pts[:1], G_MAX - len(pts), 0)])
    g = jax.vmap(lambda a, b, f: base.replace(a=a, b0=b, f_cut=f))(*map(jnp.asarray, pad.T))
    m = jax.device_get(batch(robot, trajs, limits, g))
    err, div = np.asarray(m.pos_err_mean_mm)[: len(pts)], np.asarray(m.diverged)[: len(pts)]
    gm = np.where(div.any(1), np.inf, np.exp(np.log(np.maximum(err, 1e-9)).mean(1)))
    peak = np.maximum(m.qd_ratio_max, m.qdd_ratio_max)[: len(pts)]
    return gm, err, peak, div


def cmd_grid(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.arms.split(","):
        robot, lim = arm(name)
        s = sizing.arm_sizing(robot, lim)
        trajs, info = paths(robot)
        a_med = s.measure_quantiles[sizing.QUANTILES.index(0.5)]
        pts = np.array([(a_med * a, b, f) for a, b, f in itertools.product(A_REL, B0, F_CUT)])
        res = {}
        for sc in SCALES:
            gm, err, peak, div = judge(robot, trajs, lim.scaled(sc), pts)
            res.update({f"gm_{sc}": gm, f"err_{sc}": err, f"peak_{sc}": peak, f"div_{sc}": div})
            print(f"{name} x{sc}: best {gm.min():.4g} mm at a, b0, f_cut = {pts[gm.argmin()].round(4)}", flush=True)
        np.savez(out / f"{name}.npz", pts=pts, sizing=json.dumps(s.to_dict()), paths=json.dumps(info), **res)


def landscape(arm_npz, sc):
    """log(gm / best) on the grid as a function of log (a_rel, b0, f_cut), clamped to the grid's box."""
    from scipy.interpolate import RegularGridInterpolator
    gm = np.log(arm_npz[f"gm_{sc}"].reshape(len(A_REL), len(B0), len(F_CUT)))
    gm = np.where(np.isfinite(gm), gm, np.max(gm[np.isfinite(gm)]) + 3) - np.min(gm[np.isfinite(gm)])
    f = RegularGridInterpolator([np.log(A_REL), np.log(B0), np.log(F_CUT)], gm)
    lo, hi = np.log([A_REL[0], B0[0], F_CUT[0]]), np.log([A_REL[-1], B0[-1], F_CUT[-1]])
    return lambda x: f(np.clip(np.log(x), lo, hi))


def fit(data, names):
    """c_a, c_b, c_f minimising the mean interpolated log ratio to the grid's best over `names` and SCALES."""
    c = np.array(list(itertools.product(*[np.geomspace(*r, 41) for r in
                                          ((A_REL[0], A_REL[-1]), (0.05, 50.0), (1.0, 3000.0))])))
    loss = np.zeros(len(c))
    for n, sc in itertools.product(names, SCALES):
        fb, ff = feat(data[n], sc)
        loss += landscape(data[n], sc)(c * [1.0, fb, ff]) / (len(names) * len(SCALES))
    i = int(np.argmin(loss))
    return (float(loss[i]), *map(float, c[i]))


def feat(arm_npz, sc):
    s = sizing.sizing_from_dict(json.loads(str(arm_npz["sizing"])))
    s = s._replace(qd_max=s.qd_max * sc, qdd_max=s.qdd_max * sc)
    v = sizing.sized_values(s, sizing.FITTED._replace(b0_scale=1.0, f_cut_scale=1.0))
    return v["b0"], v["f_cut"]


def cmd_fit(args):
    out = Path(args.out)
    names = [n for n in ARMS if (out / f"{n}.npz").is_file()]
    data = {n: dict(np.load(out / f"{n}.npz")) for n in names}
    folds = {"all": fit(data, names), **{f"without_{n}": fit(data, [m for m in names if m != n]) for n in names}}
    rows = []
    for n in names:
        robot, lim = arm(n)
        trajs, _ = paths(robot)
        a_med = json.loads(str(data[n]["sizing"]))["measure_quantiles"][sizing.QUANTILES.index(0.5)]
        for sc in SCALES:
            sets = {k: (c[1] * a_med, c[2] * feat(data[n], sc)[0], c[3] * feat(data[n], sc)[1])
                    for k, c in (("fit_all", folds["all"]), ("held_out", folds[f"without_{n}"]))}
            sets["indy7_constants"] = (1 / 25, 50.0, 300.0)
            gm, err, peak, div = judge(robot, trajs, lim.scaled(sc), list(sets.values()))
            best = float(np.min(data[n][f"gm_{sc}"]))
            for (k, p), g, e, pk, dv in zip(sets.items(), gm, err, peak, div):
                rows.append({"arm": n, "scale": sc, "gains": k, "a": p[0], "b0": p[1], "f_cut": p[2], "gm_mm": float(g),
                             "ratio": float(g) / best, "err_mm": e.tolist(), "peak": pk.tolist(), "diverged": bool(dv.any())})
                print(f"{n:7s} x{sc:<4} {k:16s} ratio {g / best:6.3f}  gm {g:.4g} mm  peak {pk.max():.3f}", flush=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    (out / "fit.json").write_text(json.dumps({"rule": sizing.RULE, "commit": commit, "folds": {
        k: dict(zip(("loss", "a_scale", "b0_scale", "f_cut_scale"), map(float, v))) for k, v in folds.items()},
        "grid": {"a_rel": A_REL, "b0": B0, "f_cut": F_CUT, "scales": SCALES}, "rows": rows}, indent=1))


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("cmd", choices=["grid", "fit"])
    p.add_argument("--out", default="studies/results/sizing_fit")
    p.add_argument("--arms", default=",".join(ARMS))
    a = p.parse_args()
    (cmd_grid if a.cmd == "grid" else cmd_fit)(a)
