"""tests/xla_maps.py: compiled CPU programs hold memory maps until JAX's caches are cleared, and
`release_if_near_limit` clears them exactly when the process is within HEADROOM of the limit.

Runs in a child process, so that the release does not drop this worker's compiled programs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
CHILD = r"""
import jax, jax.numpy as jnp
import xla_maps
jax.config.update("jax_enable_x64", True)
jnp.zeros(1).block_until_ready()
before = xla_maps.map_count()
fs = [jax.jit(lambda x, k=float(k): jnp.tanh(jnp.sin(x) * k + jnp.cos(x @ x.T)).sum() + k) for k in range(12)]
for f in fs:
    f(jnp.ones((4, 4))).block_until_ready()
held = xla_maps.map_count()
xla_maps.HEADROOM = 100
xla_maps.map_limit = lambda: held + 100 + 30        # 30 maps below the threshold
assert not xla_maps.release_if_near_limit(), "released below the threshold"
xla_maps.map_limit = lambda: held + 100 - 30        # 30 maps above it
assert xla_maps.release_if_near_limit(), "not released above the threshold"
after = xla_maps.map_count()
print(before, held, after)
"""


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="memory maps are read from Linux's /proc")
def test_release_frees_the_maps_of_compiled_programs():
    run = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=300,
                         env={**__import__("os").environ, "PYTHONPATH": str(TESTS), "FDC_JAX_MAPS_GUARD": ""})
    assert run.returncode == 0, run.stderr[-2000:]
    before, held, after = map(int, run.stdout.split())
    grown = held - before
    assert grown >= 12, (before, held)  # each program maps its code (about three maps a kernel)
    assert after - before < 0.2 * grown, (before, held, after)  # the release gave back most of them
