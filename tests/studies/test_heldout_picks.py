"""studies/heldout_picks.py: the picks of studies sharing one held-out set, each gain set once, on
the bar against the paper's gains; studies of another held-out set refused."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from fdc_jax.studies import heldout_picks as picks_lib
from testlib import load_study

CFG = {"seed": 0, "nric": True, "payload_kg": [0.0, 3.0], "duration": 4.0, "n_train": 56, "holdout_per_kind": 200,
       "governor": "clip", "margin": 0.95}
REF = "paper (study controller)"


@pytest.fixture(scope="module")
def hp():
    return load_study("heldout_picks")


def _folder(path, rows, **cfg):
    path.mkdir(parents=True)
    (path / "picks.json").write_text(json.dumps({"config": {**CFG, **cfg}}))
    pd.DataFrame([{"scale": 0.5, **r} for r in rows]).to_csv(path / "results.csv", index=False)


def _row(method, inside, err, f_cut=300.0, b0=50.0, a=0.04):
    return {"method": method, "f_cut": f_cut, "b0": b0, "a": a, "inside_all": inside, "err_mm_all": err}


def test_distinct_picks_against_the_reference(hp, tmp_path):
    ref = _row(REF, 0.99, 20.0)
    _folder(tmp_path / "plain", [ref, _row("paper (JD+CFS)", 0.7, 18.0), _row("sobol", 1.0, 19.0, f_cut=400.0),
                                 _row("gradient", 0.95, 18.0, f_cut=500.0)])
    # a tail-J study beside it: the same Sobol pick again, CMA-ES returning the paper's gains
    _folder(tmp_path / "runs" / "tail", [ref, _row("sobol", 1.0, 19.0, f_cut=400.0), _row("optuna_cmaes", 0.99, 20.0),
                                         _row("gradient", 0.99, 19.9, b0=60.0)], tail_fraction=0.5, tuner_seed=1)
    out = tmp_path / "out"
    assert hp.main([str(tmp_path / "plain"), str(tmp_path / "runs"), "--out", str(out)]) == 0
    sets = pd.read_csv(out / "picks.csv")
    assert len(sets) == 4  # sobol's set once, the paper's gains once
    sobol = sets[sets.f_cut == 400.0].iloc[0]
    assert sobol.beats_reference and sobol.tuners == 2 and "sobol (tail J, seed 1)" in sobol.returned_by
    assert not sets[sets.f_cut == 500.0].iloc[0].beats_reference  # more accurate, fewer inside
    assert bool(sets[sets.is_reference].iloc[0].returned_by == "optuna_cmaes (tail J, seed 1)")
    assert sets[(sets.b0 == 60.0)].iloc[0].beats_reference  # lower error at an equal fraction inside
    md = (out / "summary.md").read_text()
    assert "2 distinct gain sets meet the bar" in md and (out / "picks.png").stat().st_size > 10_000


def test_another_held_out_set_is_refused(hp, tmp_path, capsys):
    _folder(tmp_path / "a", [_row(REF, 0.99, 20.0), _row("sobol", 1.0, 19.0)])
    _folder(tmp_path / "b", [_row(REF, 0.99, 20.0), _row("sobol", 1.0, 19.0)], seed=1)
    assert hp.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "o")]) == 2
    assert "differs in seed" in capsys.readouterr().err
    _folder(tmp_path / "c", [_row(REF, 0.98, 20.0), _row("sobol", 1.0, 19.0)])  # same keys, other outcome
    assert hp.main([str(tmp_path / "a"), str(tmp_path / "c"), "--out", str(tmp_path / "o")]) == 2
    assert "not the same held-out set" in capsys.readouterr().err
    assert hp.main([str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")]) == 2


def test_the_objective_kinds(hp):
    assert picks_lib.j_kind({}) == "J" and picks_lib.j_kind({"tail_fraction": 0.5}) == "tail J"
    assert picks_lib.j_kind({"tail_fraction": 0.5, "descent": "common"}) == "tail J, common descent"
