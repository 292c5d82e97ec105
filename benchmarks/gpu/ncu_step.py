"""The rolled-out FDC step under the card's profiler: every kernel of a few steps, timed and its DRAM
traffic counted by Nsight Compute.

    ncu --profile-from-start off --clock-control none --csv \
        --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum \
        python3 benchmarks/gpu/ncu_step.py --dtype float32 --batch 262144 --steps 4 > ncu.csv
    python3 benchmarks/gpu/ncu_step.py --summarize ncu.csv --steps 4

The program is step_anatomy.py's (circle from home, JD+CFS, chain backend, vmapped over f_cut,
decimation 128): compiled and run once outside the profiled range, then run once over `--steps`
steps between cuProfilerStart and cuProfilerStop, so that only that run's kernels are profiled.
`--summarize` reads ncu's CSV: kernels, time and DRAM bytes per step, and the kernels that take most.
"""
import argparse
import ctypes
import csv
import io
import sys
from collections import defaultdict

ap = argparse.ArgumentParser()
ap.add_argument("--dtype", default="float32")
ap.add_argument("--variant", default="nominal", choices=["nominal", "nric"])
ap.add_argument("--batch", type=int, default=262144)
ap.add_argument("--steps", type=int, default=4)
ap.add_argument("--summarize", help="ncu's --csv output to summarise")
a = ap.parse_args()


def summarize(path: str, steps: int) -> None:
    text = open(path).read()
    text = text[text.index('"ID"'):]  # ncu's own lines come first
    per = defaultdict(dict)
    for r in csv.DictReader(io.StringIO(text)):
        value = float(r["Metric Value"].replace(",", ""))
        unit = r["Metric Unit"]
        scale = {"nsecond": 1e-9, "usecond": 1e-6, "msecond": 1e-3, "second": 1.0, "byte": 1.0, "Kbyte": 1e3,
                 "Mbyte": 1e6, "Gbyte": 1e9, "KB": 1e3, "MB": 1e6, "GB": 1e9}.get(unit, 1.0)
        per[r["ID"]]["name"] = r["Kernel Name"]
        per[r["ID"]][r["Metric Name"]] = value * scale
    k = list(per.values())
    time_s = sum(x.get("gpu__time_duration.sum", 0.0) for x in k)
    bytes_ = sum(x.get("dram__bytes_read.sum", 0.0) + x.get("dram__bytes_write.sum", 0.0) for x in k)
    print(f"{len(k)} kernels over {steps} steps: {len(k) / steps:.1f} kernels a step, "
          f"{time_s / steps * 1e3:.3f} ms of kernel time a step, {bytes_ / steps / 1e6:.1f} MB of DRAM traffic a step "
          f"({bytes_ / max(time_s, 1e-30) / 1e12:.2f} TB/s while kernels run)")
    by = defaultdict(lambda: [0, 0.0, 0.0])
    for x in k:
        s = by[x["name"][:60]]
        s[0] += 1
        s[1] += x.get("gpu__time_duration.sum", 0.0)
        s[2] += x.get("dram__bytes_read.sum", 0.0) + x.get("dram__bytes_write.sum", 0.0)
    print(f"{'kernel':60s} {'count':>5s} {'ms/step':>8s} {'MB/step':>8s} {'TB/s':>6s}")
    for name, (n, t, b) in sorted(by.items(), key=lambda kv: -kv[1][1])[:15]:
        print(f"{name:60s} {n:5d} {t / steps * 1e3:8.3f} {b / steps / 1e6:8.1f} {b / max(t, 1e-30) / 1e12:6.2f}")


if a.summarize:
    summarize(a.summarize, a.steps)
    sys.exit(0)

import jax  # noqa: E402  (after the summary mode, which needs no device)
import jax.numpy as jnp  # noqa: E402

from fdc_jax.common.benchmarking import machine  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.sim.benchmark_problem import batch_gains, circle, problem_models  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402

jax.config.update("jax_enable_x64", a.dtype == "float64")
print(machine(), file=sys.stderr, flush=True)
dt_ = jnp.dtype(a.dtype)
nom, real, lim = problem_models(dt_)
traj = circle(nom, a.steps)
gb = batch_gains(paper(), a.batch, dt_)
cfg = mode("JD+CFS", nric=(a.variant == "nric"), backend="chain")
f = jax.jit(jax.vmap(lambda g: simulate(nom, g, traj, cfg, lim, real=real, decimation=128)[0]))
jax.block_until_ready(f(gb))  # compile and a warm run, not profiled
cuda = ctypes.CDLL("libcuda.so.1")
cuda.cuProfilerStart()
jax.block_until_ready(f(gb))
cuda.cuProfilerStop()
print(f"profiled one run of {a.steps} steps at batch {a.batch}, {a.variant}, {a.dtype}", file=sys.stderr)
