"""Sweeps size their batches from memory: the estimate brackets XLA's analysis of the compiled
batch, an automatic size fits, and a size that cannot fit fails in one line before any compute."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import fdc_jax.studies.batch_memory as bm
import fdc_jax.studies.sweep as sw
from test_sweep import SWEEP, trajectories

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("width", [2, 4])
def test_estimate_brackets_compiled_memory(tmp_path, monkeypatch, width):
    seen = {}
    lower = sw.sweep_batch.lower

    def spy(*a, **k):
        low = lower(*a, **k)
        compiled = low.compile()
        seen["mem"] = compiled.memory_analysis()
        seen["width"] = k["width"]
        return type("L", (), {"compile": lambda self: compiled})()

    monkeypatch.setattr(sw.sweep_batch, "lower", spy)
    cfg = {**SWEEP, "sweep": {"batch_size": 4, "vector_width": width}}
    sw.run_sweep(cfg, tmp_path, progress=False, trajectories=trajectories())
    mem = seen["mem"]
    if mem is None:
        pytest.skip("this backend has no memory analysis")
    T = next(iter(trajectories().values())).t.shape[0]
    est = bm.batch_memory_bytes(4, width, 2, T, 8)
    measured = mem.temp_size_in_bytes + mem.argument_size_in_bytes
    assert measured <= est <= 1.6 * measured + (1 << 20), (est, measured)


def test_requested_size_that_cannot_fit_names_one_that_does():
    gib = 2**30
    with pytest.raises(ValueError, match=r"batch_size = 2000000 needs about .* batch_size = \d+ fits") as e:
        bm.plan_batch_rows(2000000, None, 10**7, 16, 20001, 8, 1, 16 * gib)
    fit = int(str(e.value).split("batch_size = ")[-1].split()[0])
    assert bm.batch_memory_bytes(fit, fit, 16, 20001, 8) <= 0.6 * 16 * gib
    assert bm.batch_memory_bytes(fit + 1, fit + 1, 16, 20001, 8) > 0.6 * 16 * gib
    # automatic: the same size, a multiple of the device count, and never above the rows there are
    assert bm.plan_batch_rows(None, None, 10**7, 16, 20001, 8, 1, 16 * gib) == min(fit, bm.AUTO_BATCH_MAX)
    assert bm.plan_batch_rows(None, None, 10**7, 16, 20001, 8, 4, 16 * gib) % 4 == 0
    assert bm.plan_batch_rows(None, None, 7, 1, 101, 8, 1, 16 * gib) == 7


def test_cli_refuses_before_compute(tmp_path):
    cfg = tmp_path / "big.toml"
    cfg.write_text('[study]\nduration = 10.0\n[design]\nkind = "sobol"\nn = 4000000\n'
                   '[vary.f_cut]\nrange = [10.0, 3000.0]\n[trajectories]\nbuiltin = ["wrist"]\n'
                   '[sweep]\nbatch_size = 4000000\n')
    r = subprocess.run([sys.executable, "-c", "import sys; from fdc_jax.cli import main; sys.exit(main())", "sweep", str(cfg), "--out", str(tmp_path / "o"),
                        "--no-progress"], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip() and "Warning" not in x]
    assert len(lines) == 1 and "batch_size = 4000000 needs about" in lines[0] and "fits" in lines[0], r.stderr
    assert not (tmp_path / "o" / "manifest.json").exists()


def test_automatic_size_runs_whole_vmapped_widths():
    gib = 2**30
    plan = lambda width, n_dev, cap=bm.AUTO_BATCH_MAX: bm.plan_batch_rows(None, width, 10**7, 32, 12001, 4, n_dev,
                                                                          64 * gib, cap)
    assert plan(1000, 2) % 2000 == 0 and plan(1000, 2) <= bm.AUTO_BATCH_MAX  # no padded batch but the last
    assert plan(40000, 1) == 40000  # a width above the CPU's cap is run whole, not padded from 16,384 rows
    assert plan(None, 1, cap=None) > bm.AUTO_BATCH_MAX  # accelerators: no cap, as many rows as fit
    assert bm.batch_memory_bytes(plan(None, 1, cap=None), plan(None, 1, cap=None), 32, 12001, 4) <= 0.6 * 64 * gib
