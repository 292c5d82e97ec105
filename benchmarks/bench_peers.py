"""Paths per second: FDC with the governor vmapped, the JAX QP peer vmapped, and Pink path by path.

    python benchmarks/bench_peers.py [--batch 32] [--duration 1.0] [--pink-paths 3] [--repeats 3]

The Indy7 on `--batch` random singular crossings (`random_singular`, seed 0) of `--duration` s at
0.5 x eq. (24), nominal plant. FDC is the recommended controller for those limits (JD+CFS,
governor "clip"); the QP peers keep 0.95 x the limits. Prints the machine line, then per
controller the compile time and the median wall time of the batch (or, for Pink, of one path:
its Python IK loop plus the jitted replay), as paths/s, and the ratio FDC / Pink.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

from fdc_jax.common.benchmarking import machine, median_time, timed_compile  # noqa: E402

from fdc_jax.control.baselines.qp_ik import make_qp_gains  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.model.robot import load_robot  # noqa: E402
from fdc_jax.sim.qp_peers import simulate_pink, simulate_qp  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402
from fdc_jax.sim.trajectories import random_singular  # noqa: E402
from fdc_jax.studies.recommended import recommendation  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--pink-paths", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    print(machine())
    robot = load_robot()
    limits = paper_limits().scaled(0.5)
    trajs = random_singular(0, a.batch, a.duration, robot=robot)
    T = int(trajs.t.shape[-1])
    rec = recommendation(limits, robot)
    qp_gains = make_qp_gains(limits, robot)
    rates = {}
    runs = {
        "fdc+governor": (jax.jit(jax.vmap(lambda tr: simulate(robot, rec.gains, tr, rec.config, limits, decimation=T)[0])),),
        "qp (jax)": (jax.jit(jax.vmap(lambda tr: simulate_qp(robot, qp_gains, tr, limits, decimation=T)[0])),),
    }
    for name, (fn,) in runs.items():
        compiled, comp = timed_compile(fn, trajs)
        med, _ = median_time(lambda: jax.block_until_ready(compiled(trajs)), a.repeats)
        rates[name] = a.batch / med
        print(f"{name:14s} batch {a.batch:4d}  compile {comp:6.1f} s  median {med:8.3f} s  {rates[name]:9.2f} paths/s")
    one = lambda i: jax.tree_util.tree_map(lambda x: x[i], trajs)  # noqa: E731
    simulate_pink(robot, qp_gains, one(0), limits, decimation=T)  # compiles the replay
    times = []
    for i in range(a.pink_paths):
        t = time.perf_counter()
        jax.block_until_ready(simulate_pink(robot, qp_gains, one(i), limits, decimation=T)[0])
        times.append(time.perf_counter() - t)
    med = statistics.median(times)
    rates["pink"] = 1.0 / med
    print(f"{'pink':14s} paths {a.pink_paths:4d}  median {med:8.3f} s/path  {rates['pink']:9.2f} paths/s "
          f"({T} steps)")
    print(f"ratio fdc+governor / pink: {rates['fdc+governor'] / rates['pink']:.1f}x; "
          f"qp (jax) / pink: {rates['qp (jax)'] / rates['pink']:.1f}x")


if __name__ == "__main__":
    main()
