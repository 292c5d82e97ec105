"""What one rolled-out FDC step costs on the device: kernels launched per step and bytes moved per step.

    python benchmarks/gpu/step_anatomy.py --dtype float32 [--variant nominal nric] [--batch 131072] [--unroll 1 8]

Compiles the program of throughput.py (circle from home, JD+CFS, chain backend, vmapped over f_cut,
decimation 128) and reads XLA's optimised module: the instructions that launch work inside the
innermost while loop's body (fusions, custom calls, copies), divided by the steps that body runs,
and XLA's cost analysis (bytes accessed, FLOPs) of a one-step rollout, as the cost of a step. With the device's memory bandwidth
(`--bandwidth`, bytes/s) this gives the step's time floor from its memory traffic alone, to set
beside the measured time of throughput.py.
"""
import argparse
import re

import jax
import jax.numpy as jnp

from fdc_jax.common.benchmarking import machine
from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.sim.benchmark_problem import batch_gains, circle, problem_models
from fdc_jax.sim.rollout import simulate

LAUNCHES = re.compile(r"=\s*\S+\s+(fusion|custom-call|copy|cublas\S*|convolution|dot|reduce|scatter|gather)\(")

ap = argparse.ArgumentParser()
ap.add_argument("--dtype", required=True)
ap.add_argument("--variant", nargs="+", default=["nominal", "nric"])
ap.add_argument("--batch", type=int, default=131072)
ap.add_argument("--steps", type=int, default=256)
ap.add_argument("--unroll", type=int, nargs="+", default=[1])
ap.add_argument("--bandwidth", type=float, default=4.8e12, help="device memory bandwidth [bytes/s]")
a = ap.parse_args()
jax.config.update("jax_enable_x64", a.dtype == "float64")  # a float32 run keeps x64 off
print(machine(), flush=True)
dt_ = jnp.dtype(a.dtype)
nom, real, lim = problem_models(dt_)
traj = circle(nom, a.steps)
gb = batch_gains(paper(), a.batch, dt_)


def bodies(text: str) -> dict[str, list[str]]:
    """The computations of an HLO module's text, name -> instruction lines."""
    comps, name = {}, None
    for line in text.splitlines():
        m = re.match(r"^(?:ENTRY\s+)?%([\w.\-]+)\s", line)
        if m:
            name = m.group(1)
            comps[name] = []
        elif name is not None and line.startswith(" ") and line.strip():
            comps[name].append(line)
    return comps


print(f"{'variant':8s} {'dtype':8s} {'batch':>7s} {'unroll':>6s} {'launches/step':>13s} {'MB/step':>8s} "
      f"{'kFLOP/step/rollout':>18s} {'floor_ms/step':>13s}", flush=True)
for var in a.variant:
    cfg = mode("JD+CFS", nric=(var == "nric"), backend="chain")
    for u in a.unroll:
        f = jax.jit(jax.vmap(lambda g, cfg=cfg, u=u: simulate(nom, g, traj, cfg, lim, real=real, decimation=128,
                                                              unroll=u)[0]))
        c = f.lower(gb).compile()
        comps = bodies(c.as_text())
        # the innermost loop body: a while loop's body that holds no while loop of its own
        whiles = [m.group(1) for lines in comps.values() for ln in lines
                  for m in [re.search(r" while\(.*body=%?([\w.\-]+)", ln)] if m]
        loops = [n for n in whiles if not any(" while(" in ln for ln in comps.get(n, []))]
        body = max(loops, key=lambda n: len(comps[n])) if loops else None
        launches = sum(bool(LAUNCHES.search(ln)) for ln in comps.get(body, []))
        # XLA's cost analysis of the loop body alone (it does not multiply loops by their trip count)
        body_fn = jax.jit(jax.vmap(lambda g, cfg=cfg: simulate(nom, g, traj._replace(**{
            k: v[:1] for k, v in traj._asdict().items() if k != "q0"}), cfg, lim, real=real)[0]))
        cost = body_fn.lower(gb).compile().cost_analysis()
        cost = cost[0] if isinstance(cost, list) else cost
        mb = float(cost.get("bytes accessed", float("nan"))) / 1e6
        kflop = float(cost.get("flops", float("nan"))) / a.batch / 1e3
        floor_ms = mb * 1e6 / a.bandwidth * 1e3
        print(f"{var:8s} {a.dtype:8s} {a.batch:7d} {u:6d} {launches / u:13.1f} {mb:8.1f} {kflop:18.2f} {floor_ms:13.3f}"
              f"   (body {body}: {launches} launching instructions for {u} steps)", flush=True)
