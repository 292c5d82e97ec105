"""studies/tuner_seeds.py: rows of one study gathered per tuner seed, checked to be one study, and
the issue's bar counted over seed pairs."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from fdc_jax.studies import tuner_seeds as seeds_lib
from testlib import load_study

CFG = {"seed": 0, "duration": 4.0, "n_train": 56, "mu": 100.0, "grad_batch": 64, "methods": ["sobol"]}


@pytest.fixture(scope="module")
def ts():
    return load_study("tuner_seeds")


def _folder(path, rows, tuner_seed=None, **cfg):
    path.mkdir()
    config = {**CFG, **cfg, **({"tuner_seed": tuner_seed} if tuner_seed is not None else {})}
    (path / "picks.json").write_text(json.dumps({"config": config, "n_holdout": {"wrist": 3, "elbow": 1},
                                                 "n_holdout_nonsingular": 4}))
    pd.DataFrame(rows).to_csv(path / "results.csv", index=False)


def _row(method, inside, err, ns_inside=1.0):
    return {"method": method, "f_cut": 300.0, "b0": 50.0, "a": 0.04, "train_J": -1.0, "inside_all": inside,
            "err_mm_all": err, "holdout_J_mix": -err / 10, "heldout_ns_inside": ns_inside}


def test_seeds_gather_and_the_bar_counts_pairs(ts, tmp_path):
    paper = _row("paper (study controller)", 1.0, 20.0)
    _folder(tmp_path / "s0", [paper, _row("sobol", 1.0, 19.0, ns_inside=0.5), _row("gradient", 1.0, 30.0)])
    _folder(tmp_path / "g0", [paper, _row("gradient", 1.0, 18.5)], grad_batch=4, gradient_paths=384)
    _folder(tmp_path / "s1", [paper, _row("sobol", 0.75, 18.0), _row("gradient", 0.75, 18.2)], tuner_seed=1)
    assert ts.main(["--seed", f"0={tmp_path / 's0'},{tmp_path / 'g0'}", "--seed", f"1={tmp_path / 's1'}",
                    "--out", str(tmp_path / "out")]) == 0
    rows = pd.read_csv(tmp_path / "out" / "seeds.csv")
    grad0 = rows[(rows.method == "gradient") & (rows.tuner_seed == 0)].iloc[0]
    assert grad0.err_mm_all == 18.5  # the later folder's row of a method
    sob0 = rows[(rows.method == "sobol") & (rows.tuner_seed == 0)].iloc[0]
    assert sob0.inside_heldout == pytest.approx((4 * 1.0 + 4 * 0.5) / 8)  # crossings and figure-eights
    agg, matrix = seeds_lib.summarize(rows)
    assert agg[agg.method == "paper (study controller)"].seeds.iloc[0] == 1  # kept once
    sob = agg[agg.method == "sobol"].iloc[0]
    assert sob.seeds == 2 and sob.err_mm_all_min == 18.0 and sob.inside_all_mean == 0.875
    m = matrix.set_index("method")
    # gradient (18.5, 1.0) beats sobol (19.0, 1.0) but not (18.0, 0.75): lower error is not enough
    # where the other keeps more inside, nor more inside where the error is higher; (18.2, 0.75)
    # beats neither; against the paper (20.0, 1.0): seed 0 only
    assert m.loc["gradient", "sobol"] == "1 / 4" and m.loc["gradient", "paper (study controller)"] == "1 / 2"
    # sobol (18.0, 0.75) beats gradient (18.2, 0.75); (19.0, 1.0) beats (30.0, 1.0) of no one (replaced)
    assert m.loc["sobol", "gradient"] == "1 / 4" and m.loc["sobol", "sobol"] == "-"
    assert "paper (study controller)" not in m.index
    # a labelled folder: its tuners beside the unlabelled ones of the seed, the paper's rows once
    assert ts.main(["--seed", f"0={tmp_path / 's0'},clip:{tmp_path / 'g0'}", "--out", str(tmp_path / "o2")]) == 0
    rows = pd.read_csv(tmp_path / "o2" / "seeds.csv")
    assert sorted(rows.method) == ["clip gradient", "gradient", "paper (study controller)", "sobol"]
    assert rows.set_index("method").loc["clip gradient", "err_mm_all"] == 18.5


def test_folders_of_another_study_or_seed_are_refused(ts, tmp_path, capsys):
    _folder(tmp_path / "a", [_row("sobol", 1.0, 19.0)])
    _folder(tmp_path / "b", [_row("gradient", 1.0, 19.0)], duration=6.0)
    _folder(tmp_path / "c", [_row("sobol", 1.0, 19.0)], tuner_seed=2)
    for argv, msg in [(["--seed", f"0={tmp_path / 'a'},{tmp_path / 'b'}"], "another study (its config differs in duration)"),
                      (["--seed", f"1={tmp_path / 'c'}"], "was tuned with tuner seed 2"),
                      (["--seed", f"0={tmp_path / 'a'}", "--seed", f"0={tmp_path / 'a'}"], "a seed is named twice"),
                      (["--seed", f"0={tmp_path / 'missing'}"], "has no results.csv"),
                      (["--seed", "x=y"], "expected N=[LABEL:]DIR")]:
        with pytest.raises(SystemExit) as e:
            ts.main(argv + ["--out", str(tmp_path / "o")])
        assert e.value.code == 2 and msg in capsys.readouterr().err


def test_alignment_ranks_each_pick_once(ts):
    """alignment: Spearman's rho over the distinct picks, the paper's row under the study's
    controller once (it repeats in every seed), the other paper row (no training J) left out, and a
    tuner that returned the paper's gains not counted again."""
    rows = pd.DataFrame([
        {**_row("paper (JD+CFS)", 0.7, 18.0), "train_J": float("nan")},
        {**_row("paper (study controller)", 1.0, 20.0), "train_J": -1.0, "tuner_seed": 0},
        {**_row("paper (study controller)", 1.0, 20.0), "train_J": -1.0, "tuner_seed": 1},
        {**_row("sobol", 0.98, 19.0), "train_J": -1.1, "b0": 40.0},
        {**_row("gradient", 0.95, 18.9), "train_J": -1.2, "b0": 30.0},
        {**_row("gradient", 0.90, 18.8), "train_J": -1.3, "b0": 20.0},
        {**_row("keep gradient", 1.0, 20.0), "train_J": -1.0, "f_cut": 300.0 * (1 + 1e-12)},  # the paper's gains
    ])
    assert len(seeds_lib.distinct_picks(rows)) == 4
    al = seeds_lib.alignment(rows).set_index(["x", "y"])
    # lower J, fewer inside: rank-perfectly so over the 4 picks (paper, sobol, two gradient)
    assert al.loc[("train_J", "inside_all"), "picks"] == 4
    assert al.loc[("train_J", "inside_all"), "spearman_rho"] == pytest.approx(1.0)
    assert al.loc[("b0", "inside_all"), "spearman_rho"] == pytest.approx(1.0)  # b0 50, 40, 30, 20
    assert al.loc[("train_J", "err_mm_all"), "spearman_rho"] == pytest.approx(1.0)
    assert set(al.columns) == {"picks", "spearman_rho", "p_value"}


