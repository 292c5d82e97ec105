"""What the benchmark scripts share: the machine's description, robust timing, and the GPU suite's lock.

The scripts under benchmarks/ and benchmarks/gpu/ print `machine()` first and time with
`median_time` (compilation excluded, `timed_compile`). The GPU suite's processes share one card:
every timed section holds `gpu_lock` (an exclusive `flock` on `$GPU_LOCK`, default /tmp/gpu.lock),
and each part stops before the suite's deadline (`$SUITE_END`, seconds since the epoch; none when
unset), both read when called, as the suite's shell scripts set them.
"""

from __future__ import annotations

import collections
import contextlib
import fcntl
import os
import platform
import re
import statistics
import time
from concurrent.futures import ThreadPoolExecutor

import jax

GPU_LOCK_DEFAULT = "/tmp/gpu.lock"


def machine() -> str:
    """One line naming the host, JAX devices, library versions and the default float."""
    import mujoco
    dev = jax.devices()[0]
    kind = getattr(dev, "device_kind", dev.platform)
    x64 = jax.config.read("jax_enable_x64")
    return (f"host={platform.node()} cpu='{cpu_model()}' cores={os.cpu_count()} device={dev.platform}:{kind} "
            f"n_devices={jax.device_count()} jax={jax.__version__} mujoco={mujoco.__version__} "
            f"x64={x64}")


def cpu_model() -> str:
    """The host CPU's model name (/proc/cpuinfo; elsewhere what `platform` knows)."""
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def process_age() -> float:
    """Seconds since this process started, from /proc (Linux; elsewhere NaN): what "process start to
    result written" figures count, the interpreter's start and imports included."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])  # field 22, starttime
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return float("nan")
    return uptime - start_ticks / os.sysconf("SC_CLK_TCK")


def median_time(fn, repeats: int = 5) -> tuple[float, list[float]]:
    """Median wall time of `fn()` (which must block until its result is ready) over `repeats`."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def timed_compile(jitted, *args):
    """Lower and compile `jitted` for `args`; return (compiled, seconds)."""
    t0 = time.perf_counter()
    compiled = jitted.lower(*args).compile()
    return compiled, time.perf_counter() - t0


def cpu_peak_gflops(dtype: str = "float64") -> tuple[float, str]:
    """Nominal peak FLOP/s of this host's CPUs from /proc/cpuinfo, and how it was reckoned.

    cores x clock x SIMD lanes (AVX-512: 512 bits, else AVX2: 256) x 2 (FMA) x 2 FMA units per core
    (the server cores of this generation have two). An upper bound that no real loop reaches.
    """
    flags, mhz = set(), None
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags") and not flags:
                    flags = set(line.split(":", 1)[1].split())
                elif line.startswith("cpu MHz") and mhz is None:
                    mhz = float(line.split(":", 1)[1])
    except OSError:
        pass
    bits = 512 if "avx512f" in flags else 256 if "avx2" in flags else 128
    fma = 2 if "fma" in flags else 1
    lanes = bits // (64 if dtype == "float64" else 32)
    cores = os.cpu_count() or 1
    ghz = (mhz or 0.0) / 1e3
    peak = cores * ghz * lanes * fma * 2
    return peak, f"{cores} cores x {ghz:.2f} GHz x {lanes} lanes ({bits}-bit) x {fma} (FMA) x 2 units"


def hlo_counts(compiled) -> dict:
    """Instruction counts by opcode of a compiled program's optimised HLO (all computations)."""
    text = compiled.as_text()
    return collections.Counter(m.group(1) for m in re.finditer(r"=\s*\S+\s+([a-z\-]+)\(", text))


def load_line() -> str:
    """The 1, 5 and 15 minute load averages (other jobs sharing the machine show here)."""
    try:
        return "load=" + "/".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "load=n/a"


def seconds_left() -> float:
    """Seconds to the GPU suite's deadline `$SUITE_END` (inf when unset)."""
    return float(os.environ.get("SUITE_END", "inf")) - time.time()


@contextlib.contextmanager
def gpu_lock(label: str = ""):
    """Hold the suite's exclusive GPU lock (`$GPU_LOCK`) for a timed section; yields the seconds waited."""
    t0 = time.time()
    with open(os.environ.get("GPU_LOCK", GPU_LOCK_DEFAULT), "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        w = time.time() - t0
        try:
            yield w
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
            if w > 1:
                print(f"[lock] {label}: waited {w:.1f} s, held {time.time() - t0 - w:.1f} s", flush=True)


def compile_iter(builders: dict, workers: int = 8):
    """Lower and compile {key: () -> Lowered} in threads; yield (key, compiled or None, seconds) in key order.

    Lowering (tracing) holds the GIL, XLA's compile releases it, so the threads pipeline the two. A
    program that fails to compile, or is not compiled 3 s before the deadline, yields None.
    """
    def one(k, build):
        t0 = time.perf_counter()
        try:
            c = build().compile()
        except Exception as e:  # report and go on
            print(f"[compile] {k} FAILED: {type(e).__name__}: {str(e)[:400]}", flush=True)
            c = None
        return c, time.perf_counter() - t0
    ex = ThreadPoolExecutor(max_workers=workers)
    futs = {k: ex.submit(one, k, b) for k, b in builders.items()}
    try:
        for k, fu in futs.items():
            while not fu.done():
                if seconds_left() < 3:
                    print(f"[compile] {k}: not compiled before the deadline", flush=True)
                    break
                time.sleep(0.2)
            if fu.done():
                c, s = fu.result()
                yield k, c, s
            else:
                yield k, None, float("nan")
    finally:
        ex.shutdown(wait=False, cancel_futures=True)
