"""Single-objective tuners from the paper's gains, charged measured wall time, judged path by path on fresh paths.

    python studies/compare_tuners_paired.py [CONFIG.toml] [--out DIR]

The contestants of `fdc_jax.studies.compare_paired` (a Sobol sweep, Optuna TPE and CMA-ES, the
gradient step of fdc-jax tune) each get `budget` evaluations in one box centred on the paper's
gains, their first trial the paper's gains, on the same `n_train` training paths, once per tuner
seed; a gradient step is charged the evaluations its measured wall time buys. Each pick and the
paper's gains are then judged on `n_heldout` held-out paths drawn from `heldout_seed`, and
compared path by path: paired differences of J and of the fraction inside, with crossed
bootstrap intervals over seeds and paths (`fdc_jax.studies.bootstrap`). Writes DIR/config.toml,
picks.csv, heldout_paths.csv, results.json and results.md (the table, the command, the config
and the commit).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from fdc_jax.studies import compare_paired as cp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(Path(__file__).parent / "configs" / "tuners_paired.toml"))
    ap.add_argument("--out", default="out/compare_tuners_paired")
    args = ap.parse_args(argv)
    try:
        cfg = cp.check_config(tomllib.loads(Path(args.config).read_text()))
    except (OSError, ValueError) as e:  # tomllib's TOMLDecodeError is a ValueError
        ap.error(f"{args.config}: {e}")
    import jax
    import numpy as np
    import pandas as pd
    from fdc_jax.common.files import write_json
    from fdc_jax.studies.judge import PARAMS, tracking_refs
    from fdc_jax.studies.results import start_run
    out = start_run(args.config, args.out, os.environ.get("FDC_JAX_CACHE_DIR"))  # float64, the compile cache
    t_start = time.perf_counter()
    bench = cp.bench_of(cfg)
    paths = lambda seed, n: cp.path_set(seed, n, cfg["duration"], cfg.get("payload_kg"))
    train, held = paths(cfg["train_seed"], cfg["n_train"]), paths(cfg["heldout_seed"], cfg["n_heldout"])
    refs = tracking_refs(bench.metrics(cp.paper_theta()[None], train))  # J's normalisation, not charged
    compile_s = cp.warm_up(bench, train, refs)  # both programs compiled before any clock runs

    runs, prices = {name: [] for name in cfg["contestants"]}, []
    for seed in cfg["seeds"]:
        prices.append(cp.eval_price(bench, train, refs))
        for name in cfg["contestants"]:
            pick = cp.run_contestant(name, bench, train, refs, cfg["budget"], seed, prices[-1])
            runs[name].append(pick)
            print(f"{name} seed {seed}: {pick.trials} trials, {pick.steps} steps, {pick.evals:.1f} evaluations, "
                  f"{pick.seconds:.1f} s, training J {pick.train_J:.4f}", flush=True)

    t = time.perf_counter()
    thetas = np.vstack([cp.paper_theta()] + [p.theta for name in runs for p in runs[name]])
    PJ, PI, PE = cp.judge_paths(bench, thetas, held, refs)
    judge_s = time.perf_counter() - t
    S = len(cfg["seeds"])
    rows_of = lambda A: {cp.PAPER_ROW: A[:1], **{n: A[1 + i * S:1 + (i + 1) * S] for i, n in enumerate(runs)}}
    J, inside, err = rows_of(PJ), rows_of(PI), rows_of(PE)
    rows = cp.paired_table(J, inside, runs, n_resamples=cfg["n_resamples"], err=err)

    picks = [{"contestant": name, "seed": seed, **dict(zip(PARAMS, np.exp(p.theta).tolist())),
              "train_J": p.train_J, "heldout_J": float(J[name][s].mean()), "inside": float(inside[name][s].mean()),
              "err_mm": float(np.nanmean(err[name][s])),
              "evals": p.evals, "seconds": p.seconds, "trials": p.trials, "steps": p.steps}
             for name in runs for s, (seed, p) in enumerate(zip(cfg["seeds"], runs[name]))]
    pd.DataFrame(picks).to_csv(out / "picks.csv", index=False)
    long = [{"contestant": name, "seed": (cfg["seeds"][s] if name != cp.PAPER_ROW else None), "path": k,
             "J": float(J[name][s, k]), "inside": bool(inside[name][s, k]), "err_mm": float(err[name][s, k])}
            for name in J for s in range(len(J[name])) for k in range(J[name].shape[1])]
    pd.DataFrame(long).to_csv(out / "heldout_paths.csv", index=False)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    result = {"config": cfg, "commit": commit, "device": jax.devices()[0].device_kind, "cpu_count": os.cpu_count(),
              "samples_per_path": int(train[0].t.shape[1]), "tracking_refs": list(refs), "box": bench.box,
              "eval_price_s": prices, "compile_s": compile_s, "judge_s": judge_s,
              "total_s": time.perf_counter() - t_start, "table": cp.as_json(rows)}
    write_json(out / "results.json", result)
    command = "python studies/compare_tuners_paired.py " + " ".join(argv if argv is not None else sys.argv[1:])
    (out / "results.md").write_text(
        f"# Single-objective tuners, paired on fresh held-out paths\n\n    {command}\n\n"
        f"Config: `{args.config}` (copied as `config.toml`). Commit: {commit}. {result['total_s']:.0f} s on "
        f"{os.cpu_count()} CPU cores ({result['device']}), float64. {cfg['n_train']} training paths (seed "
        f"{cfg['train_seed']}), {cfg['n_heldout']} held-out paths (seed {cfg['heldout_seed']}), "
        f"{cfg['duration']} s each; {cfg['budget']} evaluations per run, {S} tuner seeds {cfg['seeds']}; "
        f"intervals: 95 % crossed bootstrap over seeds and paths ({cfg['n_resamples']} resamples).\n\n"
        + cp.markdown(rows))
    print(cp.markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
