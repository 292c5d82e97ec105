"""How many XLA devices the host CPU is split into, and a vmap sharded over the devices.

One XLA CPU device runs a vmapped batch on a thread pool that does not keep every core busy on a
step this small; one host device per core does (how much faster, from
`benchmarks/bench_rollout.py --devices 2`: benchmarks/RESULTS.md, "The rolled-out FDC step"). A
sweep shards its batches over all local devices, so splitting the CPU is what lets it use the cores.

The split is fixed when JAX starts its backend (the first array or computation), so
`set_cpu_devices` must run before that. An explicit `XLA_FLAGS=--xla_force_host_platform_device_count=N`
is the older way to ask for the same thing, and it wins when given.

Devices of one host meet in collectives (a sharded batch's sums, a sweep's gathers). XLA's CPU
backend aborts the whole process when one device waits there more than its collective timeout
(about a minute by default), which a device starved by other jobs on a shared machine can
exceed. `set_cpu_devices` raises that timeout to `COLLECTIVE_TIMEOUT_S` when
it makes several devices (tests/test_devices.py stalls one device for 70 s to check it).

`use_gpu_float32_flags` (ours) adds the XLA flags that make float32 rollouts faster on a GPU, before
JAX starts, as the CLI does for a float32 run.

`batch_mesh` is the 1-D mesh a sweep shards its rows over; `vmap_sharded` vmaps a function of one
member over a batch split across that mesh (the studies' judging of gain sets on paths).
"""

from __future__ import annotations

import contextlib
import os
import re

import jax
import numpy as np

AUTO = "auto"
ENV = "FDC_JAX_CPU_DEVICES"
_XLA_FLAG = re.compile(r"--xla_force_host_platform_device_count=(\d+)")
COLLECTIVE_TIMEOUT_S = 1800  # [s] how long a device may wait in a collective before XLA aborts
# ours: the small products of a float32 rollout as loops, not Triton GEMMs (`use_gpu_float32_flags`)
GPU_FLOAT32_FLAGS = {"xla_gpu_enable_triton_gemm": "false", "xla_gpu_gemm_rewrite_size_threshold": 1_000_000_000}
_TIMEOUT_FLAGS = {"xla_cpu_collective_call_terminate_timeout_seconds": COLLECTIVE_TIMEOUT_S,
                  "xla_cpu_collective_call_warn_stuck_timeout_seconds": 120}


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def parse_cpu_devices(value) -> int | str:
    """A device count from a CLI string, an env var or an int: a positive int, or "auto"."""
    if isinstance(value, str) and value.strip().lower() == AUTO:
        return AUTO
    try:
        n = int(value)
        if n < 1 or float(value) != n:
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(f"cpu devices must be a positive integer or 'auto', got {value!r}") from None
    return n


def _started() -> bool:
    from jax._src import xla_bridge  # no public query; stable across jax 0.4-0.10
    return xla_bridge.backends_are_initialized()


def set_cpu_devices(n=None) -> int:
    """Split the host CPU into `n` XLA devices before JAX starts; return the count JAX will use.

    Args:
      n: a positive int, or "auto" for one device per usable core; None (the default): the value
        of $FDC_JAX_CPU_DEVICES (`ENV`), else "auto".

    "auto" never fails: once JAX has started, or when `XLA_FLAGS` already sets the count, it keeps
    the devices there are. An explicit `n` that can no longer be had raises a one-line ValueError.
    Devices change how a batch is split, not what a row computes: a sweep's rows are the same on
    one device or many (bit for bit when `sweep.vector_width` is set).
    """
    want = parse_cpu_devices(os.environ.get(ENV, AUTO) if n is None else n)
    flag = _XLA_FLAG.search(os.environ.get("XLA_FLAGS", ""))
    if flag or _started():
        have = int(flag.group(1)) if flag else len(jax.devices("cpu"))
        if want not in (AUTO, have):
            why = "XLA_FLAGS sets" if flag else "JAX has already started with"
            raise ValueError(f"cannot use {want} CPU devices: {why} {have}; choose them before any JAX computation")
        return have
    count = usable_cores() if want == AUTO else want
    jax.config.update("jax_num_cpu_devices", count)
    if count > 1:
        _raise_collective_timeout()
    return count


def _raise_collective_timeout() -> None:
    """Add the collective timeouts to XLA_FLAGS where it does not set them and this XLA knows them.

    XLA aborts on a flag it does not know, and the jax versions this package allows differ in
    these, so each flag is added only if its name is in the XLA library jaxlib loads.
    """
    _add_xla_flags(_TIMEOUT_FLAGS)


