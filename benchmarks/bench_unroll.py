"""Steps/s of the vmapped FDC rollout against the scan's `unroll` (fdc_jax.sim.rollout.rollout).

    python benchmarks/bench_unroll.py [--batch 64] [--duration 1.0] [--unroll 1 2 4 8] [--repeats 5] [--dtype float64]

One program per unroll (JD+CFS, the paper's gains with f_cut spread over the batch, random
singularity crossings); prints compile seconds and the median steps/s (batch x samples / wall
time), the unroll values interleaved in every repeat so a shared machine's load falls on all alike,
and whether the metrics equal unroll 1's (max relative difference).
"""

from __future__ import annotations

import argparse
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--unroll", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--dtype", choices=["float64", "float32"], default="float64")
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    from fdc_jax.control.config import mode
    from fdc_jax.control.gains import paper
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.model.robot import load_robot
    from fdc_jax.sim.rollout import simulate
    from fdc_jax.sim.trajectories import random_singular
    dt = jnp.dtype(args.dtype)
    cast = lambda t: jax.tree_util.tree_map(lambda x: jnp.asarray(x, dt) if jnp.issubdtype(x.dtype, jnp.floating)
                                            else jnp.asarray(x), t)
    robot, gains, limits = cast(load_robot()), cast(paper()), cast(paper_limits())
    trajs = cast(random_singular(0, 8, duration=args.duration))
    T = int(trajs.t.shape[1])
    f_cut = jnp.asarray(np.geomspace(30, 3000, args.batch), dt)
    idx = jnp.arange(args.batch) % 8

    @functools.partial(jax.jit, static_argnames="unroll")
    def run(f_cut, idx, unroll):
        one = lambda f, i: simulate(robot, gains.replace(f_cut=f), jax.tree_util.tree_map(lambda x: x[i], trajs),
                                    mode("JD+CFS"), limits, decimation=T, unroll=unroll)[0]
        return jax.vmap(one)(f_cut, idx)

    compiled, out, times = {}, {}, {u: [] for u in args.unroll}
    for u in args.unroll:
        t = time.perf_counter()
        compiled[u] = run.lower(f_cut, idx, unroll=u).compile()
        out[u] = jax.block_until_ready(compiled[u](f_cut, idx))
        print(f"unroll {u}: compiled in {time.perf_counter() - t:.1f} s", flush=True)
    for _ in range(args.repeats):
        for u in args.unroll:
            t = time.perf_counter()
            jax.block_until_ready(compiled[u](f_cut, idx))
            times[u].append(time.perf_counter() - t)
    base = out[args.unroll[0]]
    print(f"{jax.devices()[0].device_kind}, {args.dtype}, batch {args.batch} x {T} steps, {args.repeats} repeats")
    for u in args.unroll:
        diff = max(float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)) / (np.abs(np.asarray(b, float)) + 1e-300)))
                   for a, b in zip(jax.tree_util.tree_leaves(out[u]), jax.tree_util.tree_leaves(base)))
        med = float(np.median(times[u]))
        print(f"unroll {u:3d}: {args.batch * T / med:12.0f} steps/s  (median {med:.3f} s, "
              f"min {min(times[u]):.3f} s)  max rel diff to unroll {args.unroll[0]}: {diff:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
