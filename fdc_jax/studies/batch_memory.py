"""How many rows a sweep batch may hold: its memory, estimated before anything is compiled.

`plan_batch_rows` answers before any compute: a requested size that cannot fit is refused with
one line naming the size that would, and without a request the largest size that fits is chosen.
"""

from __future__ import annotations

import contextlib
import os
from typing import Literal

import jax

from fdc_jax.sim.trajectories.timing import _times

_FLOATS_PER_SAMPLE = 24  # target p, R, v, w, a, dw
_BYTES_PER_ROW_STATE = 4096  # a bound on a row's gains, state, metrics and outputs (a few hundred floats)
_FLOATS_PER_VMAPPED_ROW = 2048  # a bound on a step's intermediates per row vmapped together
_MEMORY_FRACTION = 0.6  # of the available memory a batch may plan to use
AUTO_BATCH_MAX = 16384  # rows: parts of ~20 MB; larger batches gain nothing on a CPU


def samples_per_path(duration: float, dt: float) -> int:
    """Samples of a path of `duration` at `dt`, as `fdc_jax.sim.trajectories` lays them out."""
    return len(_times(duration, dt))


def batch_memory_bytes(rows: int, width: int, n_traj: int, samples: int, itemsize: int) -> int:
    """Estimated peak memory of one device's share of a batch, before anything is compiled.

    The trajectories (24 floats a sample) are replicated on every device, and the rows read their
    targets from them step by step (`rollout`'s `path`), so a row keeps only a few KiB of gains,
    state and metrics, and each of the `width` rows vmapped together the intermediates of a step.
    The tests check it against XLA's memory analysis of the compiled batch (at least the measured
    temporaries plus arguments on CPU, float64).
    """
    per_sample = _FLOATS_PER_SAMPLE * itemsize
    return int(n_traj * samples * per_sample + rows * _BYTES_PER_ROW_STATE + width * _FLOATS_PER_VMAPPED_ROW * itemsize
               + (1 << 20))


def available_memory_bytes(device=None) -> int:
    """Memory free for a batch on `device` (default: the first local one): the accelerator's
    limit less what is in use, or the host's MemAvailable on a CPU."""
    device = device or jax.local_devices()[0]
    stats = None
    with contextlib.suppress(Exception):
        stats = device.memory_stats()
    if stats and "bytes_limit" in stats:
        return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0))
    with contextlib.suppress(OSError, ValueError, StopIteration):
        with open("/proc/meminfo") as f:
            line = next(x for x in f if x.startswith("MemAvailable:"))
        return int(line.split()[1]) * 1024
    return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def plan_batch_rows(requested: int | None, vector_width: int | None, n_rows: int, n_traj: int, samples: int,
                    itemsize: int, n_dev: int, available: int, cap: int | None | Literal["auto"] = "auto") -> int:
    """Rows per batch: `requested` if it fits, else a ValueError naming a size that does; None:
    the largest that fits (a multiple of the device count, at most n_rows and `cap`; None: no
    cap; "auto": AUTO_BATCH_MAX on a CPU, none on accelerators, where more rows run faster), raised to the rows vmapped together on all devices where they fit, and then a multiple
    of them, so that no batch but the last is padded."""
    budget = _MEMORY_FRACTION * available

    def need(B):
        share = -(-B // n_dev)
        return batch_memory_bytes(share, min(vector_width or share, share), n_traj, samples, itemsize)

    def largest():
        lo, hi = 0, max(n_rows, 1)
        while lo < hi:  # need() grows with B: bisect for the largest B within the budget
            mid = (lo + hi + 1) // 2
            lo, hi = (mid, hi) if need(mid) <= budget else (lo, mid - 1)
        return lo

    if requested is not None:
        B = min(requested, n_rows)
        if need(B) <= budget:
            return B
        fit = largest()
        raise ValueError(f"sweep.batch_size = {requested} needs about {need(B) / 2**30:.1f} GiB per device "
                         f"({samples} samples per path), more than {_MEMORY_FRACTION:.0%} of the "
                         f"{available / 2**30:.1f} GiB available: batch_size = {max(fit, 1)} fits"
                         + ("" if fit else " only if memory is freed") + " (omit it to choose automatically)")
    if cap == "auto":
        cap = AUTO_BATCH_MAX if jax.default_backend() == "cpu" else None
    whole = n_dev * (vector_width or 1)  # rows one compiled call runs
    B = min(largest(), n_rows, max(cap or n_rows, whole))
    if B >= whole:
        B -= B % whole
    if B < 1:
        raise ValueError(f"one row of this sweep needs about {need(1) / 2**30:.1f} GiB, more than "
                         f"{_MEMORY_FRACTION:.0%} of the {available / 2**30:.1f} GiB available: "
                         f"shorten study.duration or free memory")
    return max(n_dev * (B // n_dev), min(B, n_dev)) if B >= n_dev else B
