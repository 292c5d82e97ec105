"""A sweep launched as two jax.distributed processes on one CPU host (gloo collectives) writes
exactly the rows of a one-process run."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd

from fdc_jax.common.devices import usable_cores

REPO = Path(__file__).resolve().parents[2]
CONFIG = """
[study]
name = "two_processes"
duration = 0.05
[design]
kind = "sobol"
n = 4
[vary.f_cut]
range = [20.0, 2000.0]
scale = "log"
[trajectories]
builtin = ["wrist", "elbow"]
[sweep]
batch_size = 4
vector_width = 2   # rows vmapped together: fixed, so the per-row program is the same on 1 or 2 processes
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _sweep(cfg: Path, out: Path, *extra) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "FDC_JAX_CPU_DEVICES")}
    env["PYTHONPATH"] = str(REPO)
    return subprocess.Popen([sys.executable, "-c", "import sys; from fdc_jax.cli import main; sys.exit(main())", "sweep", str(cfg), "--out", str(out),
                             "--no-progress", *extra], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_two_processes_equal_one(tmp_path):
    cfg = tmp_path / "two.toml"
    cfg.write_text(CONFIG)
    one = _sweep(cfg, tmp_path / "one")
    assert one.wait(timeout=600) == 0, one.stdout.read()
    port = _free_port()
    procs = [_sweep(cfg, tmp_path / "two", "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2",
                    "--process-id", str(i)) for i in range(2)]
    for p in procs:
        assert p.wait(timeout=600) == 0, p.stdout.read()
    a = pd.read_parquet(tmp_path / "one" / "results.parquet")
    b = pd.read_parquet(tmp_path / "two" / "results.parquet")
    # one process splits the CPU into a device per core by default; each of two processes keeps one
    assert set(a["device"]) == {f"cpu:cpu x{usable_cores()}"} and set(b["device"]) == {"cpu:cpu x2"}
    pd.testing.assert_frame_equal(a.drop(columns="device"), b.drop(columns="device"), check_exact=True)
