"""The rolled-out FDC step kernel by kernel: times and counts from JAX's profiler, DRAM traffic from
Nsight Compute.

    python3 benchmarks/gpu/ncu_step.py --dtype float32 --batch 262144 --steps 256 --trace /tmp/tr
    ncu --profile-from-start off --clock-control none --cache-control none --launch-count 1200 --csv \
        --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum \
        python3 benchmarks/gpu/ncu_step.py --dtype float32 --batch 262144 --steps 256 > ncu.csv
    python3 benchmarks/gpu/ncu_step.py --summarize ncu.csv --steps 256

The program is throughput.py's (circle from home, JD+CFS, chain backend, vmapped over f_cut,
decimation 128; `--variant nominal|nric`). Steps are run in chunks of 128, so fewer than 128 run 128.
`--trace DIR`: compile, time `--repeats` runs (median, as throughput.py), then record one run with
JAX's profiler (CUPTI): every kernel and copy on the device, with its duration.
Without it: one warm run, then one run between cuProfilerStart and cuProfilerStop, for a profiler
started with `--profile-from-start off`; `ncu --launch-count K` profiles its first K kernels.
`--summarize CSV` reads ncu's `--csv` output. Both summaries find the loop body as the shortest
period (2 to 1,000 kernels) repeated at least 4 times among the first 8,000 kernels, and give one
step's kernels, time and DRAM bytes (ncu's only) as the mean over its periods (without a period
found: totals / steps), with its kernels by time and by class.
"""
import argparse
import csv
import ctypes
import glob
import io
import re
import statistics
import sys
import time
from collections import defaultdict

ap = argparse.ArgumentParser()
ap.add_argument("--dtype", default="float32")
ap.add_argument("--variant", default="nominal", choices=["nominal", "nric"])
ap.add_argument("--batch", type=int, default=262144)
ap.add_argument("--steps", type=int, default=256)
ap.add_argument("--repeats", type=int, default=3)
ap.add_argument("--trace", metavar="DIR", help="time the runs and record one with JAX's profiler into DIR")
ap.add_argument("--summarize", metavar="CSV", help="ncu's --csv output to summarise")
a = ap.parse_args()

CLASSES = (  # by XLA's kernel names, first match
    ("dot: XLA gemm fusion (Triton)", r"^gemm_fusion"), ("dot: cuBLAS", r"gemm|gemv|cublas|xmma|cutlass"),
    ("dot: wrapped_dot (loop emitter)", r"^wrapped_dot"),
    ("concatenate/slice/transpose/copy", r"^(input|loop)_(concatenate|slice|transpose)_fusion(_\d+)?$|^wrapped_|"
     r"^copy|memcpy|memset"), ("reduction fusion", r"reduce"), ("elementwise loop fusion", r"^(loop|input)_"))
EXTRA = {"sm__throughput.avg.pct_of_peak_sustained_elapsed": "SM%",  # printed per kernel where ncu measured them
         "dram__throughput.avg.pct_of_peak_sustained_elapsed": "DRAM%",
         "sm__warps_active.avg.pct_of_peak_sustained_active": "occ%", "launch__registers_per_thread": "regs",
         "launch__grid_size": "blocks", "launch__block_size": "thr/blk"}


def kind(name: str) -> str:
    return next((c for c, rx in CLASSES if re.search(rx, name.lower())), "other")


