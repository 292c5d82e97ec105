"""The README's main command: `fdc-jax reproduce` writes the figures and a summary whose numbers
carry the paper's claims. `--quick` runs in the main suite, the full run in the slow job; Fig. 8's
claim at full horizon has its own files in the main suite (test_fig8_jd_cfs.py, test_fig8_simple.py),
so that xdist runs them beside this one."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from testlib import assert_drawn

REPO = Path(__file__).resolve().parents[2]
KEYS = ("pos_err_max_mm", "pos_err_mean_mm", "rot_err_max_deg", "rot_err_mean_deg", "qd_ratio_max",
        "qdd_ratio_max", "diverged")


def _reproduce(out: Path, quick: bool) -> dict:
    env = dict(os.environ)  # FDC_JAX_CACHE_DIR: set by conftest
    cmd = [sys.executable, "-m", "fdc_jax.cli", "reproduce", "--out", str(out), "--no-progress"]
    res = subprocess.run(cmd + (["--quick"] if quick else []), capture_output=True, text=True, env=env,
                         timeout=3000)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads((out / "summary.json").read_text())


def _check_shape(summary: dict, out: Path) -> None:
    for name in summary["figures"]:  # each shows its data: coloured lines in several hues, not a bare frame
        assert_drawn(out / name)
    for case in summary["cases"].values():
        assert set(KEYS) <= set(case)
    assert set(summary["table1"]) == {"FDC", "FDC+SPD", "Hinf"}
    c = summary["cases"]
    for p in ("wrist", "elbow", "shoulder"):
        assert {f"crossing/{p}/{k}" for k in ("FDC JD+CFS", "FDC Simple", "hinf", "dls", "dls_adaptive", "jt")} <= set(c)
        assert p in summary["fig8_reachability"]
    assert {"table1_nominal/FDC+SPD", "table1_rest_start/FDC+SPD"} <= set(c)
    assert set(summary["fig4_convergence"]["rows"]) == {"k500", "k1000", "k10000", "k1e+06"}
    assert {"30", "100", "300", "1000", "3000"} == set(summary["f_cut_choice"])


def _check_claims(c: dict, t1: dict) -> None:
    # Fig. 4: explicit PD diverges at high gain, SPD converges even at k = 1e6.
    assert c["fig4/explicit_k10000"]["diverged"] and c["fig4/explicit_k1e+06"]["diverged"]
    assert not any(c[f"fig4/spd_k{k}"]["diverged"] for k in ("500", "1000", "10000", "1e+06"))
    # Fig. 6: Simple leaves the limits, JD+CFS does not.
    assert c["fig6/Simple"]["qd_ratio_max"] > 1 or c["fig6/Simple"]["qdd_ratio_max"] > 1
    assert c["fig6/JD+CFS"]["qd_ratio_max"] <= 1 and c["fig6/JD+CFS"]["qdd_ratio_max"] <= 1
    # Table I: SPD is several times more accurate than explicit FDC, comparable to H-infinity.
    assert t1["FDC+SPD"]["pos_err_max_mm"] < t1["FDC"]["pos_err_max_mm"] / 4
    assert t1["FDC+SPD"]["pos_err_max_mm"] < 3 * t1["Hinf"]["pos_err_max_mm"]
    # Fig. 8 and peers: the inverse-Jacobian PID diverges on every singular path.
    for p in ("wrist", "elbow", "shoulder"):
        assert c[f"peers/{p}/hinf"]["diverged"]


def test_reproduce_quick(tmp_path):
    out = tmp_path / "reproduce"
    summary = _reproduce(out, quick=True)
    _check_shape(summary, out)
    _check_claims(summary["cases"], summary["table1"])


@pytest.mark.slow
def test_reproduce_full_holds_the_paper_claims(tmp_path):
    out = tmp_path / "reproduce"
    summary = _reproduce(out, quick=False)
    _check_shape(summary, out)
    c = summary["cases"]
    _check_claims(c, summary["table1"])
    # Started at rest, Table I's peak acceleration is the step-0 release; held, it is the motion's.
    assert c["table1/FDC+SPD"]["qdd_ratio_max"] < 0.7 * c["table1_rest_start/FDC+SPD"]["qdd_ratio_max"]
    # Fig. 4: SPD converges at 20 s where 0.5 s shows only that it does not diverge.
    rows = summary["fig4_convergence"]["rows"]
    assert rows["k10000"]["pos_err_m_at_s"]["20"] < 1e-9 and rows["k1000"]["pos_err_m_at_s"]["20"] < 1e-3
    assert all(rows[k]["envelope_decay_per_s"] > 0.05 for k in ("k500", "k1000", "k10000"))
    for p in ("wrist", "elbow", "shoulder"):  # JD+CFS keeps every Fig. 8 path within eq. (24)
        assert c[f"fig8/{p}/FDC JD+CFS"]["qd_ratio_max"] <= 1 and c[f"fig8/{p}/FDC JD+CFS"]["qdd_ratio_max"] <= 1
        assert c[f"peers/{p}/FDC Simple"]["qd_ratio_max"] > 1


def test_report_prints_table1_beside_the_paper_and_the_ratios():
    """The terminal report of the committed run: Table I with the paper's numbers, every Fig. 6 and
    Fig. 8 case against the limits, the files; no JSON."""
    from fdc_jax.paper.report import format_report
    summary = json.loads((REPO / "studies" / "results" / "reproduce" / "summary.json").read_text())
    text = format_report(summary, Path("out/reproduce"))
    t1, p1 = summary["table1"]["FDC+SPD"], summary["paper_table1"]["FDC+SPD"]
    assert f"{t1['pos_err_max_mm']:.3g} / {p1['pos_err_max_mm']:.3g}" in text
    assert text.count("diverged") >= 3 and "!" in text and "{" not in text
    assert all(name in text for name in summary["figures"]) and "summary.json" in text
    assert len(text.splitlines()) < 45
