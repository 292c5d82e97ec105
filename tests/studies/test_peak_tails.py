"""fdc_jax.studies.peak_tails (studies/peak_tails.py): the quantiles and fractions of per-path peak ratios,
the gain sets read from picks files, the judging recorded per path set and resumed, and
compare_tuners.study_paths drawing a subset of held-out kinds as the whole."""

from __future__ import annotations

import json

import numpy as np
import pytest

from testlib import load_study


@pytest.fixture(scope="module")
def pt():
    from fdc_jax.studies import peak_tails
    return peak_tails


@pytest.fixture(scope="module")
def driver():
    return load_study("peak_tails")


def test_peak_rows_are_quantiles_and_fractions(pt):
    r = np.array([0.5, 0.9, 0.96, 0.99, 1.2])
    row = pt.peak_rows(r, 0.97)
    assert row["q50"] == 0.96 and row["q100"] == 1.2
    assert row["q90"] == 1.2 and row["q95"] == 1.2  # each quantile is one path's ratio
    assert row["above_1"] == 0.2 and row["above_threshold"] == 0.4
    # tail means: ceil(0.1 x 5) = 1 path (the worst), ceil(0.5 x 5) = 3 paths
    assert row["cvar10"] == 1.2 and row["cvar50"] == pytest.approx((0.96 + 0.99 + 1.2) / 3)
    bad = pt.peak_rows(np.array([0.5, np.inf]), 0.97)  # a diverged path counts outside
    assert bad["above_1"] == 0.5 and bad["q50"] == 0.5 and bad["q100"] == np.inf


def test_gain_sets_name_each_pick_once(pt, driver, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"picks": {"0.5": {"sobol": {"f_cut": 400.0, "b0": 50.0, "a": 0.08}}}}))
    b.write_text(json.dumps({"picks": {"0.5": {"sobol": {"f_cut": 1.0, "b0": 1.0, "a": 0.01},
                                               "gradient": {"f_cut": 450.0, "b0": 33.0, "a": 0.03}}}}))
    sets = pt.gain_sets([("", a), ("", b)])
    assert sets["0.5"]["sobol"]["f_cut"] == 400.0 and sets["0.5"]["gradient"]["b0"] == 33.0
    sets = pt.gain_sets([("first", a), ("second", b), ("again", a)])  # labelled; a set met before is judged once
    assert list(sets["0.5"]) == ["first sobol", "second sobol", "second gradient"]
    assert driver.picks_arg("full=x/picks.json") == ("full", driver.Path("x/picks.json"))
    assert driver.picks_arg("x/picks.json") == ("", driver.Path("x/picks.json"))


def test_judged_tails_record_each_path_set_and_resume(pt, tmp_path):
    """Each path set's ratios recorded as judged; a resume reads them (a diverged path still inf)."""
    from types import SimpleNamespace
    from fdc_jax.studies.stages import Stages
    calls = []

    def ev(theta, paths):  # (sets, paths) metrics: ratio = path value x set index; set 1 diverges on path 0
        calls.append(paths)
        r = np.outer(np.arange(1, len(theta) + 1), paths)
        return SimpleNamespace(qd_ratio_max=r, qdd_ratio_max=0.5 * r, diverged=(r == 2 * paths[0]) & (r > 0))
    named = {"a": {"f_cut": 300.0, "b0": 50.0, "a": 0.04}, "b": {"f_cut": 400.0, "b0": 40.0, "a": 0.05}}
    sets_of = {"training": np.array([1.0, 0.5]), "held-out wrist": np.array([0.8, 1.2, 0.3])}
    first = pt.judged_tails(ev, named, sets_of, 0.5, 0.97, Stages(tmp_path, {"k": 1}, resume=False))
    again = pt.judged_tails(ev, named, sets_of, 0.5, 0.97, Stages(tmp_path, {"k": 1}, resume=True))
    assert len(calls) == 2 and first == again and len(first) == 4
    assert first[1]["gains"] == "b" and first[1]["q100"] == np.inf  # set b, training: path 0 diverged


def test_study_paths_draw_a_subset_of_kinds_as_the_whole():
    from fdc_jax.studies.path_sets import study_paths  # the package's, which studies/compare_tuners.py runs on
    cfg = {"seed": 3, "duration": 0.2, "n_train": 2, "nonsingular_train": 1, "holdout_per_kind": 2,
           "holdout_nonsingular": 1, "payload_kg": [0.0, 3.0]}
    whole, sub = study_paths(cfg), study_paths(cfg, kinds=("elbow",), nonsingular_holdout=False)
    assert list(sub["holdout"]) == ["elbow"] and sub["holdout_nonsingular"] is None
    assert whole["train_b"].t.shape[0] == 3 and whole["holdout_nonsingular"][0].t.shape[0] == 1
    for x, y in zip(whole["holdout"]["elbow"][0], sub["holdout"]["elbow"][0]):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    np.testing.assert_array_equal(np.asarray(whole["holdout"]["elbow"][1]), np.asarray(sub["holdout"]["elbow"][1]))
    kg = np.asarray(whole["train"][1])
    assert kg.shape == (3,) and np.all((kg >= 0) & (kg <= 3))
    assert whole["gradient_b"] is whole["train_b"]  # no gradient_paths: the gradient tuner's are the training paths
    more = study_paths({**cfg, "gradient_paths": 6}, kinds=(), nonsingular_holdout=False)
    assert more["gradient_b"].t.shape[0] == 6  # 3 more: 2 crossings and 1 figure-eight, the training mix
    for x, y in zip(more["gradient_b"], whole["train_b"]):
        np.testing.assert_array_equal(np.asarray(x)[:3], np.asarray(y))
    assert not np.array_equal(np.asarray(more["gradient_b"].q0[3]), np.asarray(whole["train_b"].q0[0]))


def test_bad_kinds_exit_2_before_compute(driver, tmp_path, capsys):
    from testlib import REPO
    cfg = str(REPO / "studies" / "configs" / "compare_tuners_nric_payload.toml")
    picks = str(REPO / "studies" / "results" / "compare_tuners_nric_payload" / "picks.json")
    for argv, msg in ([["--kinds", "knee"], "--kinds must name"], [["--picks", str(tmp_path / "no.json")], "no such file"]):
        with pytest.raises(SystemExit) as e:
            driver.main(["--config", cfg, "--picks", picks, "--out", str(tmp_path / "o")] + argv)
        assert e.value.code == 2 and msg in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
