"""Fit and cross-validate the gain-sizing rule of `fdc_jax.control.sizing` (ours) on several arms.

    python studies/sizing_fit.py grid --out DIR [--arms indy7,ur5e,panda,iiwa14]   # one vmapped batch per arm
    python studies/sizing_fit.py fit --out DIR                                       # fit, leave-one-arm-out
    python studies/sizing_fit.py refine --out DIR [--arms A] [--fold without|all]    # the refinement, held out
    python studies/sizing_fit.py heldout --out DIR2 [--arms gen3,ur10e]              # arms the fit never saw

Per arm at 1x and 0.5x its limits (eq. (24) for the Indy7): `lines_through` a wrist-side singular posture
(a |J|^2 descent over the last joints) and a figure-eight, JD+CFS with the clip governor; judge = the
geometric mean over the paths of the mean position error. `grid`: (a, b0, f_cut) sets, a x the arm's median
|J| -> DIR/<arm>.npz. `fit`: c_a, c_b, c_f on the grid landscapes (log-linear interpolation), on all arms and
without each; the rule's gains rolled out beside the Indy7-constant gains -> DIR/fit.json. `refine`: the
rule of fit.json's fold without the arm (or all), refined on the arm's own paths, judged on these paths
against the grid's best -> DIR/refine_<fold>_<arms>.json. `heldout`: on arms outside the fit, the grid (DIR2/<arm>.npz)
and what `fdc-jax gains` returns, rule and refinement, against its best -> DIR2/heldout_<arm>.json; an arm whose
files exist is read back, not run again (a killed run resumes).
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

from fdc_jax import paper  # noqa: E402
from fdc_jax.control import sizing  # noqa: E402
from fdc_jax.studies.arm_rule_fit import (A_REL, ARMS, B0, F_CUT, FIELDS, HELDOUT, SCALES, arm, fit,  # noqa: E402
                                          heldout_rows, judge, paths, refine_rows)


def commit() -> str:
    return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()


def cmd_grid(args):
    Path(args.out).mkdir(parents=True, exist_ok=True)
    for name in args.arms.split(","):
        if args.cmd == "heldout" and (Path(args.out) / f"{name}.npz").is_file():
            continue  # its grid was run: resume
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
    (out / "fit.json").write_text(json.dumps({"rule": sizing.RULE, "commit": commit(), "folds": {
        k: dict(zip(("loss", "a_scale", "b0_scale", "f_cut_scale"), v)) for k, v in folds.items()},
        "grid": {"a_rel": A_REL, "b0": B0, "f_cut": F_CUT, "scales": SCALES}, "rows": rows}, indent=1))


def cmd_refine(args):
    out, rows = Path(args.out), []
    folds = json.loads((out / "fit.json").read_text())["folds"]
    for n in args.arms.split(","):
        c = folds["all" if args.fold == "all" else f"without_{n}"]
        consts = sizing.FITTED._replace(a_scale=c["a_scale"], b0_scale=c["b0_scale"], f_cut_scale=c["f_cut_scale"])
        for row in refine_rows(n, consts, args.fold, np.load(out / f"{n}.npz")):
            rows.append(row)
            print(f"{n:7s} x{row['scale']:<4} rule {row['rule_ratio']:6.3f}  refined {row['refined_ratio']:6.3f}  "
                  f"peak {row['refined_peak']:.3f}  pick {row['pick']}  ({row['feasible']} feasible, "
                  f"{row['refine_s']:.0f} s)", flush=True)
    from fdc_jax.studies.sizing_refine import REFINE_SEED
    (out / f"refine_{args.fold}_{args.arms.replace(',', '_')}.json").write_text(json.dumps(
        {"rule": sizing.RULE, "commit": commit(), "refine_seed": REFINE_SEED, "rows": rows}, indent=1))


def cmd_heldout(args):
    from fdc_jax.studies.sizing_refine import REFINE_SEED
    cmd_grid(args)
    for n in args.arms.split(","):
        path = Path(args.out) / f"heldout_{n}.json"
        if not path.is_file() or json.loads(path.read_text())["rule"] != sizing.RULE:  # resume: an arm's rows of this rule
            rows = heldout_rows(n, np.load(Path(args.out) / f"{n}.npz"))
            path.write_text(json.dumps({"rule": sizing.RULE, "commit": commit(), "refine_seed": REFINE_SEED,
                                        "rows": rows}, indent=1))
        for r in json.loads(path.read_text())["rows"]:
            print(f"{n:7s} x{r['scale']:<4} {r['gains']:16s} ratio {r['ratio']:6.3f}  gm {r['gm_mm']:.4g} mm  "
                  f"peak {r['peak']:.3f}{'  diverged' if r['diverged'] else ''}", flush=True)


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("cmd", choices=["grid", "fit", "refine", "heldout"])
    p.add_argument("--out", default="studies/results/sizing_fit")
    p.add_argument("--arms", help=f"default: {','.join(ARMS)} ({','.join(HELDOUT)} for heldout)")
    p.add_argument("--fold", choices=["without", "all"], default="without")
    a = p.parse_args()
    a.arms = a.arms or ",".join(HELDOUT if a.cmd == "heldout" else ARMS)
    if missing := [n for n in a.arms.split(",") if not Path(f"models/{n}.xml").is_file()]:
        p.error(f"--arms: no model models/{missing[0]}.xml (arms: {', '.join(ARMS + HELDOUT)})")
    {"grid": cmd_grid, "fit": cmd_fit, "refine": cmd_refine, "heldout": cmd_heldout}[a.cmd](a)
