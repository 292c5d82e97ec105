"""float32 with x64 off, end to end: `fdc-jax --dtype float32 simulate` with the constraint
saturation and the clip governor at 0.1 x eq. (24) (both bind), the real plant through NRIC, against the same
command in float64. The in-process comparisons of test_precision.py keep x64 on and cast; here the
float32 run is a fresh process in which JAX never enables x64."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG
from fdc_jax.sim.trajectories import save_npz
from testlib import wrist_line

REPO = Path(__file__).resolve().parents[2]
# float32 vs float64, relative: test_precision's REL on errors and peak ratios (the README's 1e-3,
# 2e-3 on the peak acceleration ratio), here through the governor's and the constraint's kinks.
REL = {"pos_err_max_mm": 1e-3, "pos_err_mean_mm": 1e-3, "rot_err_max_deg": 1e-3, "rot_err_mean_deg": 1e-3,
       "qd_ratio_max": 1e-3, "qdd_ratio_max": 2e-3}


def _simulate(d: Path, dtype: str) -> tuple[dict, np.ndarray]:
    out, trace = d / f"{dtype}.json", d / f"{dtype}.npz"
    cmd = [sys.executable, "-m", "fdc_jax.cli", "--dtype", dtype, "simulate", "--trajectory", d / "line.npz",
           "--limits", d / "half.json", "--saturation", "constraint", "--governor", "clip", "--margin", "0.9",
           "--nric", "--out", out, "--trace", trace]
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, env=dict(os.environ))
    assert res.returncode == 0, res.stderr[-2000:]
    with np.load(trace) as t:
        return json.loads(out.read_text()), t["q"]


def test_float32_without_x64_gives_the_float64_metrics(tmp_path):
    save_npz(jax.tree_util.tree_map(jnp.asarray, wrist_line(T=300, q5_end_deg=-85.0)), tmp_path / "line.npz")
    (tmp_path / "half.json").write_text(json.dumps({"qd_max_deg": [0.1 * x for x in PAPER_QD_MAX_DEG],
                                                    "qdd_max_deg": [0.1 * x for x in PAPER_QDD_MAX_DEG]}))
    r64, q64 = _simulate(tmp_path, "float64")
    r32, q32 = _simulate(tmp_path, "float32")
    assert q64.dtype == np.float64 and q32.dtype == np.float32  # x64 really was off in the float32 run
    assert r64["governed_time_s"] > 0  # the governor acted: its kinks are on the compared path
    assert r32["diverged"] is r64["diverged"] is False
    diffs = {k: abs(r32[k] - r64[k]) / abs(r64[k]) for k in REL}
    print("float32 vs float64, relative:", diffs)
    for k, rel in REL.items():
        assert diffs[k] <= rel, (k, r32[k], r64[k])
    np.testing.assert_allclose(q32, q64, rtol=0, atol=1e-4)  # [rad] the joint path itself