def test_first_steps_reads_each_gradient_run(ts, tmp_path):
    """first_steps: the steps a gradient pick took and the factor of its first taken step, from
    the run folder beside the seed's results; a run that took none has NaN factors."""
    def run(folder, tag, taken, gains, tuned):
        d = folder / f"{tag}_s0.5"
        d.mkdir(parents=True)
        pd.DataFrame([{"step": i, "step_taken": t, "f_cut": f, "b0": b, "a": a}
                      for i, (t, (f, b, a)) in enumerate(zip(taken, gains))]).to_csv(d / "history.csv", index=False)
        (d / "summary.json").write_text(json.dumps({"tuned": dict(zip(("f_cut", "b0", "a"), tuned))}))
    start = (300.0, 50.0, 0.04)
    run(tmp_path / "s0", "gradient", [0.0, 1.0, 0.5], [start, start, (360.0, 40.0, 0.05)], (380.0, 38.0, 0.05))
    run(tmp_path / "s0", "warm_gradient", [0.0, 0.0], [start, start], start)
    run(tmp_path / "s1", "gradient", [0.0, 1.0], [start, start], (330.0, 45.0, 0.044))  # taken last: summary's gains
    rows = pd.DataFrame([
        {"tuner_seed": 0, "method": "gradient", "folder": str(tmp_path / "s0")},
        {"tuner_seed": 0, "method": "sobol+gradient", "folder": str(tmp_path / "s0")},
        {"tuner_seed": 0, "method": "sobol", "folder": str(tmp_path / "s0")},
        {"tuner_seed": 1, "method": "next gradient", "folder": str(tmp_path / "s1")},
    ])
    fs = seeds_lib.first_steps(rows).set_index(["tuner_seed", "method"])
    assert len(fs) == 3  # the sweep has no run
    g = fs.loc[(0, "gradient")]
    assert (g.steps, g.taken) == (3, 2) and g.f_cut == pytest.approx(1.2) and g.b0 == pytest.approx(0.8)
    assert fs.loc[(0, "sobol+gradient")].taken == 0 and pd.isna(fs.loc[(0, "sobol+gradient")].f_cut)
    assert fs.loc[(1, "next gradient")].a == pytest.approx(1.1)
    (tmp_path / "s1" / "gradient_s0.5" / "history.csv").unlink()
    assert (1, "next gradient") not in seeds_lib.first_steps(rows).set_index(["tuner_seed", "method"]).index
    run(tmp_path / "s0", "gradient_s0.5_again", [0.0], [start], start)  # a second run folder of the tag
    (tmp_path / "s0" / "gradient_s0.5_again_s0.5").rename(tmp_path / "s0" / "gradient_s0.75")
    with pytest.raises(ValueError, match="expected one gradient_s"):
        seeds_lib.first_steps(rows)