def period(names: list[str], reps: int = 4) -> tuple[int, int, int] | None:
    """(length, first index, repetitions) of the shortest period >= 2 repeated >= `reps` times."""
    for p in range(2, min(len(names) // reps, 1000) + 1):
        run = best = end = 0
        for i in range(len(names) - p):
            run = run + 1 if names[i] == names[i + p] else 0
            if run > best:
                best, end = run, i
        if best + p >= reps * p:
            return p, end - best + 1, (best + p) // p
    return None


def report(seq: list[tuple[str, float, float, dict]], steps: int, wall_step: float | None = None) -> None:
    """seq: (kernel name, seconds, DRAM bytes, other metrics) in launch order."""
    found = period([x[0] for x in seq[:8000]])
    if found:
        p, i0, reps = found
        body, per = seq[i0:i0 + p * reps], reps
        how = f"loop body: a period of {p} kernels repeated {reps} times from kernel {i0} of {len(seq)}"
    else:
        body, per = seq, steps
        how = f"no period found: all {len(seq)} kernels / {steps} steps"
    t = sum(x[1] for x in body) / per
    b = sum(x[2] for x in body) / per
    print(f"{how}\nper step: {len(body) / per:.1f} kernels, {t * 1e3:.3f} ms kernel time"
          + (f", {b / 1e6:.1f} MB DRAM ({b / t / 1e12:.2f} TB/s while kernels run)" if b else "")
          + (f"; measured {wall_step * 1e3:.3f} ms a step (wall)" if wall_step else ""))
    extra = [m for m in EXTRA if any(m in x[3] for x in body)]
    for title, key in (("kernel", lambda n: n[:48]), ("class", kind)):
        by = defaultdict(list)
        for x in body:
            by[key(x[0])].append(x)
        print(f"{title:48s} {'n/step':>6s} {'ms/step':>8s} {'%time':>6s}"
              + (f" {'MB/step':>8s} {'TB/s':>6s}" if b else "")
              + "".join(f" {EXTRA[m]:>7s}" for m in extra if title == "kernel"))
        for name, xs in sorted(by.items(), key=lambda kv: -sum(x[1] for x in kv[1]))[:20]:
            s, nb = sum(x[1] for x in xs), sum(x[2] for x in xs)
            print(f"{name:48s} {len(xs) / per:6.1f} {s / per * 1e3:8.3f} {100 * s / (t * per):6.1f}"
                  + (f" {nb / per / 1e6:8.1f} {nb / s / 1e12:6.2f}" if b else "")
                  + "".join(f" {statistics.mean(x[3].get(m, 0.0) for x in xs):7.1f}"
                            for m in extra if title == "kernel"))


def read_ncu(path: str) -> list[tuple[str, float, float, dict]]:
    text = open(path).read()
    if '"ID"' not in text:
        sys.exit(f"{path}: no kernel in ncu's output")
    text = text[text.index('"ID"'):]  # ncu's own lines come first
    per = defaultdict(dict)
    scale = {"ns": 1e-9, "nsecond": 1e-9, "us": 1e-6, "usecond": 1e-6, "ms": 1e-3, "msecond": 1e-3, "s": 1.0,
             "second": 1.0, "byte": 1.0, "Kbyte": 1e3, "Mbyte": 1e6, "Gbyte": 1e9, "KB": 1e3, "MB": 1e6, "GB": 1e9}
    for r in csv.DictReader(io.StringIO(text)):
        per[int(r["ID"])]["name"] = r["Kernel Name"]
        try:
            value = float(r["Metric Value"].replace(",", "")) * scale.get(r["Metric Unit"], 1.0)
        except ValueError:  # a text value
            continue
        per[int(r["ID"])][r["Metric Name"]] = value
    return [(x["name"], x.get("gpu__time_duration.sum", 0.0),
             x.get("dram__bytes_read.sum", 0.0) + x.get("dram__bytes_write.sum", 0.0), x)
            for _, x in sorted(per.items())]


if a.summarize:
    report(read_ncu(a.summarize), a.steps)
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
t0 = time.perf_counter()
jax.block_until_ready(f(gb))  # compile (or load from the cache) and a warm run, not profiled
head = f"{a.variant} {a.dtype} batch {a.batch}, {a.steps} steps"
print(f"{head}: compile and warm run {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
if a.trace:
    ts = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(f(gb))
        ts.append(time.perf_counter() - t0)
    med = statistics.median(ts)
    print(f"{head}: median {med:.4f} s of {[round(x, 4) for x in ts]}, {a.batch * a.steps / med:,.0f} steps/s",
          flush=True)
    with jax.profiler.trace(a.trace):
        jax.block_until_ready(f(gb))
    from jax.profiler import ProfileData
    pd = ProfileData.from_file(sorted(glob.glob(f"{a.trace}/**/*.xplane.pb", recursive=True))[-1])
    events = []
    for plane in pd.planes:
        if plane.name.startswith("/device:GPU"):
            lines = [line for line in plane.lines if line.name.startswith("Stream")] or list(plane.lines)
            print(f"{plane.name}: lines {[line.name for line in plane.lines]}", flush=True)
            events += [(e.start_ns, e.name, e.duration_ns * 1e-9) for line in lines for e in line.events]
    events.sort()
    if events:
        span = (events[-1][0] - events[0][0]) * 1e-9 + events[-1][2]
        print(f"JAX profiler: {len(events)} device events over {span:.4f} s, "
              f"{sum(e[2] for e in events):.4f} s of them busy", flush=True)
    report([(n, s, 0.0, {}) for _, n, s in events], a.steps, med / a.steps)
else:
    cuda = ctypes.CDLL("libcuda.so.1")
    cuda.cuProfilerStart()
    jax.block_until_ready(f(gb))
    cuda.cuProfilerStop()
    print(f"{head}: profiled one run", file=sys.stderr, flush=True)
