"""Paths per second: FDC with the governor vmapped, the JAX QP peer vmapped, Pink and Drake path by path.

    python benchmarks/bench_peers.py [--batches 32,128,512] [--duration 1.0] [--pink-paths 3] [--repeats 3]

The Indy7 on random singular crossings (`random_singular`, seed 0) of `--duration` s at 0.5 x eq.
(24), nominal plant, one process on one JAX CPU device. FDC is the recommended controller for those
limits (JD+CFS, governor "clip"); the QP peers keep 0.95 x the limits. The vmapped controllers run
at each batch of `--batches` (the first batch's paths repeated to fill the larger ones); Pink and
Drake (where their extras are installed) path by path on one core: their Python IK loop plus the
jitted replay. Prints the machine line, then per controller and batch the compile time and the
median wall time, as paths/s, and the ratios at the batch that gives FDC the most paths/s.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

from fdc_jax.common.benchmarking import machine, median_time, timed_compile  # noqa: E402

import numpy as np  # noqa: E402

from fdc_jax.control.baselines.drake_ik import drake_available  # noqa: E402
from fdc_jax.control.baselines.pink_ik import pink_available  # noqa: E402
from fdc_jax.control.baselines.qp_ik import make_qp_gains  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.model.robot import load_robot  # noqa: E402
from fdc_jax.sim.qp_peers import simulate_qp, simulate_recorded  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402
from fdc_jax.sim.trajectories import random_singular  # noqa: E402
from fdc_jax.studies.recommended import recommendation  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", default="32,128,512")
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--pink-paths", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    print(machine())
    robot = load_robot()
    limits = paper_limits().scaled(0.5)
    batches = [int(b) for b in a.batches.split(",")]
    base = random_singular(0, batches[0], a.duration, robot=robot)
    T = int(base.t.shape[-1])
    rec = recommendation(limits, robot)
    qp_gains = make_qp_gains(limits, robot)
    runs = {
        "fdc+governor": jax.jit(jax.vmap(lambda tr: simulate(robot, rec.gains, tr, rec.config, limits, decimation=T)[0])),
        "qp (jax)": jax.jit(jax.vmap(lambda tr: simulate_qp(robot, qp_gains, tr, limits, decimation=T)[0])),
    }
    rates = {name: {} for name in runs}
    for b in batches:
        trajs = jax.tree_util.tree_map(lambda x: np.resize(x, (b,) + x.shape[1:]), base)  # base paths repeated
        for name, fn in runs.items():
            compiled, comp = timed_compile(fn, trajs)
            med, _ = median_time(lambda: jax.block_until_ready(compiled(trajs)), a.repeats)
            rates[name][b] = b / med
            print(f"{name:14s} batch {b:4d}  compile {comp:6.1f} s  median {med:8.3f} s  {rates[name][b]:9.2f} paths/s",
                  flush=True)
    one = lambda i: jax.tree_util.tree_map(lambda x: x[i], base)  # noqa: E731
    for peer, why in (("pink", pink_available()), ("drake", drake_available())):
        if why is not None:
            print(f"{peer:14s} skipped: {why}")
            continue
        simulate_recorded(peer, robot, qp_gains, one(0), limits, decimation=T)  # compiles the replay
        times = []
        for i in range(a.pink_paths):
            t = time.perf_counter()
            jax.block_until_ready(simulate_recorded(peer, robot, qp_gains, one(i), limits, decimation=T)[0])
            times.append(time.perf_counter() - t)
        med = statistics.median(times)
        rates[peer] = {1: 1.0 / med}
        print(f"{peer:14s} paths {a.pink_paths:4d}  median {med:8.3f} s/path  {1.0 / med:9.2f} paths/s "
              f"({T} steps)", flush=True)
    best = max(rates["fdc+governor"], key=rates["fdc+governor"].get)
    fdc = rates["fdc+governor"][best]
    line = f"fdc+governor at its best batch {best}: {fdc:.2f} paths/s"
    for peer in ("pink", "drake"):
        if peer in rates:
            line += f"; {fdc / rates[peer][1]:.1f}x {peer}"
    qp_best = max(rates["qp (jax)"].values())
    print(line + f"; {fdc / qp_best:.1f}x the JAX QP at its best batch")


if __name__ == "__main__":
    main()
