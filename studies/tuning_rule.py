"""A tuning rule for the impedance reshaping (b0, a, f_cut): the paper's open problem (section VI).

    python studies/tuning_rule.py [--n 512] [--train 16] [--holdout 32] [--duration 2] [--out DIR]
                                  [--dtype float64] [--resume]

Sweeps a Sobol design of JD+CFS gains on random singularity crossings, fits log f_cut* against the
log limit scale, and judges the rule on held-out crossings beside the paper's gains: the three steps
are described in `fdc_jax.studies.tuning_rule`. Writes DIR/sweep/ (the Parquet sweep, resumable),
DIR/rule.json, DIR/holdout.csv, DIR/best_per_scale.csv, DIR/rule.png.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from fdc_jax.studies.tuning_rule import best_per_scale, fit_rule, holdout_rows, plot, sweep_config


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=512, help="gain sets (Sobol)")
    ap.add_argument("--train", type=int, default=16, help="random training trajectories")
    ap.add_argument("--holdout", type=int, default=32, help="random held-out trajectories")
    ap.add_argument("--duration", type=float, default=2.0, help="[s] per trajectory")
    ap.add_argument("--dtype", default="float64")
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="out/tuning_rule")
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args(argv)
    import jax
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    import pandas as pd
    from fdc_jax.sim import trajectories
    from fdc_jax.studies.config_reader import parse_study_config
    from fdc_jax.studies.sweep import run_sweep
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        cfg = parse_study_config(sweep_config(args.n, args.train, args.duration, args.dtype, args.batch, args.seed),
                                 "<tuning_rule>")
    except ValueError as e:
        ap.error(str(e))
    path = run_sweep(cfg, out / "sweep", resume=args.resume, overwrite=not args.resume)
    df = pd.read_parquet(path)
    best, agg = best_per_scale(df)
    rule = fit_rule(best)
    print(best.to_string(index=False))
    print("rule:", json.dumps(rule))

    holdout = trajectories.random_singular(args.seed + 1000, args.holdout, duration=args.duration)
    hold = holdout_rows(rule, holdout, np.dtype(args.dtype))
    print(hold.to_string(index=False))
    hold.to_csv(out / "holdout.csv", index=False)
    best.to_csv(out / "best_per_scale.csv", index=False)
    (out / "rule.json").write_text(json.dumps({"rule": rule, "sweep_rows": len(df), "n_gain_sets": args.n,
                                               "train_trajectories": args.train + 3, "holdout": args.holdout,
                                               "duration_s": args.duration, "dtype": args.dtype}, indent=2) + "\n")
    plot(agg, hold, out / "rule.png")
    print(f"wrote {out}/rule.json, holdout.csv, best_per_scale.csv, rule.png")


if __name__ == "__main__":
    sys.exit(main())
