"""What a batched gradient step of the front search costs in evaluations, on this machine.

    python benchmarks/bench_front_step.py [--batch 16] [--wide 256] [--paths 4] [--repeats 3]

The problem of studies/compare_fronts.py (`fdc_jax.studies.compare_fronts.make_bench`: JD+CFS on the
Indy7, float64, `--paths` random crossings of 1 s, seed 35): one evaluation call of `--batch` gain sets, one call of
`--wide` gain sets (is the batch free here?), and one `front_refine.gradient_step` over `--batch`
front points (a vmapped forward-mode gradient through the smooth rollout). Medians of `--repeats`
after a warm call; the step's cost in evaluations is its time over one evaluation call's, times
`--batch`, as `front_refine` charges it.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.common.benchmarking import machine
from fdc_jax.sim.trajectories import random_singular
from fdc_jax.studies import compare_fronts as cf
from fdc_jax.studies.front_refine import gradient_step


def median_s(fn, repeats: int) -> float:
    fn()  # compile and warm
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--wide", type=int, default=256)
    ap.add_argument("--paths", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    print(machine(), flush=True)
    trajs = jax.tree_util.tree_map(jnp.asarray, random_singular(35, a.paths, duration=1.0))
    u = np.random.default_rng(0).uniform(size=(a.wide, 4))
    narrow, wide = cf.make_bench(1.0, 0.0005, a.batch), cf.make_bench(1.0, 0.0005, a.wide)
    F = narrow.objectives(u[:a.batch], trajs)
    t_eval = median_s(lambda: narrow.objectives(u[:a.batch], trajs), a.repeats)
    t_wide = median_s(lambda: wide.objectives(u, trajs), a.repeats)
    t_grad = median_s(lambda: gradient_step(narrow, u[:a.batch], np.nan_to_num(F, nan=10.0), 0.05, 10.0, trajs),
                      a.repeats)
    print(f"evaluation call, {a.batch} gain sets: {t_eval:.3f} s; {a.wide} gain sets: {t_wide:.3f} s "
          f"({t_wide / t_eval:.2f}x the time for {a.wide / a.batch:.0f}x the sets)")
    print(f"gradient step, {a.batch} front points: {t_grad:.3f} s = {t_grad / t_eval:.2f} evaluation calls "
          f"= {t_grad / t_eval * a.batch:.0f} evaluations charged")


if __name__ == "__main__":
    main()
