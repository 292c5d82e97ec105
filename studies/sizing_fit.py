"""Fit and cross-validate the gain-sizing rule of `fdc_jax.control.sizing` (ours) on several arms.

    python studies/sizing_fit.py grid --out DIR [--arms indy7,ur5e,panda,iiwa14]   # one vmapped batch per arm
    python studies/sizing_fit.py fit --out DIR                                       # fit, leave-one-arm-out
    python studies/sizing_fit.py refine --out DIR [--arms A] [--fold without|all]    # the refinement, held out

Per arm at 1x and 0.5x its limits (eq. (24) for the Indy7): `lines_through` a wrist-side singular posture
(a |J|^2 descent over the last joints) and a figure-eight, JD+CFS with the clip governor; judge = the
geometric mean over the paths of the mean position error. `grid`: (a, b0, f_cut) sets, a x the arm's median
|J| -> DIR/<arm>.npz. `fit`: c_a, c_b, c_f on the grid landscapes (log-linear interpolation), on all arms and
without each; the rule's gains rolled out beside the Indy7-constant gains -> DIR/fit.json. `refine`: the
rule of fit.json's fold without the arm (or all), refined by `fdc_jax.studies.sizing_refine` on the arm's own
paths (seed `REFINE_SEED`, never this script's 0), then judged on this script's paths against the grid's best
-> DIR/refine_<fold>.json.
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

from fdc_jax import load_robot, mode, paper, paper_limits, robot_terms  # noqa: E402
from fdc_jax.control import sizing  # noqa: E402
from fdc_jax.control.limits import load_limits  # noqa: E402
from fdc_jax.model.ik import home_posture  # noqa: E402
from fdc_jax.model.robot import singularity_measure  # noqa: E402
from fdc_jax.studies.sizing_check import lines_through, run_batch  # noqa: E402

ARMS = {"indy7": None, **{n: f"models/{n}_limits.json" for n in ("ur5e", "panda", "iiwa14")}}
SCALES = (1.0, 0.5)
A_REL = (0.0625, 0.125, 0.25, 0.5, 1.0)  # x median |J|
B0 = (0.5, 2.0, 8.0, 32.0, 128.0)  # [N m s/rad]
F_CUT = (100.0, 300.0, 1000.0, 3000.0, 10000.0, 30000.0)  # [N]
G_MAX = len(A_REL) * len(B0) * len(F_CUT)  # one batch shape for every call: one compile per arm
FIELDS = ("a", "b0", "f_cut")  # the grid's gains
CONFIG = mode("JD+CFS", saturation="continuous", governor="clip", margin=0.95)


def arm(name):
    robot = load_robot(f"models/{name}.xml", site="tcp", dtype=jnp.float64)
    return robot, paper_limits() if ARMS[name] is None else load_limits(ARMS[name], robot.nv)


def wrist_posture(robot, seed=0, n=64, steps=300):
    """sigma_min(J) < 1e-4 reached by moving only the last 3 (6-DOF) or 4 joints, nearest home."""
    free, (lo, hi) = jnp.arange(robot.nv) >= robot.nv - (3 if robot.nv == 6 else 4), sizing.joint_ranges(robot)
    m2 = lambda q: singularity_measure(robot_terms(robot, q, jnp.zeros_like(q), backend="chain").J) ** 2

    def descend(q):
        g = jnp.where(free, jax.grad(m2)(q), 0.0)
        q = q - 0.05 * jnp.minimum(1.0, 20 * jnp.sqrt(m2(q))) * g / (jnp.linalg.norm(g) + 1e-12)
        return jnp.clip(q, lo + 0.05, hi - 0.05)  # inside the joint ranges
    step, q = jax.jit(jax.vmap(descend)), jnp.asarray(np.clip(home_posture(robot) + np.random.default_rng(
        seed).normal(0, 0.4, (n, robot.nv)), lo + 0.05, hi - 0.05))
    for _ in range(steps):
        q = step(q)
    smin = np.asarray(jax.jit(jax.vmap(lambda x: jnp.linalg.svd(
        robot_terms(robot, x, 0 * x, backend="chain").J, compute_uv=False)[-1]))(q))
    ok = np.flatnonzero(smin < 1e-4)
    return np.asarray(q[ok[np.argmin(np.linalg.norm(np.asarray(q)[ok] - home_posture(robot), axis=1))]])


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


def cmd_grid(args):
    Path(args.out).mkdir(parents=True, exist_ok=True)
    for name in args.arms.split(","):
        (robot, lim), res = arm(name), {}
        s, (trajs, info) = sizing.arm_sizing(robot, lim), paths(robot)
        pts = np.array([(s.measure_quantiles[2] * a, b, f) for a, b, f in itertools.product(A_REL, B0, F_CUT)])
        sets = [paper(nv=robot.nv).replace(a=jnp.asarray(a), b0=jnp.asarray(b), f_cut=jnp.asarray(f)) for a, b, f in
                pts]
        for sc in SCALES:
            gm, err, peak, div = judge(robot, trajs, lim.scaled(sc), sets)
            res.update({f"gm_{sc}": gm, f"err_{sc}": err, f"peak_{sc}": peak, f"div_{sc}": div})
            print(f"{name} x{sc}: best {gm.min():.4g} mm at a, b0, f_cut = {pts[gm.argmin()].round(4)}", flush=True)
        np.savez(Path(args.out) / f"{name}.npz", pts=pts, sizing=json.dumps(s.to_dict()), paths=json.dumps(info), **res)


def landscape(arm_npz, sc):
    """log(gm / best) on the grid as a function of (a_rel, b0, f_cut), log-linear, clamped to the grid's box."""
    from scipy.interpolate import RegularGridInterpolator
    gm = np.log(arm_npz[f"gm_{sc}"].reshape(len(A_REL), len(B0), len(F_CUT)))
    gm = np.where(np.isfinite(gm), gm, np.max(gm[np.isfinite(gm)]) + 3) - np.min(gm[np.isfinite(gm)])
    f = RegularGridInterpolator([np.log(A_REL), np.log(B0), np.log(F_CUT)], gm)
    return lambda x: f(np.clip(np.log(x), np.log([A_REL[0], B0[0], F_CUT[0]]), np.log([A_REL[-1], B0[-1], F_CUT[-1]])))


