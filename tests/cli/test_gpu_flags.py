"""The XLA flags of a float32 run (ours, `fdc_jax.common.devices.use_gpu_float32_flags`): added to
XLA_FLAGS before JAX starts, for a float32 command only, and never over the user's own."""

from __future__ import annotations

import pytest

from fdc_jax import cli
from fdc_jax.common import devices

TRITON, THRESHOLD = "xla_gpu_enable_triton_gemm", "xla_gpu_gemm_rewrite_size_threshold"


@pytest.fixture
def fresh(monkeypatch):
    """A JAX that has not started, and no XLA_FLAGS."""
    monkeypatch.setattr(devices, "_started", lambda: False)
    monkeypatch.setenv("XLA_FLAGS", "")  # recorded, so that what the code sets is undone after the test
    monkeypatch.delenv("XLA_FLAGS")
    return monkeypatch


def test_both_flags_are_added_and_known_to_this_xla(fresh):
    added = devices.use_gpu_float32_flags()
    assert added == [f"--{TRITON}=false", f"--{THRESHOLD}=1000000000"]  # this jaxlib's XLA knows both
    assert devices.os.environ["XLA_FLAGS"] == " ".join(added)


def test_the_users_own_setting_wins(fresh):
    fresh.setenv("XLA_FLAGS", f"--xla_force_host_platform_device_count=2 --{TRITON}=true")
    assert devices.use_gpu_float32_flags() == [f"--{THRESHOLD}=1000000000"]
    flags = devices.os.environ["XLA_FLAGS"]
    assert f"--{TRITON}=true" in flags and f"--{TRITON}=false" not in flags
    assert flags.startswith("--xla_force_host_platform_device_count=2 ")


def test_nothing_is_added_once_jax_has_started(monkeypatch):
    monkeypatch.setattr(devices, "_started", lambda: True)
    monkeypatch.setenv("XLA_FLAGS", "")
    monkeypatch.delenv("XLA_FLAGS")
    assert devices.use_gpu_float32_flags() == [] and "XLA_FLAGS" not in devices.os.environ


@pytest.mark.parametrize("dtype_line, want", [('dtype = "float32"\n', True), ('dtype = "float64"\n', False),
                                              ("", False)])
def test_a_sweep_gets_them_from_its_configs_dtype(fresh, tmp_path, dtype_line, want):
    cfg = tmp_path / "s.toml"
    cfg.write_text(f"[study]\n{dtype_line}duration = 0.1\n")
    seen = {}
    fresh.setattr(cli, "_setup_jax", lambda dtype: None)
    fresh.setattr(cli, "_cmd_sweep", lambda args: seen.setdefault("flags", devices.os.environ.get("XLA_FLAGS", "")))
    fresh.setattr(cli, "set_cpu_devices", lambda n: 1)
    assert cli.main(["sweep", str(cfg)]) is not None
    assert (f"--{TRITON}=false" in seen["flags"]) == want


def test_the_command_line_dtype_decides_elsewhere(tmp_path):
    ns = lambda **kw: type("Args", (), kw)()
    assert cli._run_dtype(ns(command="simulate", dtype="float32")) == "float32"
    assert cli._run_dtype(ns(command="reproduce", dtype="float64")) == "float64"
    assert cli._run_dtype(ns(command="tune", dtype="float32", config=str(tmp_path / "missing.toml"))) == "float64"
    (tmp_path / "bad.toml").write_text("[study\n")
    assert cli._run_dtype(ns(command="sweep", dtype="float64", config=str(tmp_path / "bad.toml"))) == "float64"


def test_the_tests_leave_xla_flags_as_they_found_them():
    import os
    assert "xla_gpu_enable_triton_gemm" not in os.environ.get("XLA_FLAGS", "")  # a leak would recompile later tests
