"""float32 with x64 off, end to end, on every paper case: `fdc-jax --dtype float32 simulate` on the
Fig. 4 regulation (explicit PD diverging, SPD not), the Fig. 5 path in Fig. 6's four modes, Table I (FDC and
FDC+SPD through NRIC), the three Fig. 8 paths (JD+CFS through NRIC), and the Fig. 8 elbow path with
our clip governor and our constraint saturation binding, against the same commands in float64.

One child process per dtype runs every command (`fdc_jax.cli.main`), so the float32 process never
enables x64 and each program is compiled once. Horizons are short (0.6 s, the paths traversed in
that time); test_precision_cli.py holds the longer wrist-line run with NRIC, governor and constraint.

In the slow job (`pytest -m slow`, `.ci/run-slow`): the main suite keeps test_precision_cli.py (x64 off, end
to end, one case) and test_precision.py (every paper case in float32 against float64, in the library).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.gains import make_gains, paper_fdc
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG
from fdc_jax.model.robot import load_robot
from fdc_jax.sim import trajectories
from fdc_jax.sim.trajectories import save_npz
from fdc_jax.studies.gains_file import gains_to_json
from fdc_jax.studies.recommended import recommended_gains
from test_precision_cli import REL

REPO = Path(__file__).resolve().parents[2]
DURATION = 0.6  # s, every path (one sample count: the programs of one mode are shared across paths)
ATOL_Q = 1e-4  # rad, float32 vs float64 joint path, as test_precision_cli.py
FLOOR = {"pos_err_max_mm": 1e-3, "pos_err_mean_mm": 1e-3, "rot_err_max_deg": 1e-3, "rot_err_mean_deg": 1e-3,
         "qd_ratio_max": 1e-4, "qdd_ratio_max": 1e-4}  # absolute, for metrics near 0 (the regulation's rotation)
K_FIG4 = 1e3  # N/m, N m/rad: a stiffness of Fig. 4's sweep (explicit PD diverges there, SPD does not)
DIVERGES = {"fig4/explicit PD"}  # the paper's Fig. 4: float32 must find the divergence too ...
DIVERGED_AT_TOL = 5 * 0.0005  # s: ... within 5 control steps of float64's

CHILD = r"""
import json, sys
import jax
from fdc_jax.cli import main
runs = json.loads(sys.argv[1])
for argv in runs:
    code = main(argv)
    assert code == 0, (argv, code)
print(json.dumps({"x64": bool(jax.config.jax_enable_x64)}))
"""


def _cases(d: Path) -> dict[str, list[str]]:
    """name -> simulate arguments (no --dtype, --out, --trace)."""
    nom = load_robot()
    paths = {"regulation": trajectories.regulation(nom, duration=DURATION),
             "fig5": trajectories.wrist_fig5(nom, duration=DURATION),
             "nonsingular": trajectories.nonsingular(nom, duration=DURATION, ramp=0.1),
             **{f"fig8_{n}": tr for n, tr in trajectories.singular_paths(nom, duration=DURATION).items()}}
    for name, tr in paths.items():
        save_npz(jax.tree_util.tree_map(jnp.asarray, tr), d / f"{name}.npz")
    gains = {"spd": recommended_gains(), "fdc": paper_fdc(),
             "fig4_explicit": make_gains(np.full(6, K_FIG4), damping_ratio=10.0, b0=0.0, impedance="explicit"),
             "fig4_spd": make_gains(np.full(6, K_FIG4), damping_ratio=10.0, b0=0.0, impedance="spd")}
    for name, g in gains.items():
        gains_to_json(g, d / f"{name}.json")
    (d / "tight.json").write_text(json.dumps({"qd_max_deg": [0.1 * x for x in PAPER_QD_MAX_DEG],
                                              "qdd_max_deg": [0.1 * x for x in PAPER_QDD_MAX_DEG]}))
    run = lambda path, g, *rest: ["--trajectory", str(d / f"{path}.npz"), "--gains", str(d / f"{g}.json"), *rest]  # noqa: E731
    cases = {"fig4/explicit PD": run("regulation", "fig4_explicit", "--mode", "FDC"),
             "fig4/SPD": run("regulation", "fig4_spd", "--mode", "Simple"),
             **{f"fig6/{m}": run("fig5", "spd", "--mode", m) for m in ("Simple", "JD", "JD+CFS")},
             "fig6/JD+CFS (eq. 18 as printed)": run("fig5", "spd", "--mode", "JD+CFS", "--saturation", "paper"),
             "table1/FDC": run("nonsingular", "fdc", "--mode", "FDC", "--nric"),
             "table1/FDC+SPD": run("nonsingular", "spd", "--mode", "JD+CFS", "--nric"),
             **{f"fig8/{n}": run(f"fig8_{n}", "spd", "--mode", "JD+CFS", "--nric") for n in ("wrist", "elbow", "shoulder")},
             "ours/governor + constraint": run("fig8_elbow", "spd", "--mode", "JD+CFS", "--nric", "--limits",
                                               str(d / "tight.json"), "--governor", "clip", "--saturation",
                                               "constraint", "--margin", "0.9")}
    return cases


def _run_all(d: Path, cases: dict, dtype: str) -> tuple[dict, dict, bool]:
    argv = [["--dtype", dtype, "simulate", *args, "--out", str(d / f"{dtype}_{i}.json"),
             "--trace", str(d / f"{dtype}_{i}.npz")] for i, args in enumerate(cases.values())]
    res = subprocess.run([sys.executable, "-c", CHILD, json.dumps(argv)], capture_output=True, text=True,
                         timeout=900, env={**os.environ, "PYTHONPATH": str(REPO)}, cwd=REPO)
    assert res.returncode == 0, res.stderr[-3000:]
    x64 = json.loads(res.stdout.strip().splitlines()[-1])["x64"]
    metrics, q = {}, {}
    for i, name in enumerate(cases):
        metrics[name] = json.loads((d / f"{dtype}_{i}.json").read_text())
        with np.load(d / f"{dtype}_{i}.npz") as t:
            q[name] = t["q"]
    return metrics, q, x64


@pytest.mark.slow
def test_float32_without_x64_gives_the_float64_metrics_on_every_paper_case(tmp_path):
    cases = _cases(tmp_path)
    m64, q64, x64_on = _run_all(tmp_path, cases, "float64")
    m32, q32, x64_in_float32 = _run_all(tmp_path, cases, "float32")
    assert x64_on and not x64_in_float32  # x64 never enabled in the float32 process
    assert m64["ours/governor + constraint"]["governed_time_s"] > 0  # the governor acted on the compared path
    worst = {}
    for name in cases:
        assert q64[name].dtype == np.float64 and q32[name].dtype == np.float32, name
        if name in DIVERGES:
            assert m32[name]["diverged"] is m64[name]["diverged"] is True, name
            assert abs(m32[name]["diverged_at_s"] - m64[name]["diverged_at_s"]) <= DIVERGED_AT_TOL, name
            continue
        assert m32[name]["diverged"] is m64[name]["diverged"] is False, name
        for k, rel in REL.items():
            a, b = m64[name][k], m32[name][k]
            worst[(name, k)] = abs(b - a) / max(abs(a), FLOOR[k] / rel)
            assert abs(b - a) <= max(rel * abs(a), FLOOR[k]), (name, k, a, b)
        np.testing.assert_allclose(q32[name], q64[name], rtol=0, atol=ATOL_Q, err_msg=name)
    print("largest float32 vs float64 differences (relative):",
          sorted(worst.items(), key=lambda kv: -kv[1])[:5])
