"""Shared helpers for the benchmark scripts: machine description and robust timing."""

from __future__ import annotations

import os
import platform
import statistics
import time

import jax


def machine() -> str:
    """One line naming the host, JAX devices, library versions and the default float."""
    import mujoco
    dev = jax.devices()[0]
    kind = getattr(dev, "device_kind", dev.platform)
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    x64 = jax.config.read("jax_enable_x64")
    return (f"host={platform.node()} cpu='{cpu}' cores={os.cpu_count()} device={dev.platform}:{kind} "
            f"n_devices={jax.device_count()} jax={jax.__version__} mujoco={mujoco.__version__} "
            f"x64={x64}")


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
