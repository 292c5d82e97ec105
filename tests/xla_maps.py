"""Keep a test process below the kernel's limit on memory maps (``vm.max_map_count``).

XLA's CPU backend maps the code and data of each compiled kernel into pages of their own: about
three memory maps a kernel, 20-40 a program, held while JAX's caches hold the program. A test
process that runs many files (an xdist worker) gathers tens of thousands of maps; at the kernel's
limit (``/proc/sys/vm/max_map_count``, 65,530 by default) the next ``mmap`` fails, LLVM reports
"Cannot allocate memory" and XLA then segfaults, either compiling (jax's
``backend_compile_and_load``) or loading a program from the persistent compilation cache
(``get_executable_and_time``). Filling a process's map table to the limit and compiling one
program reproduces both crashes.

`release_if_near_limit` clears JAX's caches (``jax.clear_caches``) once the process holds more maps
than the limit less `HEADROOM`: the programs compiled so far are dropped, their maps freed, and a
later call loads its program again from the persistent cache. tests/conftest.py calls it before the
first test of every file (reading /proc/self/maps costs tens of milliseconds, too much before every
test; the most maps one test file was seen to add is about 8,500).

``FDC_JAX_MAPS_LOG=PATH`` appends one line per test process at its end: pid, peak maps, limit, releases.
``FDC_JAX_MAPS_GUARD=off`` only measures (to show the growth without the release).
"""

from __future__ import annotations

import gc
import os
from pathlib import Path

HEADROOM = 25_000  # maps kept free below the limit: about three times the most one test file added
_DEFAULT_LIMIT = 65_530  # Linux's default vm.max_map_count


def map_limit() -> int:
    """The kernel's per-process limit on memory maps (Linux's default where /proc does not say)."""
    try:
        return int(Path("/proc/sys/vm/max_map_count").read_text())
    except (OSError, ValueError):
        return _DEFAULT_LIMIT


def map_count() -> int:
    """Memory maps this process holds now (0 where /proc/self/maps is missing: not Linux)."""
    try:
        with open("/proc/self/maps", "rb") as f:
            return f.read().count(b"\n")
    except OSError:
        return 0


class _State:
    peak = 0
    releases = 0


def release_if_near_limit() -> bool:
    """Clear JAX's caches when this process is within `HEADROOM` maps of the limit (never below half
    the limit); return whether it did."""
    import jax

    limit = map_limit()
    n = map_count()
    _State.peak = max(_State.peak, n)
    if n <= max(limit - HEADROOM, limit // 2) or os.environ.get("FDC_JAX_MAPS_GUARD", "").lower() == "off":
        return False
    jax.clear_caches()
    gc.collect()
    _State.releases += 1
    return True


def report() -> None:
    """Append this process's peak maps and releases to ``$FDC_JAX_MAPS_LOG`` when it is set."""
    path = os.environ.get("FDC_JAX_MAPS_LOG")
    if path:
        _State.peak = max(_State.peak, map_count())
        with open(path, "a") as f:
            f.write(f"pid={os.getpid()} worker={os.environ.get('PYTEST_XDIST_WORKER', 'main')} "
                    f"peak_maps={_State.peak} limit={map_limit()} releases={_State.releases}\n")
