"""A sweep's rows on a stack of paths: each row reading its targets from the stack step by step
(`rollout`'s `path` index, what `fdc-jax sweep` runs) against each row gathering a copy of its path
first, in one process, rounds interleaved; the two give the same metrics.

    python benchmarks/bench_path_index.py [--rows 256] [--paths 4] [--duration 0.5] [--rounds 3]
"""

from __future__ import annotations

import argparse
import functools

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)
from fdc_jax.common.benchmarking import machine, median_time  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.model.robot import load_robot  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402
from fdc_jax.sim.trajectories import random_singular  # noqa: E402


@functools.partial(jax.jit, static_argnames=("indexed",))
def rows(robot, gains, f_cut, which, trajs, limits, indexed):
    def one(f, i):
        g = gains.replace(f_cut=f)
        if indexed:
            return simulate(robot, g, trajs, mode("JD+CFS"), limits, decimation=trajs.t.shape[1], path=i)[0]
        tr = jax.tree_util.tree_map(lambda x: x[i], trajs)
        return simulate(robot, g, tr, mode("JD+CFS"), limits, decimation=tr.t.shape[0])[0]
    return jax.vmap(one)(f_cut, which)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=256)
    ap.add_argument("--paths", type=int, default=4)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    print(machine())
    robot, gains, limits = load_robot(), paper(), paper_limits()
    trajs = jax.tree_util.tree_map(jnp.asarray, random_singular(0, a.paths, duration=a.duration))
    f_cut = jnp.geomspace(30.0, 3000.0, a.rows)
    which = jnp.arange(a.rows, dtype=jnp.int32) % a.paths
    steps = a.rows * int(trajs.t.shape[1])
    out = {k: jax.block_until_ready(rows(robot, gains, f_cut, which, trajs, limits, k)) for k in (False, True)}  # compile
    def rel(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        with np.errstate(invalid="ignore"):
            d = np.abs(x - y) / np.maximum(1.0, np.abs(y))
        return float(np.max(np.where(np.isnan(x) & np.isnan(y), 0.0, d), initial=0.0))  # NaN: no divergence time
    diff = max(rel(x, y) for x, y in zip(jax.tree_util.tree_leaves(out[True]), jax.tree_util.tree_leaves(out[False])))
    times = {False: [], True: []}
    for _ in range(a.rounds):
        for k in (False, True):
            times[k].append(median_time(lambda: jax.block_until_ready(rows(robot, gains, f_cut, which, trajs, limits, k)), 1)[0])
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"{a.rows} rows x {a.paths} paths x {int(trajs.t.shape[1])} steps, float64, one device; "
          f"metrics differ by at most {diff:.1e} relative")
    for k, name in ((False, "gathered copy per row"), (True, "indexed stack (sweep)")):
        print(f"{name:24s} median {med[k]:.3f} s  {steps / med[k]:,.0f} steps/s  rounds {np.round(times[k], 3)}")
    print(f"indexed / gathered speed: {med[False] / med[True]:.2f}x")


if __name__ == "__main__":
    main()
