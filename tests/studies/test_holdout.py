"""studies/holdout.py on a tiny config: rows per candidate, scale and path, the summary's fractions,
and a resume after a lost candidate that ends with the rows of the uninterrupted run."""

from __future__ import annotations

import importlib.util

import pandas as pd
import pytest

from testlib import REPO

TINY = """
seed = 3
duration = 0.3
per_kind = 1
payload_kg = [0.0, 3.0]
scales = [0.5]
nric = true
nonsingular_duration = 0.3
chunk = 2

[[candidate]]
name = "paper"

[[candidate]]
name = "paper+governor"
governor = "clip"
margin = 0.9
"""


@pytest.fixture(scope="module")
def holdout():
    spec = importlib.util.spec_from_file_location("holdout_study", REPO / "studies" / "holdout.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_rows_summary_and_resume(holdout, tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    holdout.main(["--config", str(cfg), "--out", str(out)])
    rows = pd.read_csv(out / "rows.csv")
    assert len(rows) == 2 * (3 + 1)  # 2 candidates x (3 crossings + the non-singular path)
    assert set(rows.kind) == {"wrist", "elbow", "shoulder", "nonsingular"}
    assert rows.payload_kg[rows.kind != "nonsingular"].between(0.0, 3.0).all()
    assert not rows.diverged.any() and rows[["pos_err_rms_mm", "qd_ratio_max", "qdd_ratio_max"]].notna().all().all()
    summary = pd.read_csv(out / "results.csv")
    for _, r in summary.iterrows():
        held = rows[(rows.candidate == r.candidate) & (rows.kind != "nonsingular")]
        assert r.inside_all == pytest.approx(held.inside.mean())
        assert r.err_mm_all == pytest.approx(held.pos_err_rms_mm[~held.diverged].mean())
    assert summary.nonsingular_err_vs_paper[summary.candidate == "paper"].iloc[0] == pytest.approx(1.0)
    # lose the second candidate's rows (a kill before it was written), then resume
    rows[rows.candidate == "paper"].to_csv(out / "rows.csv", index=False)
    holdout.main(["--config", str(cfg), "--out", str(out), "--resume"])
    again = pd.read_csv(out / "rows.csv")
    pd.testing.assert_frame_equal(again, rows)


def test_config_errors_name_the_problem(holdout, tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(TINY.replace('governor = "clip"', 'govenor = "clip"'))
    with pytest.raises(ValueError, match="unknown keys.*govenor"):
        holdout.load_config(cfg)
    cfg.write_text(TINY.replace("per_kind = 1\n", ""))
    with pytest.raises(ValueError, match="missing keys.*per_kind"):
        holdout.load_config(cfg)
