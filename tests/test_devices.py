"""Splitting the host CPU into XLA devices: before JAX starts, or a one-line error after."""

import os
import subprocess
import sys
import textwrap

import jax
import pytest

from fdc_jax.common.devices import parse_cpu_devices, set_cpu_devices, usable_cores


def _child(code: str, **env) -> list[str]:
    """Run `code` in a fresh interpreter (JAX not started yet); its stdout lines."""
    clean = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "FDC_JAX_CPU_DEVICES")}
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env={**clean, **env, "JAX_PLATFORMS": "cpu"},
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()


@pytest.mark.parametrize("value, expected", [("auto", "auto"), (" AUTO ", "auto"), ("3", 3), (2, 2), ("1", 1)])
def test_parse(value, expected):
    assert parse_cpu_devices(value) == expected


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5", 1.5, None, ""])
def test_parse_rejects(value):
    with pytest.raises(ValueError, match="positive integer or 'auto'"):
        parse_cpu_devices(value)


def test_split_before_start():
    out = _child("""
        from fdc_jax.common.devices import set_cpu_devices
        n = set_cpu_devices(3)
        import jax, jax.numpy as jnp
        x = jax.device_put(jnp.arange(6.0), jax.sharding.NamedSharding(
            jax.sharding.Mesh(jax.devices(), ("b",)), jax.sharding.PartitionSpec("b")))
        print(n, jax.device_count(), len(x.addressable_shards), set_cpu_devices("auto"), set_cpu_devices(3))
    """)
    assert out == ["3"] * 5


def test_auto_is_one_per_core_and_the_xla_flag_wins():
    assert _child("""
        from fdc_jax.common.devices import set_cpu_devices
        import jax
        print(set_cpu_devices("auto"), jax.device_count())
    """) == [str(usable_cores())] * 2
    flag = {"XLA_FLAGS": "--xla_force_host_platform_device_count=5"}
    assert _child("""
        from fdc_jax.common.devices import set_cpu_devices
        import jax
        n = set_cpu_devices("auto")
        try:
            set_cpu_devices(2)
        except ValueError as e:
            print(n, jax.device_count(), "XLA_FLAGS" in str(e))
    """, **flag) == ["5", "5", "True"]


def test_no_argument_reads_the_environment_variable_else_auto():
    code = """
        from fdc_jax.common.devices import set_cpu_devices
        import jax
        print(set_cpu_devices(), jax.device_count())
    """
    assert _child(code, FDC_JAX_CPU_DEVICES="3") == ["3", "3"]
    assert _child(code) == [str(usable_cores())] * 2


def test_too_late_is_a_clear_error():
    jax.numpy.zeros(1).block_until_ready()  # JAX has started in this process
    have = len(jax.devices("cpu"))
    assert set_cpu_devices("auto") == have == set_cpu_devices(have)
    with pytest.raises(ValueError, match=f"cannot use {have + 1} CPU devices: JAX has already started with {have}"):
        set_cpu_devices(have + 1)


def test_vmap_sharded_splits_the_batch_and_pads():
    code = """
        from fdc_jax.common.devices import set_cpu_devices
        set_cpu_devices(3)
        import jax, numpy as np
        jax.config.update("jax_enable_x64", True)
        from fdc_jax.common.devices import vmap_sharded
        fn = lambda x, w: {"y": np.float64(2.0) * jax.numpy.sin(x) @ w, "n": x.sum()}
        x, w = np.random.default_rng(0).random((5, 4)), np.random.default_rng(1).random((4, 2))
        f = vmap_sharded(fn, (True, False))
        got, want = f(x, w), jax.jit(jax.vmap(fn, in_axes=(0, None)))(x, w)
        padded = np.concatenate([x, x[-1:]])
        program = f.inner.lower(padded, w).compile()
        cut = jax.jit(lambda y: y[:5]).lower(f.inner(padded, w)["y"]).compile()  # cutting on the devices
        meets = lambda c: any(op in c.as_text() for op in ("all-reduce", "all-gather", "collective-permute", "all-to-all"))
        print(got["y"].shape[0], len(program.input_shardings[0][0].device_set), type(got["y"]).__name__,
              meets(program), meets(cut),
              bool(np.allclose(got["y"], want["y"], rtol=1e-14) and np.allclose(got["n"], want["n"], rtol=1e-14)))
    """
    # 5 members on 3 devices: padded to 6, cut back to 5 on the host; no collective anywhere
    assert _child(code) == ["5", "3", "ndarray", "False", "True", "True"]


