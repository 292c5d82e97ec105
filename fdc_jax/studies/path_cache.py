"""A sweep's built paths kept on disk, so that a sweep on the same paths does not build them again (ours).

The builtin and random paths come from inverse kinematics, the same for every sweep of the same
trajectories, arm, dt and duration; each process spends most of their build tracing JAX programs,
which the persistent compilation cache does not save. `cached_trajectories` keeps them beside the
compiled programs (in `fdc_paths/` of JAX's compilation cache folder; off where none is configured),
keyed by sha256 over everything they depend on:

- the trajectory spec (a file by its bytes), dt and duration;
- the arm: its arrays as float64, its static fields and model path, and the limits it is timed by;
- the library's source (every .py file of the package), the versions of jax, numpy and mujoco, whether
  JAX runs in float64 (x64), and the host's CPU (XLA compiles its CPU code for it).

`fdc-jax study` keeps its training and held-out sets the same way (`fdc_jax.studies.study.study_paths`),
keyed by the settings they are drawn from. A key that differs in anything builds the paths again, as does an entry that does not read back.
The folder is kept to `MAX_BYTES` (`$FDC_JAX_PATH_CACHE_BYTES`), the entries unused longest removed first.
An entry holds the trajectories as built (float64, NumPy), so a hit returns them bit for bit: the
sweep's trajectory digest, which a resume checks, is the same either way.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import os
from pathlib import Path
from typing import Callable, Mapping

import jax
import mujoco
import numpy as np

from fdc_jax.common.benchmarking import cpu_model
from fdc_jax.common.files import atomic_write_bytes
from fdc_jax.control.limits import limits_beside
from fdc_jax.control.targets import Trajectory

PACKAGE = Path(__file__).resolve().parents[1]
FOLDER = "fdc_paths"
MAX_BYTES = 2 << 30  # the folder's size kept by `prune`, about 28 sets of 32 paths of 6 s


@functools.cache
def _source_digest() -> str:
    """sha256 over the package's .py files (relative path and text), in sorted order."""
    h = hashlib.sha256()
    for f in sorted(PACKAGE.rglob("*.py")):
        h.update(str(f.relative_to(PACKAGE)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _feed(h, x) -> None:
    """Hash `x` with its structure: dataclasses (an MJX model, its static arrays too) field by field,
    sequences and dicts item by item, arrays by dtype, shape and bytes (floats as float64), the rest by
    repr (which must not hold an address)."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        h.update(type(x).__name__.encode())
        for f in dataclasses.fields(x):
            h.update(f.name.encode())
            _feed(h, getattr(x, f.name))
    elif isinstance(x, (list, tuple)):
        h.update(f"{type(x).__name__}{len(x)}".encode())
        for item in x:
            _feed(h, item)
    elif isinstance(x, dict):
        for k in sorted(x, key=str):
            h.update(str(k).encode())
            _feed(h, x[k])
    elif isinstance(x, (np.ndarray, jax.Array, np.generic)):
        a = np.asarray(x)
        a = a.astype(np.float64) if a.dtype.kind == "f" else a
        h.update(f"{a.dtype}{a.shape}".encode() + np.ascontiguousarray(a).tobytes())
    else:
        text = repr(x)
        if " at 0x" in text:
            raise TypeError(f"path_key: cannot hash a {type(x).__name__}")
        h.update(text.encode())


def path_key(spec, dt: float, duration: float, robot, limits) -> str:
    """The cache key of the paths built from the dataclass `spec` (its type, fields and the bytes of its
    `files`, if it has any), dt and duration on `robot` timed by `limits`: a sweep's
    `designs.load_trajectories(spec, dt, duration, robot, limits)`, or a study's sets (`study.study_paths`)."""
    h = hashlib.sha256()
    fields = dataclasses.asdict(spec)
    files = [hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in getattr(spec, "files", ())]
    _feed(h, (type(spec).__name__, fields, files, float(dt), float(duration), str(Path(robot.path).resolve()) if robot is not None
              else None, jax.__version__, np.__version__, mujoco.__version__, cpu_model(), _source_digest(),
              bool(jax.config.jax_enable_x64)))  # paths built without x64 are float32
    _feed(h, robot)  # its MJX model and static fields
    _feed(h, limits)
    beside = limits_beside(robot.path) if robot is not None and limits is None else None
    h.update(beside.read_bytes() if beside is not None and beside.is_file() else b"-")  # another arm's timing
    return h.hexdigest()


def cache_folder() -> Path | None:
    """`fdc_paths/` in JAX's persistent compilation cache folder, or None where none is configured."""
    base = jax.config.jax_compilation_cache_dir
    return Path(base) / FOLDER if base else None


def _read(path: Path) -> dict[str, Trajectory] | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            names = [str(n) for n in z["names"]]
            return {n: Trajectory(*(z[f"{i}/{k}"] for k in Trajectory._fields)) for i, n in enumerate(names)}
    except Exception:  # missing, truncated or foreign: build again
        return None


def _write(path: Path, trajs: Mapping[str, Trajectory]) -> None:
    arrays = {"names": np.array(list(trajs))}
    for i, traj in enumerate(trajs.values()):
        arrays.update({f"{i}/{k}": np.asarray(x) for k, x in zip(Trajectory._fields, traj)})
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, lambda f: np.savez(f, **arrays))


def cached_trajectories(spec, dt: float, duration: float, robot, limits,
                        build: Callable[[], dict[str, Trajectory]],
                        folder: Path | None = None) -> tuple[dict[str, Trajectory], bool]:
    """The paths of `build()` (which builds what the other arguments name), read from the cache when an
    entry of the same key is there, else built and stored. Returns (paths, whether they were read).

    Args:
      spec, dt, duration, robot, limits: what `build` depends on (see `path_key`).
      build: builds the paths.
      folder: the cache folder (default `cache_folder()`; None there: no cache, always built).
    """
    folder = folder if folder is not None else cache_folder()
    if folder is None:
        return build(), False
    try:
        path = folder / f"{path_key(spec, dt, duration, robot, limits)[:32]}.npz"
    except TypeError:  # a field of the arm the key cannot hash: no cache for it, the paths are built
        return build(), False
    hit = _read(path)
    if hit is not None:
        with contextlib.suppress(OSError):
            os.utime(path)  # last used now: `prune` removes the entries unused longest
        return hit, True
    trajs = build()
    try:
        _write(path, trajs)
        prune(folder)
    except OSError:  # a full or read-only cache folder: the paths are still good
        pass
    return trajs, False


def prune(folder: Path, max_bytes: int | None = None) -> list[Path]:
    """Remove the entries unused longest until the folder holds at most `max_bytes` (default
    `$FDC_JAX_PATH_CACHE_BYTES`, else `MAX_BYTES`); the newest entry always stays. Every change of the
    package's source starts new keys, so without this the folder would only grow. Returns the removed."""
    limit = int(os.environ.get("FDC_JAX_PATH_CACHE_BYTES", MAX_BYTES)) if max_bytes is None else max_bytes
    entries = sorted(folder.glob("*.npz"), key=lambda p: p.stat().st_mtime, reverse=True)  # newest first
    total, removed = 0, []
    for i, p in enumerate(entries):
        size = p.stat().st_size
        if i > 0 and total + size > limit:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
            removed.append(p)
        else:
            total += size
    return removed