def test_with_tails_matches_picks_on_their_gains(ts):
    """with_tails: the training rows of a peak_tails.csv join the picks on their gains (a pick it
    did not judge gets NaN), and alignment ranks those columns against inside_all."""
    rows = pd.DataFrame([
        {**_row("paper (study controller)", 1.0, 20.0), "train_J": -1.0},
        {**_row("sobol", 0.98, 19.0), "train_J": -1.1, "b0": 40.0},
        {**_row("gradient", 0.95, 18.9), "train_J": -1.2, "b0": 30.0},
        {**_row("optuna_tpe", 0.90, 18.8), "train_J": -1.3, "b0": 20.0},
    ])
    tails = pd.DataFrame([{"paths": p, "f_cut": 300.0, "b0": b0 * (1 + 1e-13), "a": 0.04, "q50": q, "cvar10": q + 0.1,
                           "cvar50": q + 0.05} for p, b0, q in [("training", 50.0, 0.6), ("training", 40.0, 0.7),
                                                                 ("held-out wrist", 30.0, 0.1), ("training", 30.0, 0.8),
                                                                 ("training", 30.0, 0.0)]])  # a repeat: the first
    out = seeds_lib.with_tails(rows, tails)
    assert list(out.train_q50[:3]) == [0.6, 0.7, 0.8] and pd.isna(out.train_q50[3])
    assert out.train_cvar50[1] == pytest.approx(0.75)
    al = seeds_lib.alignment(out).set_index(["x", "y"])
    assert al.loc[("train_cvar50", "inside_all"), "picks"] == 3
    assert al.loc[("train_cvar50", "inside_all"), "spearman_rho"] == pytest.approx(-1.0)  # higher tail, fewer inside
