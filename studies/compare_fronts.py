"""Multi-objective tuners at equal evaluations and equal wall time, judged on fresh held-out paths.

    python studies/compare_fronts.py [CONFIG.toml] [--out DIR]

The contestants of `fdc_jax.studies.compare_fronts` (our vmapped Sobol sweep with gradient
refinement of its front, Optuna NSGA-II and MOTPE with constraints_func, pymoo NSGA-II) each run
`budget` evaluations from the paper's gains, in the same box, on the same training paths, once per
tuner seed. Every run's training front is judged after every `judge_every` trials on held-out
paths drawn from `heldout_seed`. The dense reference front: the feasible front of `dense_n` Sobol
trials judged on the held-out paths directly. Reference point: (the dense front's largest error +
10 % of its error range, peak ratio 1), so a front's hypervolume counts only what stays inside the
limits of eq. (3) on paths it never saw. Writes DIR/results.json, curves.csv,
summary_evals.csv, summary_seconds.csv, fronts.png and the config; `--from-curves` redoes
the summaries, chart and figures from DIR/curves.csv.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(Path(__file__).parent / "configs" / "compare_fronts.toml"))
    ap.add_argument("--out", default="out/compare_fronts")
    ap.add_argument("--from-curves", action="store_true", help="re-read DIR/curves.csv: summaries, chart, figures")
    args = ap.parse_args(argv)
    cfg = tomllib.loads(Path(args.config).read_text())
    if args.from_curves:
        return resummarize(cfg, Path(args.out))
    import jax
    import jax.numpy as jnp
    import numpy as np
    import pandas as pd
    from fdc_jax.common.files import write_json
    from fdc_jax.sim.trajectories import random_singular
    from fdc_jax.studies import compare_fronts as cf
    from fdc_jax.studies.hypervolume import REF_MARGIN, hypervolume
    from fdc_jax.studies.results import start_run
    out = start_run(args.config, args.out, os.environ.get("FDC_JAX_CACHE_DIR"))  # float64, the compile cache
    t_start = time.perf_counter()
    bench = cf.make_bench(cfg["duration"], cfg["dt"], cfg["batch"])
    paths = lambda seed, n: jax.tree_util.tree_map(jnp.asarray, random_singular(seed, n, duration=cfg["duration"]))
    train, held = paths(cfg["train_seed"], cfg["n_train"]), paths(cfg["heldout_seed"], cfg["n_heldout"])
    t = time.perf_counter()  # compile both programs before any clock runs
    bench.objectives(cf.sobol_with_paper(bench, 2, 0), train)
    w = jnp.asarray(cfg["weights"], float)
    jax.block_until_ready(bench._grad(bench.theta(np.full((len(w), 4), 0.5)), w, jnp.zeros(2), jnp.ones(2), train))
    compile_s = time.perf_counter() - t

    runs = {}
    for seed in cfg["seeds"]:
        for name in cfg["contestants"]:
            if name == "sweep+gradient":
                tr = cf.run_sweep_refine(bench, train, cfg["budget"], seed, cfg["n_sweep"], cfg["weights"],
                                         cfg["steps"], cfg["learning_rate"])
            elif name.startswith("optuna_"):
                tr = cf.run_optuna(bench, train, cfg["budget"], seed, name.removeprefix("optuna_"))
            else:
                tr = cf.run_pymoo(bench, train, cfg["budget"], seed)
            runs[name, seed] = tr
            print(f"{name} seed {seed}: {len(tr.u)} trials, {tr.evals[-1]:.0f} evals, {tr.seconds[-1]:.1f} s",
                  flush=True)

    judge = cf.Judge(bench, held)
    t = time.perf_counter()
    from scipy.stats import qmc
    dense = judge(qmc.Sobol(4, scramble=True, seed=cfg["dense_seed"]).random(cfg["dense_n"]))
    dense_s = time.perf_counter() - t
    Z = cf.feasible_front(dense)
    judge.reference = Z
    ideal = Z.min(axis=0)
    ref = np.array([Z[:, 0].max() + REF_MARGIN * np.ptp(Z[:, 0]), 1.0])
    hv_dense = hypervolume(Z, ref)
    scale = ref - ideal
    rows = []
    for (name, seed), tr in runs.items():
        for k, r in enumerate(cf.judged_curve(tr, judge, cfg["judge_every"], ref, scale)):
            rows.append({"contestant": name, "seed": seed, "checkpoint": k, **r, "hv_ratio": r["hypervolume"] / hv_dense})
    (curves := pd.DataFrame(rows)).to_csv(out / "curves.csv", index=False)

    figs = summarize(cfg, curves, out)

    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    result = {"config": cfg, "commit": commit, "device": jax.devices()[0].device_kind, "cpu_count": os.cpu_count(),
              "sizes": {"train_paths": cfg["n_train"], "heldout_paths": cfg["n_heldout"], "path_s": cfg["duration"],
                        "samples_per_path": int(train.t.shape[1]), "evaluations_per_run": cfg["budget"]},
              "reference_point": ref.tolist(), "reference_rule": "(dense front's largest error + 10 % of its error "
              "range, peak ratio 1 = the limit of eq. (3)); objectives divided by ref - ideal for IGD+",
              "dense": {"trials": cfg["dense_n"], "front_size": len(Z), "feasible_trials": int(np.sum(dense[:, 1] <= 1)),
                        "hypervolume": hv_dense, "seconds": dense_s, "front": Z.tolist()},
              "compile_s": compile_s, "total_s": time.perf_counter() - t_start, **figs}
    write_json(out / "results.json", cf.finite_or_none(result))
    print(json.dumps(figs, indent=1, default=str))
    return 0


def resummarize(cfg, out: Path) -> int:
    """The summaries, chart and figures of results.json again, from DIR/curves.csv (no rollout)."""
    import pandas as pd
    from fdc_jax.common.files import write_json
    from fdc_jax.studies import compare_fronts as cf
    result = json.loads((out / "results.json").read_text())
    figs = summarize(cfg, pd.read_csv(out / "curves.csv"), out)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    write_json(out / "results.json", cf.finite_or_none({**result, **figs, "summarized_at_commit": commit}))
    print(json.dumps(figs, indent=1, default=str))
    return 0


def summarize(cfg, curves, out) -> dict:
    """summary_evals.csv, summary_seconds.csv (every run read on one grid of each), fronts.png, and
    the figures: each contestant's last checkpoint (mean, 95 %) and the target's time ratios."""
    import numpy as np
    from matplotlib.figure import Figure
    from fdc_jax.common.figures import save_figure
    from fdc_jax.studies import compare_fronts as cf
    from fdc_jax.studies.compare_fronts import on_grid
    grids = {"evals": np.arange(cfg["judge_every"], cfg["budget"] + 1, cfg["judge_every"]),
             "seconds": np.linspace(0, curves["seconds"].max(), 25)[1:]}
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (key, grid) in zip(axes, grids.items()):
        (s := on_grid(curves, key, grid)).to_csv(out / f"summary_{key}.csv", index=False)
        for name, g in s.groupby("contestant", sort=False):
            line, = ax.plot(g[key], g["hv_ratio"], marker="o", ms=3, label=name)
            ax.fill_between(g[key], g["hv_ratio_lo"], g["hv_ratio_hi"], alpha=0.2, color=line.get_color())
        ax.axhline(0.99, color="k", ls=":", lw=1)
        ax.set_xlabel({"evals": "evaluations charged", "seconds": "wall seconds"}[key])
    axes[0].set_ylabel("held-out hypervolume / dense front's (mean, 95 %)")
    axes[0].legend(fontsize=8)
    save_figure(fig, out / "fronts.png")
    return {"final": cf.final_figures(curves), "target": cf.time_ratios(
        curves, 0.99, "sweep+gradient", [c for c in cfg["contestants"] if "nsga2" in c])}


if __name__ == "__main__":
    sys.exit(main())