_STALL = """
    import os, sys, time
    from fdc_jax.common.devices import COLLECTIVE_TIMEOUT_S, set_cpu_devices
    set_cpu_devices(2)
    import jax, jax.numpy as jnp, numpy as np
    from jax.sharding import Mesh, PartitionSpec as P

    def stall(x, i):  # device 0 arrives late
        if int(np.asarray(i)) == 0:
            time.sleep(float(sys.argv[1]))
        return x

    def body(x):
        y = jax.pure_callback(stall, jax.ShapeDtypeStruct(x.shape, x.dtype), x, jax.lax.axis_index("b"))
        return jax.lax.psum(y, "b")

    f = jax.jit(jax.shard_map(body, mesh=Mesh(jax.devices(), ("b",)), in_specs=P("b"), out_specs=P(),
                              check_vma=False))
    total = float(f(jnp.ones(2))[0])
    print(total, COLLECTIVE_TIMEOUT_S, os.environ.get("XLA_FLAGS", ""))
"""


def _stall(seconds: float, **env) -> subprocess.CompletedProcess:
    """`_STALL` in a fresh interpreter: device 0 sleeps `seconds` before an all-reduce on 2 CPU devices."""
    clean = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "FDC_JAX_CPU_DEVICES")}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(_STALL), str(seconds)],
                          env={**clean, **env, "JAX_PLATFORMS": "cpu"}, capture_output=True, text=True, timeout=300)


def test_the_collective_timeout_decides_whether_a_long_wait_survives():
    """A device stalled 4 s before an all-reduce: with a 1 s collective timeout the process aborts,
    with a 30 s one it finishes. So the timeout is what a long wait must stay within; with none
    given, `set_cpu_devices` sets COLLECTIVE_TIMEOUT_S, far past XLA's default (about 60 s, after
    which a starved device aborts the run). No 60 s wait is needed to show it."""
    # (XLA counts the terminate timeout only once the warn-stuck one has passed: set both)
    flag = "--xla_cpu_collective_call_warn_stuck_timeout_seconds=1 --xla_cpu_collective_call_terminate_timeout_seconds={}"
    short = _stall(4.0, XLA_FLAGS=flag.format(1))
    assert short.returncode != 0, short.stdout  # aborted by the timeout it was given
    long = _stall(4.0, XLA_FLAGS=flag.format(30))
    assert long.returncode == 0, long.stderr[-2000:]
    assert long.stdout.split()[0] == "2.0"
    default = _stall(0.0)
    assert default.returncode == 0, default.stderr[-2000:]
    total, timeout, flags = default.stdout.split(maxsplit=2)
    assert total == "2.0" and int(timeout) >= 600  # well past XLA's default of about 60 s
    assert f"terminate_timeout_seconds={timeout}" in flags


def test_a_collective_timeout_in_xla_flags_is_kept():
    out = _child("""
        import os
        from fdc_jax.common.devices import set_cpu_devices
        set_cpu_devices(2)
        import jax
        print(jax.device_count(), os.environ["XLA_FLAGS"].count("terminate_timeout_seconds"),
              "terminate_timeout_seconds=77" in os.environ["XLA_FLAGS"])
    """, XLA_FLAGS="--xla_cpu_collective_call_terminate_timeout_seconds=77")
    assert out == ["2", "1", "True"]
