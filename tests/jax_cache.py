"""Where the test suite keeps JAX's persistent compilation cache when $FDC_JAX_CACHE_DIR is unset.

Outside the clone (a fresh clone would start cold) and keyed by the versions that decide what a
compiled program is, so that an upgrade never reads another version's programs:
``~/.cache/fdc_jax/jax-<jax>-<jaxlib>-<mujoco>`` (under ``$XDG_CACHE_HOME`` when set).
``python tests/jax_cache.py`` prints it (`.ci/run` exports it as FDC_JAX_CACHE_DIR).
"""

from __future__ import annotations

import os
from importlib.metadata import version
from pathlib import Path


def default_cache_dir() -> Path:
    """~/.cache/fdc_jax/jax-<jax>-<jaxlib>-<mujoco>, from the installed distributions' versions."""
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "fdc_jax" / "-".join(["jax"] + [version(name) for name in ("jax", "jaxlib", "mujoco")])


if __name__ == "__main__":
    print(default_cache_dir())