def feat(arm_npz, sc):
    """The rule's b0 and f_cut at c_b = c_f = 1 for the arm at limit scale sc."""
    s = sizing.sizing_from_dict({"m_nric": (d := json.loads(str(arm_npz["sizing"])))["m_home"], **d})  # pre-m_nric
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


def cmd_fit(args):
    names = [n for n in ARMS if ((out := Path(args.out)) / f"{n}.npz").is_file()]
    data = {n: dict(np.load(out / f"{n}.npz")) for n in names}
    folds = {"all": fit(data, names), **{f"without_{n}": fit(data, [m for m in names if m != n]) for n in names}}
    rows = []
    for n in names:
        (robot, lim), (trajs, _) = arm(n), paths(arm(n)[0])
        for sc in SCALES:
            rule = lambda c: sizing.sized_gains(sizing.arm_sizing(robot, lim.scaled(sc)), sizing.FITTED._replace(
                a_scale=c[1], b0_scale=c[2], f_cut_scale=c[3]))  # the whole rule: K from Lambda, NRIC from M too
            sets = {"fit_all": rule(folds["all"]), "held_out": rule(folds[f"without_{n}"]),
                    "indy7_constants": paper(nv=robot.nv)}
            gm, err, peak, div = judge(robot, trajs, lim.scaled(sc), list(sets.values()))
            best = float(np.min(data[n][f"gm_{sc}"]))
            for (k, g), v, e, pk, dv in zip(sets.items(), gm, err, peak, div):
                rows.append({"arm": n, "scale": sc, "gains": k, **{f: float(getattr(g, f)) for f in FIELDS},
                             "gm_mm": float(v), "ratio": float(v) / best, "err_mm": e.tolist(), "peak": pk.tolist()})
                print(f"{n:7s} x{sc:<4} {k:16s} ratio {v / best:6.3f}  gm {v:.4g} mm  peak {pk.max():.3f}", flush=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    (out / "fit.json").write_text(json.dumps({"rule": sizing.RULE, "commit": commit, "folds": {
        k: dict(zip(("loss", "a_scale", "b0_scale", "f_cut_scale"), v)) for k, v in folds.items()},
        "grid": {"a_rel": A_REL, "b0": B0, "f_cut": F_CUT, "scales": SCALES}, "rows": rows}, indent=1))


def cmd_refine(args):
    import time

    from fdc_jax.studies.sizing_refine import REFINE_SEED, refine
    assert REFINE_SEED != 0, "the refinement must not draw this script's paths"
    out, rows = Path(args.out), []
    folds = json.loads((out / "fit.json").read_text())["folds"]
    for n in args.arms.split(","):
        (robot, lim), (trajs, _) = arm(n), paths(arm(n)[0])
        c = folds["all" if args.fold == "all" else f"without_{n}"]
        consts = sizing.FITTED._replace(a_scale=c["a_scale"], b0_scale=c["b0_scale"], f_cut_scale=c["f_cut_scale"])
        for sc in SCALES:
            g = sizing.sized_gains(sizing.arm_sizing(robot, lim.scaled(sc)), consts)
            t0 = time.perf_counter()
            r = refine(robot, g, lim.scaled(sc), CONFIG)
            wall = time.perf_counter() - t0
            picked = g if r is None else g.replace(**{k: getattr(g, k) * r["factors"][k] for k in FIELDS})
            gm, err, peak, div = judge(robot, trajs, lim.scaled(sc), [g, picked], pad=2)
            best = float(np.min(np.load(out / f"{n}.npz")[f"gm_{sc}"]))
            row = {"arm": n, "scale": sc, "fold": args.fold, "rule_ratio": float(gm[0]) / best,
                   "refined_ratio": float(gm[1]) / best, "grid_best_mm": best, "pick": None if r is None else r["pick"],
                   "feasible": None if r is None else r["feasible"], "refine_s": round(wall, 1),
                   "refined_peak": float(peak[1].max()), "refined_diverged": bool(div[1].any()),
                   "refine_paths": None if r is None else r["paths"], **{f: float(getattr(picked, f)) for f in FIELDS}}
            rows.append(row)
            print(f"{n:7s} x{sc:<4} rule {row['rule_ratio']:6.3f}  refined {row['refined_ratio']:6.3f}  "
                  f"peak {row['refined_peak']:.3f}  pick {row['pick']}  ({row['feasible']} feasible, {wall:.0f} s)",
                  flush=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    (out / f"refine_{args.fold}_{args.arms.replace(',', '_')}.json").write_text(json.dumps(
        {"rule": sizing.RULE, "commit": commit, "refine_seed": REFINE_SEED, "rows": rows}, indent=1))


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("cmd", choices=["grid", "fit", "refine"])
    p.add_argument("--out", default="studies/results/sizing_fit")
    p.add_argument("--arms", default=",".join(ARMS))
    p.add_argument("--fold", choices=["without", "all"], default="without")
    a = p.parse_args()
    {"grid": cmd_grid, "fit": cmd_fit, "refine": cmd_refine}[a.cmd](a)
