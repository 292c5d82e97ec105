"""Gradient of a checkpointed rollout on one GPU: time against the forward pass, memory.

    python benchmarks/gpu/grad.py --dtype float32 [--batch 1024] [--steps 20000] [--backend chain] [--repeats 3]

The loss is `fdc_jax.sim.benchmark_problem.scaled_gains_loss`, as in benchmarks/bench_rollout.py.
"""
import argparse
import time

import jax
import jax.numpy as jnp

from fdc_jax.common.benchmarking import compile_iter, gpu_lock, machine, median_time, seconds_left
from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.sim.benchmark_problem import batch_gains, circle, problem_models, scaled_gains_loss

ap = argparse.ArgumentParser()
ap.add_argument("--dtype", required=True)
ap.add_argument("--batch", type=int, default=1024)
ap.add_argument("--steps", type=int, default=20000)
ap.add_argument("--backend", default="chain")
ap.add_argument("--repeats", type=int, default=3)
a = ap.parse_args()
jax.config.update("jax_enable_x64", a.dtype == "float64")  # a float32 run keeps x64 off
print(machine(), flush=True)
dt_ = jnp.dtype(a.dtype)
nom, _, lim = problem_models(dt_)
traj = circle(nom, a.steps)
cfg = mode("JD+CFS", saturation="smooth", backend=a.backend)
loss = scaled_gains_loss(nom, batch_gains(paper(), a.batch, dt_), traj, cfg, lim, decimation=100)
theta = jnp.zeros(4, dt_)
t0 = time.perf_counter()
comp, secs = {}, {}
for k, c, s in compile_iter({"fwd": lambda: jax.jit(loss).lower(theta),
                             "grad": lambda: jax.jit(jax.value_and_grad(loss)).lower(theta)}, workers=2):
    comp[k], secs[k] = c, s
if comp["fwd"] is None or comp["grad"] is None:
    raise SystemExit("not compiled")
print(f"compile (parallel) fwd {secs['fwd']:.1f} s grad {secs['grad']:.1f} s", flush=True)
dev = jax.local_devices()[0]


def peak():
    try:
        s = dev.memory_stats()
        return s.get("peak_bytes_in_use", float("nan")) / 2 ** 30, s.get("bytes_limit", float("nan")) / 2 ** 30
    except Exception:
        return float("nan"), float("nan")


with gpu_lock(f"grad {a.dtype} {a.backend}"):
    p0 = peak()
    t1 = time.perf_counter()
    v = jax.block_until_ready(comp["fwd"](theta))
    wf = time.perf_counter() - t1
    pf = peak()
    n = a.repeats if seconds_left() > 10 * wf else 1
    tf, tfs = median_time(lambda: jax.block_until_ready(comp["fwd"](theta)), n)
    t1 = time.perf_counter()
    vg, gr = jax.block_until_ready(comp["grad"](theta))
    wg = time.perf_counter() - t1
    pg = peak()
    n = a.repeats if seconds_left() > 6 * wg else 1
    tg, tgs = median_time(lambda: jax.block_until_ready(comp["grad"](theta)), n)
ma = comp["grad"].memory_analysis()
xla = (ma.temp_size_in_bytes + ma.argument_size_in_bytes + ma.output_size_in_bytes) / 2 ** 30 if ma else float("nan")
maf = comp["fwd"].memory_analysis()
xlaf = (maf.temp_size_in_bytes + maf.argument_size_in_bytes + maf.output_size_in_bytes) / 2 ** 30 if maf else float("nan")
print(f"loss {float(v):.6g} (value_and_grad: {float(vg):.6g}), grad {[float(x) for x in gr]}")
print(f"gradient {a.dtype} backend={a.backend} batch={a.batch} steps={a.steps} (checkpoint every 100): "
      f"forward {tf:.3f} s {[round(t, 3) for t in tfs]}, value_and_grad {tg:.3f} s {[round(t, 3) for t in tgs]} "
      f"= {tg / tf:.2f}x forward; steps/s forward {a.batch * a.steps / tf:,.0f}")
print(f"memory: device peak_bytes_in_use before {p0[0]:.3f} GiB, after forward {pf[0]:.3f} GiB, after gradient "
      f"{pg[0]:.3f} GiB (limit {pg[1]:.1f} GiB); XLA estimate fwd {xlaf:.3f} GiB, grad {xla:.3f} GiB", flush=True)