def _add_xla_flags(wanted: dict) -> list[str]:
    """Append to XLA_FLAGS each `--name=value` of `wanted` whose name XLA_FLAGS does not mention and this XLA
    knows (`_xla_knows`); return those appended."""
    flags = os.environ.get("XLA_FLAGS", "")
    add = [f"--{k}={v}" for k, v in wanted.items() if k not in flags and _xla_knows(k)]
    if add:
        os.environ["XLA_FLAGS"] = " ".join([flags] + add).strip()
    return add


def _xla_knows(flag: str) -> bool:
    """Whether the name `flag` is in one of jaxlib's shared libraries (where XLA's flags are defined)."""
    import mmap
    from pathlib import Path

    import jaxlib

    needle = flag.encode()
    libs = sorted(Path(jaxlib.__file__).parent.glob("*.so"), key=lambda p: -p.stat().st_size)  # XLA: the largest
    for lib in libs:
        try:
            with open(lib, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
                if m.find(needle) >= 0:
                    return True
        except (OSError, ValueError):
            continue
    return False


def use_gpu_float32_flags() -> list[str]:
    """Add `GPU_FLOAT32_FLAGS` to XLA_FLAGS before JAX starts, for a float32 run (ours); return those added.

    On a GPU, XLA emits the rollouts' many small matrix products as Triton GEMM kernels, one block
    per rollout, that run at a fifth of the card's bandwidth; these flags have it emit every product
    as a plain loop fused like the elementwise work instead. Float32 rollouts then ran 1.17-1.25x
    faster (H200, H100) and the 10,240 x 32 frontier 0.88x as long, the rows agreeing with the
    default's to float32 rounding; float64 ran 0.40x, so a float64 run never gets them
    (benchmarks/RESULTS.md, "Nsight Compute" and "Sweeps"). The CPU ignores them. A flag the user's
    XLA_FLAGS names, one this XLA does not know, or a JAX already started, leaves XLA_FLAGS as it is.
    """
    return [] if _started() else _add_xla_flags(GPU_FLOAT32_FLAGS)


def host_device():
    """A context placing JAX's work on the host CPU when the default device is an accelerator (else a no-op).

    For small host-side work before a study's compiled program runs: building paths (so that they, and
    the trajectory digest a resume checks, do not depend on the accelerator's arithmetic), validating a
    config's gains. Op by op on a GPU each such operation is compiled and launched on the card.
    """
    if jax.default_backend() == "cpu":
        return contextlib.nullcontext()
    try:
        return jax.default_device(jax.devices("cpu")[0])
    except RuntimeError:  # no CPU platform (JAX_PLATFORMS names the accelerator alone)
        return contextlib.nullcontext()


def batch_mesh(devices=None) -> jax.sharding.Mesh:
    """A 1-D mesh named "batch" over all devices (every process's, under jax.distributed)."""
    return jax.sharding.Mesh(np.array(devices if devices is not None else jax.devices()), ("batch",))


def vmap_sharded(fn, batched: tuple[bool, ...], mesh: jax.sharding.Mesh | None = None):
    """`jit(vmap(fn))` over the arguments marked in `batched`, the batch split over the devices.

    The other arguments are broadcast to every device. Each device vmaps its share. A batch that is
    not a multiple of the device count is padded with its last member. The result comes back to the
    host (NumPy arrays) and the padding is dropped there: cut on the devices, a sharded array's
    slice compiles to a program of all-reduces across them, and two long studies stalled in such a
    program, one device waiting at the rendezvous for the other, which never came, every thread
    idle. Gathered whole, the devices never meet. Used by the study scripts for their held-out
    judging (`set_cpu_devices` gives a CPU one device per core); the sharded
    program itself is `call.inner`.

    Args:
      fn: a function of one member (batched arguments without their leading axis).
      batched: per positional argument, whether it carries the batch on its leading axis.
      mesh: a 1-D mesh named "batch" (default: this process's devices).
    """
    mesh = mesh if mesh is not None else batch_mesh(jax.local_devices())
    n = mesh.devices.size
    P = jax.sharding.PartitionSpec
    specs = tuple(P("batch") if b else P() for b in batched)
    axes = tuple(0 if b else None for b in batched)
    inner = jax.jit(jax.shard_map(jax.vmap(fn, in_axes=axes), mesh=mesh, in_specs=specs, out_specs=P("batch"),
                                  check_vma=False))

    def call(*args):
        size = jax.tree_util.tree_leaves(args[batched.index(True)])[0].shape[0]
        pad = -size % n
        if pad:
            grow = lambda x: jax.numpy.concatenate([x, jax.numpy.repeat(x[-1:], pad, axis=0)])
            args = tuple(jax.tree_util.tree_map(grow, a) if b else a for a, b in zip(args, batched))
        out = jax.device_get(inner(*args))
        return jax.tree_util.tree_map(lambda x: x[:size], out) if pad else out
    call.inner = inner
    return call
