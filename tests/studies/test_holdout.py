"""studies/holdout.py on a tiny config: rows per candidate, scale and path, the summary's fractions,
and a resume after a lost candidate that ends with the rows of the uninterrupted run."""

from __future__ import annotations

import pandas as pd
import pytest

from testlib import load_study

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
    return load_study("holdout")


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
    gov = summary.set_index("candidate")
    assert gov.governed_paths["paper"] == 0.0 and gov.governed_s_mean["paper"] == 0.0  # no governor
    g = rows[(rows.candidate == "paper+governor") & (rows.kind != "nonsingular")].governed_time_s
    assert gov.governed_s_mean["paper+governor"] == pytest.approx(g.mean())
    old = rows.copy()  # rows of a run from before the column: unknown, not "never governed"
    old.loc[old.candidate == "paper", "governed_time_s"] = float("nan")
    mixed = holdout.summarize(old, "paper").set_index("candidate")
    assert pd.isna(mixed.governed_paths["paper"]) and pd.isna(mixed.governed_s_mean["paper"])
    assert mixed.governed_s_mean["paper+governor"] == pytest.approx(g.mean())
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


def test_picks_are_judged_at_their_own_scale(holdout, tmp_path):
    """`picks = "picks.json"` of a compare_tuners run: each pick is a candidate at the scale it was
    tuned for, under the controller it was tuned with; picks for other scales are not judged."""
    import json
    (tmp_path / "picks.json").write_text(json.dumps({
        "config": {"saturation": "continuous", "governor": "clip", "margin": 0.9, "seed": 0},
        "picks": {"0.5": {"tuned": {"f_cut": 900.0, "b0": 20.0, "a": 0.05}},
                  "0.75": {"other": {"f_cut": 40.0, "b0": 1.0, "a": 0.2}}}}))
    cfg = tmp_path / "picks.toml"
    cfg.write_text('picks = "picks.json"\n' + TINY.split("[[candidate]]\nname = \"paper+governor\"")[0])
    loaded = holdout.load_config(cfg)
    tuned = [c for c in loaded["candidate"] if c["name"] == "tuned"][0]
    assert tuned == {"name": "tuned", "saturation": "continuous", "governor": "clip", "margin": 0.9,
                     "f_cut": 900.0, "b0": 20.0, "a": 0.05, "scales": [0.5]}
    out = tmp_path / "out"
    holdout.main(["--config", str(cfg), "--out", str(out)])
    rows = pd.read_csv(out / "rows.csv")
    assert sorted(set(rows.candidate)) == ["paper", "tuned"] and set(rows.scale) == {0.5}
    (tmp_path / "gone.toml").write_text('picks = "nowhere.json"\n' + TINY)
    with pytest.raises(ValueError, match="picks file not found"):
        holdout.load_config(tmp_path / "gone.toml")


def test_picks_of_several_runs(holdout, tmp_path):
    """`picks = [A, B]`: the picks of both runs; a pick they share (same name, scale and gains) is
    judged once, and one name with two gain sets at one scale is refused by name."""
    import json

    def run(name, picks):
        (tmp_path / name).write_text(json.dumps({"config": {"governor": "clip", "margin": 0.95},
                                                 "picks": {"0.5": picks}}))

    ref = {"f_cut": 300.0, "b0": 50.0, "a": 0.04}
    run("a.json", {"paper (study controller)": ref, "sobol": {"f_cut": 400.0, "b0": 9.0, "a": 0.1}})
    run("b.json", {"paper (study controller)": ref, "exact": {"f_cut": 366.0, "b0": 17.0, "a": 0.2}})
    run("c.json", {"sobol": {"f_cut": 401.0, "b0": 9.0, "a": 0.1}})
    body = TINY.split("[[candidate]]\nname = \"paper+governor\"")[0]
    (tmp_path / "two.toml").write_text('picks = ["a.json", "b.json"]\n' + body)
    names = [c["name"] for c in holdout.load_config(tmp_path / "two.toml")["candidate"]]
    assert names.count("paper (study controller)") == 1 and {"sobol", "exact"} <= set(names)
    (tmp_path / "clash.toml").write_text('picks = ["a.json", "c.json"]\n' + body)
    with pytest.raises(ValueError, match="'sobol' at scale 0.5 differs"):
        holdout.load_config(tmp_path / "clash.toml")
