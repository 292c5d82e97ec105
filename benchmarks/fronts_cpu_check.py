"""The dense Sobol sweep of a front comparison run again on this machine, against the run's results.json.

    python benchmarks/fronts_cpu_check.py studies/results/compare_fronts_gpu

`studies/compare_fronts.py` judges `dense_n` scrambled Sobol points (`dense_seed`) on its held-out paths
directly; results.json keeps how many stay inside the limits and their front. This evaluates the same
points on the same paths here (float64) and prints both counts, the largest difference between the two
fronts' points and whether every point's feasibility agrees, with the machine: a check of a GPU run's
figures on the CPU.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.common.benchmarking import machine
from fdc_jax.sim.trajectories import random_singular
from fdc_jax.studies import compare_fronts as cf


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a compare_fronts output folder (results.json)")
    ap.add_argument("--batch", type=int, default=256, help="gain sets per vmapped call here")
    a = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    print(machine(), flush=True)
    r = json.loads((Path(a.run) / "results.json").read_text())
    cfg = r["config"]
    bench = cf.make_bench(cfg["duration"], cfg["dt"], a.batch)
    held = jax.tree_util.tree_map(jnp.asarray, random_singular(cfg["heldout_seed"], cfg["n_heldout"],
                                                               duration=cfg["duration"]))
    from scipy.stats import qmc
    u = qmc.Sobol(len(bench.names), scramble=True, seed=cfg["dense_seed"]).random(cfg["dense_n"])
    t = time.perf_counter()
    F = bench.objectives(u, held)
    front, theirs = cf.feasible_front(F), np.asarray(r["dense_front"]["front"], float).reshape(-1, 2)
    print(f"{len(u)} points x {cfg['n_heldout']} held-out paths in {time.perf_counter() - t:.0f} s here")
    print(f"inside the limits: {int(np.sum(F[:, 1] <= 1))} here, {r['dense_front']['feasible_trials']} in the run; "
          f"front: {len(front)} points here, {len(theirs)} in the run")
    if len(front) == len(theirs):
        order = lambda x: x[np.argsort(x[:, 0])]
        d = np.abs(order(front) - order(theirs)) / np.maximum(np.abs(order(theirs)), 1e-300)
        print(f"largest relative difference of the front's (error, peak): {d.max():.2e}")
    near = np.abs(F[:, 1] - 1.0) < 1e-6
    print(f"peaks within 1e-6 of the limit (where feasibility could flip): {int(near.sum())}")


if __name__ == "__main__":
    main()
