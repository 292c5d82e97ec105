"""Multi-objective tuners at equal evaluations and equal wall time, judged on fresh held-out paths.

    python studies/compare_fronts.py [CONFIG.toml] [--out DIR] [--set KEY=VALUE ...] [--resume]

The contestants (ours: the vmapped Sobol sweep with batched refinement of its front,
`fdc_jax.studies.front_refine`, settings in [ours]; Optuna NSGA-II and MOTPE with constraints_func,
pymoo NSGA-II, `fdc_jax.studies.compare_fronts`; variants of ours named `sweep+local:KEY=VALUE,...`,
`fdc_jax.studies.front_contestants`) each run `budget` evaluations from the paper's
gains, in the same box, on the same training paths, once per tuner seed. Every run's training front
is judged after every `judge_every` trials on held-out paths drawn from `heldout_seed`. The pooled
reference front: the feasible non-dominated points of `dense_n` Sobol trials judged on the held-out
paths directly and of every point any contestant had judged. Reference point: (the pooled front's
largest error + 10 % of its error range, peak ratio 1), so a front's hypervolume counts only what
stays inside the limits of eq. (3) on paths it never saw. Every ratio is also given against the
dense Sobol trials' own feasible front (hv_ratio_dense, target_dense), at the same point. Writes
DIR/results.json, curves.csv, summary_evals.csv, summary_seconds.csv, fronts.png and the config;
`--set KEY=VALUE` changes a top-level key of the config (a TOML value); `--from-curves` redoes the
summaries, chart and figures from DIR/curves.csv. Every run is recorded in DIR/runs/ as it ends, keyed by
what it depends on (`front_contestants.run_settings`: not the held-out paths): `--resume` after a kill keeps
the recorded runs of the same settings and machine, `--runs-from DEV` judges the runs recorded in DEV on this
config's held-out paths, and `--pick-from DEV` also takes the variant of ours that DEV's curves pick
(`front_contestants.pick`, a rule fixed before any run) and the config's samplers: ours'
settings chosen on one held-out set, judged on another.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(Path(__file__).parent / "configs" / "compare_fronts.toml"))
    ap.add_argument("--out", default="out/compare_fronts")
    ap.add_argument("--from-curves", action="store_true", help="re-read DIR/curves.csv: summaries, chart, figures")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="change a top-level config key")
    ap.add_argument("--resume", action="store_true", help="after a kill: keep the runs recorded in DIR/runs/")
    ap.add_argument("--runs-from", metavar="DEV", help="judge the runs recorded in DEV/runs/ (the same run settings)")
    ap.add_argument("--pick-from", metavar="DEV", help="ours: the variant DEV's curves pick; DEV's runs")
    args = ap.parse_args(argv)
    from fdc_jax.studies import front_contestants as fc
    try:
        cfg, plans = fc.load_config(args.config, args.set)
        if args.pick_from:
            import pandas as pd
            dev = Path(args.pick_from) / "curves.csv"
            if not dev.is_file():
                raise ValueError(f"--pick-from: no {dev}")
            picked = fc.pick(pd.read_csv(dev))
            cfg["contestants"] = [picked] + [c for c in cfg["contestants"] if plans[c][0] != "ours"]
            plans = {n: plans.get(n) or fc.plan(n, cfg["ours"], cfg["budget"]) for n in cfg["contestants"]}
        runs_from = args.runs_from or args.pick_from
        if runs_from and not (Path(runs_from) / "runs").is_dir():
            raise ValueError(f"--runs-from: no recorded runs in {Path(runs_from) / 'runs'}")
    except ValueError as e:
        print(f"compare_fronts: {e}", file=sys.stderr)
        return 2
    if args.from_curves:
        return resummarize(cfg, Path(args.out))
    import jax
    import jax.numpy as jnp
    import numpy as np
    import pandas as pd
    from fdc_jax.common.files import write_json
    from fdc_jax.sim.trajectories import random_singular
    from fdc_jax.studies import compare_fronts as cf
    from fdc_jax.studies.results import start_run
    from fdc_jax.studies.stages import Stages
    out = start_run(args.config, args.out, os.environ.get("FDC_JAX_CACHE_DIR"))  # float64, the compile cache
    with open(out / "config.toml", "a") as f:  # the copy names the keys this run changed
        f.write("".join(f"# this run: --set {s} (replaces the key above)\n" for s in args.set))
        f.write(f"# this run: --pick-from {args.pick_from}: contestants = {cfg['contestants']}\n"
                * bool(args.pick_from))
    if runs_from and Path(runs_from).resolve() != out.resolve():
        import shutil
        shutil.rmtree(out / "runs", ignore_errors=True)
        shutil.copytree(Path(runs_from) / "runs", out / "runs")
    t_start = time.perf_counter()
    bench = cf.make_bench(cfg["duration"], cfg["dt"], cfg["batch"], population=cfg["population"])
    paths = lambda seed, n: jax.tree_util.tree_map(jnp.asarray, random_singular(seed, n, duration=cfg["duration"]))
    train, held = paths(cfg["train_seed"], cfg["n_train"]), paths(cfg["heldout_seed"], cfg["n_heldout"])
    t = time.perf_counter()  # compile both programs before any clock runs
    sizes = {bench.batch, bench.pop} | {kw["batch"] for k, kw in plans.values() if k == "ours" and kw.get("batch")}
    for size in sizes:  # ours' calls and the samplers' call
        bench.objectives(cf.sobol_with_paper(bench, 2, 0), train, size)
    if any(kw.get("grad_every") for _, kw in plans.values()):  # the batched gradient step, at its one shape
        B = cfg["batch"]
        w = jnp.asarray(np.full(B, 0.5))  # not weakly typed, as the step's weights
        jax.block_until_ready(bench._grad(bench.theta(np.full((B, 4), 0.5)), w, jnp.zeros(2), jnp.ones(2),
                                          jnp.asarray(1.0), train))
    compile_s = time.perf_counter() - t
    machine = {"device": jax.devices()[0].device_kind, "cpus": os.cpu_count()}
    try:
        runs = fc.run_all(bench, train, cfg, plans, Stages(out, {"runs": fc.run_settings(cfg), **machine},
                                                           args.resume or bool(runs_from), folder="runs"))
    except ValueError as e:  # recorded runs of other settings or another machine: bad input, exit 2
        print(f"compare_fronts: {e}", file=sys.stderr)
        return 2
    judge = cf.Judge(bench, held)
    dense, dense_s = fc.dense_sweep(judge, cfg["dense_n"], cfg["dense_seed"], Stages(out, {"config": cfg, **machine},
                                                                                      args.resume))
    try:
        rows, reference = cf.judge_runs(runs, judge, dense, cfg["judge_every"])
    except ValueError as e:
        sys.exit(f"compare_fronts: {e}")
    (curves := pd.DataFrame(rows)).to_csv(out / "curves.csv", index=False)
    figs = fc.summarize(cfg, curves, out, reference["dense_front"]["hv_ratio"])
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    result = {"config": cfg, "set": args.set, "picked_from": args.pick_from, "runs_from": runs_from,
              "ours_settings": {n: kw for n, (k, kw) in plans.items() if k == "ours"},
              "commit": commit, "device": jax.devices()[0].device_kind, "cpu_count": os.cpu_count(),
              "sizes": {"train_paths": cfg["n_train"], "heldout_paths": cfg["n_heldout"], "path_s": cfg["duration"],
                        "samples_per_path": int(train.t.shape[1]), "evaluations_per_run": cfg["budget"],
                        "ours_call": bench.batch, "sampler_call_and_population": bench.pop},
              "reference_rule": "pooled front: feasible non-dominated points of the dense Sobol trials and of every "
              "judged point of every contestant, on the held-out paths; point (its largest error + 10 % of its error "
              "range, peak ratio 1 = the limit of eq. (3)); objectives divided by point - ideal for IGD+",
              **reference, "dense": {"trials": cfg["dense_n"], "seconds": dense_s},
              "compile_s": compile_s, "total_s": time.perf_counter() - t_start, **figs}
    write_json(out / "results.json", cf.finite_or_none(result))
    print(json.dumps(figs, indent=1, default=str))
    return 0


def resummarize(cfg, out: Path) -> int:
    """The summaries, chart and figures of results.json again, from DIR/curves.csv (no rollout)."""
    import pandas as pd
    from fdc_jax.common.files import write_json
    from fdc_jax.studies import compare_fronts as cf
    from fdc_jax.studies.front_contestants import summarize
    result = json.loads((out / "results.json").read_text())
    cfg = {**cfg, "contestants": result["config"]["contestants"]}  # as run (--pick-from)
    figs = summarize(cfg, pd.read_csv(out / "curves.csv"), out, result["dense_front"]["hv_ratio"])
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    write_json(out / "results.json", cf.finite_or_none({**result, **figs, "summarized_at_commit": commit}))
    print(json.dumps(figs, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
