"""The front comparison's contestants and config overrides (fast): KEY=VALUE items read as TOML values of
their settings' types, variants of ours named `sweep+local:KEY=VALUE,...` checked before any run, and two
variants in one run each running with its own settings (on the analytic problem of test_compare_fronts)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fdc_jax.studies import compare_fronts as cf
from fdc_jax.studies import front_contestants as fc
from fdc_jax.studies.overrides import parse_overrides

from test_compare_fronts import PATHS, _bench

ROOT = Path(__file__).resolve().parents[2]
KINDS = {"n": int, "x": float, "seeds": list, "on": bool, "plant": str}


def test_overrides_read_toml_values_of_their_type():
    got = parse_overrides(["n=4242", "x=3", "seeds=[10, 11, 12]", "on=true", "plant= real ", "n=7"], KINDS)
    assert got == {"n": 7, "x": 3.0, "seeds": [10, 11, 12], "on": True, "plant": "real"}  # later items win
    assert isinstance(got["x"], float)


@pytest.mark.parametrize("item, words", [
    ("nope=1", "--set 'nope=1': expected NAME=VALUE with NAME one of n, on, plant, seeds, x"),
    ("n", "--set 'n': expected NAME=VALUE"), ("n=1.5", "--set n: '1.5' is not a whole number"),
    ("n=true", "--set n: 'true' is not a whole number"), ("x=abc", "--set x: 'abc' is not a number"),
    ("seeds=[1,2", "--set seeds: '[1,2' is not a TOML list"), ("seeds=3", "--set seeds: '3' is not a TOML list"),
    ("on=1", "--set on: '1' is not true or false")])
def test_bad_override_is_one_line_naming_it(item, words):
    with pytest.raises(ValueError) as exc:
        parse_overrides([item], KINDS)
    assert str(exc.value).startswith(words) and "\n" not in str(exc.value)


OURS = {"n_sweep": 32, "r0": 0.15, "r1": 0.03, "margin": 0.0, "grad_every": 0, "rho": 10.0}


def test_variants_of_ours_override_only_their_keys():
    assert fc.plan("sweep+local", OURS, 192) == ("ours", OURS)
    assert fc.plan("sweep+local:n_sweep=96", OURS, 192) == ("ours", {**OURS, "n_sweep": 96})
    kind, kw = fc.plan("sweep+local:n_sweep=16,r1=0.06,margin=0.05", OURS, 192)
    assert kw == {**OURS, "n_sweep": 16, "r1": 0.06, "margin": 0.05} and kind == "ours"
    assert fc.plan("optuna_motpe", OURS, 192) == ("optuna", {"kind": "motpe"})
    assert fc.plan("pymoo_nsga2", OURS, 192) == ("pymoo", {})
    assert fc.lead(["optuna_nsga2", "sweep+local:n_sweep=96", "sweep+local"]) == "sweep+local"
    assert fc.lead(["sweep+local:n_sweep=96", "sweep+local:n_sweep=16"]) == "sweep+local:n_sweep=96"


@pytest.mark.parametrize("name, ours, words", [
    ("sweep+local:spam=1", OURS, "contestant 'sweep+local:spam=1': 'spam=1': expected NAME=VALUE with NAME one of"),
    ("sweep+local:n_sweep=1.5", OURS, "contestant 'sweep+local:n_sweep=1.5': n_sweep: '1.5' is not a whole number"),
    ("sweep+local:r1=0.5", OURS, "contestant 'sweep+local:r1=0.5': need 0 < n_sweep <= budget, 0 < r1 <= r0"),
    ("sweep+local:", OURS, "contestant 'sweep+local:': '': expected NAME=VALUE"),
    ("sweep+local", {**OURS, "n_sweep": 500}, "[ours]: need 0 < n_sweep <= budget"),
    ("sweep+local", {**OURS, "spam": 1}, "[ours] key 'spam' is unknown"),
    ("sweep+local", {**OURS, "r0": "big"}, "[ours]: 'big' is not a number"),
    ("sweep+local", {"r0": 0.1, "r1": 0.01}, "contestant 'sweep+local': n_sweep is set neither in [ours]"),
    ("sweep+locale", OURS, "contestant 'sweep+locale' is unknown; known: sweep+local[:KEY=VALUE,...], optuna_nsga2")])
def test_bad_contestant_is_one_line_naming_it(name, ours, words):
    with pytest.raises(ValueError) as exc:
        fc.plan(name, ours, 192)
    assert str(exc.value).startswith(words) and "\n" not in str(exc.value)


def _config(tmp_path, contestants='["sweep+local", "optuna_nsga2"]'):
    path = tmp_path / "c.toml"
    path.write_text(f"budget = 40\nseeds = [0]\nheldout_seed = 1\ncontestants = {contestants}\n"
                    "[ours]\nn_sweep = 8\nr0 = 0.15\nr1 = 0.03\n")
    return path


def test_load_config_applies_set_and_plans_each_contestant(tmp_path):
    cfg, plans = fc.load_config(_config(tmp_path), ["heldout_seed=4242", "seeds=[10, 11, 12]",
                                                    'contestants=["sweep+local", "sweep+local:n_sweep=16"]'])
    assert cfg["heldout_seed"] == 4242 and cfg["seeds"] == [10, 11, 12]
    assert plans == {"sweep+local": ("ours", {"n_sweep": 8, "r0": 0.15, "r1": 0.03}),
                     "sweep+local:n_sweep=16": ("ours", {"n_sweep": 16, "r0": 0.15, "r1": 0.03})}
    for sets, words in ((["ours={}"], "NAME one of budget, contestants, heldout_seed, seeds"),  # tables stay
                        (["seeds=[1.5]"], "seeds must be a non-empty list of whole numbers"),
                        (['contestants=["pymoo_nsga2"]'], "none is ours"),
                        (['contestants=["sweep+local", "sweep+local"]'], "'sweep+local' is listed twice")):
        with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("+", r"\+")):
            fc.load_config(_config(tmp_path), sets)


def test_two_variants_in_one_run_get_their_own_settings(tmp_path):
    _, plans = fc.load_config(_config(tmp_path, '["sweep+local:n_sweep=8", "sweep+local:n_sweep=24,r0=0.3"]'))
    b = _bench()
    a, c = (fc.run_contestant(b, PATHS, 40, 5, plans[n]) for n in plans)
    for tr, n in ((a, 8), (c, 24)):  # each starts with its own sweep: the paper's gains, then Sobol
        np.testing.assert_allclose(tr.u[:n], cf.sobol_with_paper(b, n, 5))
        assert len(tr.u) == 40
    assert not np.allclose(a.u[8:24], cf.sobol_with_paper(b, 24, 5)[8:])  # a's rounds are local, not its sweep


def test_driver_refuses_a_bad_set_with_one_line_and_exit_2(tmp_path):
    out = tmp_path / "o"
    for argv, words in ((["--set", "nope=1"], "expected NAME=VALUE"),
                        (["--set", 'contestants=["sweep+local:n_sweep=x"]'], "n_sweep: 'x' is not a whole number")):
        p = subprocess.run([sys.executable, str(ROOT / "studies" / "compare_fronts.py"), "--out", str(out), *argv],
                           capture_output=True, text=True, cwd=ROOT)
        assert p.returncode == 2 and words in p.stderr and p.stderr.count("\n") == 1, p.stderr
        assert not out.exists()  # refused before any folder or model


def test_population_defaults_to_the_batch_and_sets_the_samplers_calls(tmp_path):
    path = _config(tmp_path)
    path.write_text("batch = 8\n" + path.read_text())
    assert fc.load_config(path)[0]["population"] == 8
    assert fc.load_config(path, ["population=4"])[0]["population"] == 4
    with pytest.raises(ValueError, match="population must be a whole number >= 1, got 0"):
        fc.load_config(path, ["population=0"])
    b = cf.FrontBench(*[getattr(_bench(8), f) for f in ("problem", "judged", "names", "lo", "hi", "batch",
                                                         "_eval", "_grad")], population=4)
    sizes = []
    orig = b._eval
    object.__setattr__(b, "_eval", lambda th, t: sizes.append(len(th["a"])) or orig(th, t))
    tr = cf.run_optuna(b, PATHS, 10, 0, "nsga2")  # asked and evaluated 4 at a time, the last call padded to 4
    assert len(tr.u) == 10 and sizes == [4, 4, 4]
    sizes.clear()
    fc.run_contestant(b, PATHS, 20, 0, ("ours", {"n_sweep": 8, "r0": 0.15, "r1": 0.03}))
    assert sizes == [8, 8, 8]  # ours: the batch


def test_a_resumed_comparison_keeps_the_recorded_runs(tmp_path, monkeypatch):
    """Each run is recorded as it ends; after a kill (a run's record missing) a resume runs only that one
    and takes the others as recorded, measured seconds and NaNs included; another config is refused."""
    from fdc_jax.studies.stages import Stages
    cfg, plans = fc.load_config(_config(tmp_path, '["sweep+local", "optuna_nsga2"]'), ["seeds=[0, 1]"])
    b = _bench()
    first = fc.run_all(b, PATHS, cfg, plans, Stages(tmp_path, cfg, resume=False))
    (tmp_path / "stages" / "run_optuna_nsga2_1.json").unlink()
    calls = []
    monkeypatch.setattr(fc, "run_contestant", lambda *a, f=fc.run_contestant: calls.append(a[-1]) or f(*a))
    again = fc.run_all(b, PATHS, cfg, plans, Stages(tmp_path, cfg, resume=True))
    assert calls == [plans["optuna_nsga2"]] and list(again) == list(first)
    for key in first:  # the recorded runs bit for bit, NaN where a path diverged; the re-run one but its clock
        fields = ("u", "F", "evals") if key == ("optuna_nsga2", 1) else cf.Trace._fields
        for f in fields:
            np.testing.assert_array_equal(getattr(first[key], f), getattr(again[key], f))
    assert np.isnan(first["sweep+local", 0].F).any()
    judge = cf.Judge(b, PATHS)
    F, _ = fc.dense_sweep(judge, 16, 3, Stages(tmp_path, cfg, resume=True))
    judge2 = cf.Judge(b, PATHS)
    F2, _ = fc.dense_sweep(judge2, 16, 3, Stages(tmp_path, cfg, resume=True))  # read back into the cache
    np.testing.assert_array_equal(F, F2)
    np.testing.assert_array_equal(judge.points(), judge2.points())
    with pytest.raises(ValueError, match="another config"):
        fc.run_all(b, PATHS, {**cfg, "budget": 48}, plans, Stages(tmp_path, {**cfg, "budget": 48}, resume=True))


def _curves(rows):
    import pandas as pd
    out = []
    for name, seed, secs, hvs in rows:
        for k, (t, hv) in enumerate(zip(secs, hvs)):
            out.append({"contestant": name, "seed": seed, "checkpoint": k, "evals": 8 * (k + 1), "seconds": t,
                        "hv_ratio": hv, "hv_ratio_dense": hv, "igd_plus": 1 - hv})
    return pd.DataFrame(out)


def test_pick_takes_the_variant_of_least_worst_seed_time_ratio():
    nsga = [("pymoo_nsga2", s, [5.0, 10.0, 20.0], [0.9, 0.98, 0.995]) for s in (0, 1)]
    steady = [("sweep+local", s, [1.0, 2.0, 3.0], [0.9, 0.991, 0.992]) for s in (0, 1)]  # 2 / 20 in both seeds
    lucky = [("sweep+local:r0=0.3", 0, [0.5, 1.0, 1.5], [0.995, 0.995, 0.995]),  # 0.5 / 20 in seed 0,
             ("sweep+local:r0=0.3", 1, [0.5, 1.0, 1.5], [0.9, 0.95, 0.97])]  # never in seed 1
    assert fc.pick(_curves(nsga + steady + lucky)) == "sweep+local"
    short = [("sweep+local:r1=0.01", s, [1.0, 2.0, 3.0], [0.9, 0.95, 0.985]) for s in (0, 1)]
    assert fc.pick(_curves(nsga + lucky + short)) == "sweep+local:r1=0.01"  # none reaches: the best mean at the end
    with pytest.raises(ValueError, match="NSGA-II"):
        fc.pick(_curves(steady))


def test_runs_are_keyed_by_what_they_see_and_judged_again_on_other_paths(tmp_path, monkeypatch):
    from fdc_jax.studies.stages import Stages
    cfg, plans = fc.load_config(_config(tmp_path, '["sweep+local"]'))
    other = {**cfg, "heldout_seed": 99, "n_heldout": 3, "dense_n": 4, "judge_every": 2}  # judging only
    assert fc.run_settings(other) == fc.run_settings(cfg)
    assert fc.run_settings({**cfg, "train_seed": 1}) != fc.run_settings(cfg)
    b = _bench()
    first = fc.run_all(b, PATHS, cfg, plans, Stages(tmp_path, fc.run_settings(cfg), False, folder="runs"))
    monkeypatch.setattr(fc, "run_contestant", lambda *a: pytest.fail("a recorded run was run again"))
    again = fc.run_all(b, PATHS, other, plans, Stages(tmp_path, fc.run_settings(other), True, folder="runs"))
    np.testing.assert_array_equal(first["sweep+local", 0].u, again["sweep+local", 0].u)
