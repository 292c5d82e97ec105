"""Multi-objective tuners at equal evaluations and equal wall time, judged on fresh held-out paths.

    python studies/compare_fronts.py [CONFIG.toml] [--out DIR]

The contestants of `fdc_jax.studies.compare_fronts` (our vmapped Sobol sweep with gradient
refinement of its front, Optuna NSGA-II and MOTPE with constraints_func, pymoo NSGA-II) each run
`budget` evaluations from the paper's gains, in the same box, on the same training paths, once per
tuner seed. Every run's training front is judged after every `judge_every` trials on held-out
paths drawn from `heldout_seed`. The dense reference front: the feasible front of `dense_n` Sobol
trials judged on the held-out paths directly. Reference point: (the dense front's largest error +
10 % of its error range, peak ratio 1), so a front's hypervolume counts only what stays inside the
limits of eq. (3) on paths it never saw. Writes DIR/results.json, curves.csv, summary.csv,
fronts.png and the config.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(Path(__file__).parent / "configs" / "compare_fronts.toml"))
    ap.add_argument("--out", default="out/compare_fronts")
    args = ap.parse_args(argv)
    cfg = tomllib.loads(Path(args.config).read_text())
    import jax
    import jax.numpy as jnp
    import numpy as np
    import pandas as pd
    from fdc_jax.common.files import write_json
    from fdc_jax.sim.trajectories import random_singular
    from fdc_jax.studies import compare_fronts as cf
    from fdc_jax.studies.hypervolume import REF_MARGIN, hypervolume
    jax.config.update("jax_enable_x64", True)
    if os.environ.get("FDC_JAX_CACHE_DIR"):  # compiled programs reused across runs, as the fdc-jax command does
        jax.config.update("jax_compilation_cache_dir", os.environ["FDC_JAX_CACHE_DIR"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy(args.config, out / "config.toml")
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

    summary, final = [], {}
    for (name, k), g in curves.groupby(["contestant", "checkpoint"], sort=False):
        m, lo, hi = cf.interval(g["hv_ratio"])
        summary.append({"contestant": name, "checkpoint": k, "evals": g["evals"].mean(), "seconds": g["seconds"].mean(),
                        "hv_ratio": m, "hv_ratio_lo": lo, "hv_ratio_hi": hi, "igd_plus": g["igd_plus"].mean()})
    (summary := pd.DataFrame(summary)).to_csv(out / "summary.csv", index=False)
    for name, g in curves.groupby("contestant", sort=False):
        last = g.sort_values("checkpoint").groupby("seed").tail(1)
        final[name] = {k: dict(zip(("mean", "lo95", "hi95"), cf.interval(last[k]))) for k in
                       ("hv_ratio", "igd_plus", "evals", "seconds")}

    # the target: ours at >= 99 % of the dense hypervolume, against the time NSGA-II needs for the same
    target = []
    for seed in cfg["seeds"]:
        ours = [r for r in rows if r["contestant"] == "sweep+gradient" and r["seed"] == seed]
        t99 = cf.time_to(ours, 0.99 * hv_dense)
        level = next((r["hypervolume"] for r in ours if r["hypervolume"] >= 0.99 * hv_dense), max(r["hypervolume"] for r in ours))
        t_ours = cf.time_to(ours, level)
        entry = {"seed": seed, "ours_reaches_99pct": bool(np.isfinite(t99)), "ours_level_ratio": level / hv_dense,
                 "ours_seconds": t_ours}
        for nsga in ("optuna_nsga2", "pymoo_nsga2"):
            theirs = [r for r in rows if r["contestant"] == nsga and r["seed"] == seed]
            if theirs:
                entry[f"{nsga}_seconds"] = cf.time_to(theirs, level)
                entry[f"{nsga}_budget_seconds"] = theirs[-1]["seconds"]
        target.append(entry)

    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    result = {"config": cfg, "commit": commit, "device": jax.devices()[0].device_kind, "cpu_count": os.cpu_count(),
              "sizes": {"train_paths": cfg["n_train"], "heldout_paths": cfg["n_heldout"], "path_s": cfg["duration"],
                        "samples_per_path": int(train.t.shape[1]), "evaluations_per_run": cfg["budget"]},
              "reference_point": ref.tolist(), "reference_rule": "(dense front's largest error + 10 % of its error "
              "range, peak ratio 1 = the limit of eq. (3)); objectives divided by ref - ideal for IGD+",
              "dense": {"trials": cfg["dense_n"], "front_size": len(Z), "feasible_trials": int(np.sum(dense[:, 1] <= 1)),
                        "hypervolume": hv_dense, "seconds": dense_s, "front": Z.tolist()},
              "compile_s": compile_s, "total_s": time.perf_counter() - t_start, "final": final, "target": target}
    finite = lambda o: ({k: finite(v) for k, v in o.items()} if isinstance(o, dict) else [finite(v) for v in o]
                        if isinstance(o, (list, tuple)) else None if isinstance(o, float) and not np.isfinite(o) else o)
    write_json(out / "results.json", finite(result))
    chart(summary, out / "fronts.png")
    print(json.dumps({"final": final, "target": target}, indent=1, default=str))
    return 0


def chart(summary, path) -> None:
    """Hypervolume / dense against evaluations and seconds, mean and 95 % interval per contestant."""
    from matplotlib.figure import Figure
    from fdc_jax.common.figures import save_figure
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    for name, g in summary.groupby("contestant", sort=False):
        for ax, x in zip(axes, ("evals", "seconds")):
            line, = ax.plot(g[x], g["hv_ratio"], marker="o", ms=3, label=name)
            ax.fill_between(g[x], g["hv_ratio_lo"], g["hv_ratio_hi"], alpha=0.2, color=line.get_color())
    for ax, x in zip(axes, ("evaluations charged", "wall seconds (mean over seeds)")):
        ax.axhline(0.99, color="k", ls=":", lw=1)
        ax.set_xlabel(x)
    axes[0].set_ylabel("held-out hypervolume / dense front's")
    axes[0].legend(fontsize=8)
    save_figure(fig, path)


if __name__ == "__main__":
    sys.exit(main())
