"""The paired single-objective tuner comparison (fdc_jax.studies.compare_paired)."""

from __future__ import annotations

import numpy as np
import pytest

from fdc_jax.studies import compare_paired as cp
from fdc_jax.studies.judge import PARAMS
from fdc_jax.studies.samplers import paper_gains


def test_box_is_centred_on_the_paper_gains():
    box = cp.centred_box(1.5)
    g = paper_gains()
    for k in PARAMS:
        lo, hi = box[k]
        assert np.sqrt(lo * hi) == pytest.approx(g[k], rel=1e-12)
        assert hi / lo == pytest.approx(10.0 ** 3, rel=1e-12)
    with pytest.raises(ValueError, match="box_decades"):
        cp.centred_box(0.0)


def _pick(theta, evals=10.0, seconds=1.0, steps=0):
    return cp.Pick(np.asarray(theta, float), 1.0, evals, seconds, 10, steps)


def test_paired_table_differences_and_best_other():
    rng = np.random.default_rng(0)
    paper = rng.normal(5.0, 1.0, (1, 30))
    J = {cp.PAPER_ROW: paper, "a": np.repeat(paper - 0.5, 3, axis=0), "b": paper + rng.normal(0.2, 0.01, (3, 30))}
    inside = {cp.PAPER_ROW: np.ones((1, 30)), "a": np.ones((3, 30)), "b": np.zeros((3, 30))}
    runs = {"a": [_pick(cp.paper_theta())] * 3, "b": [_pick(cp.paper_theta() + 0.1, steps=2)] * 3}
    err = {cp.PAPER_ROW: paper * 0 + 20.0, "a": np.full((3, 30), 19.0), "b": np.full((3, 30), np.nan)}
    rows = {r["contestant"]: r for r in cp.paired_table(J, inside, runs, n_resamples=500, err=err)}
    a, b = rows["a"], rows["b"]
    assert a["dJ_vs_paper"] == pytest.approx((-0.5, -0.5, -0.5), abs=1e-12)  # a constant difference: a point
    assert a["vs_best"] == "b" and b["vs_best"] == "a"  # the best is compared with the runner-up
    assert b["dJ_vs_best"].mean == pytest.approx(0.7, abs=0.01) and b["dJ_vs_best"].lo > 0.6
    assert b["dinside_vs_paper"].mean == pytest.approx(-1.0)
    assert a["returned_paper"] == 3 and b["returned_paper"] == 0
    assert a["derr_vs_paper"].mean == pytest.approx(-1.0) and b["err_mm"] is None  # a diverged path: no interval
    assert "| a |" in cp.markdown(list(rows.values()))


@pytest.mark.slow
def test_every_contestant_starts_at_the_paper_gains_and_keeps_its_budget():
    """On a short horizon: each run's pick is no worse on its training paths than the paper's gains (its
    first trial), the samplers spend exactly the budget, the gradient its steps' measured price, and
    chunked judging equals judging the paths one call each."""
    import jax
    from fdc_jax.studies.judge import tracking_refs
    with jax.enable_x64(True):
        bench = cp.make_single_bench(0.05, 0.0005, 4, 2, cp.centred_box(1.0), 1.0, 100.0, 0.1, tracking="log")
        trajs = cp.path_set(3, 3, 0.05)
        train = jax.tree_util.tree_map(lambda x: x[:2], trajs)
        refs = tracking_refs(bench.metrics(cp.paper_theta()[None], train))
        cp.warm_up(bench, train, refs)
        J0 = float(bench.evaluate(cp.paper_theta()[None], train, refs)[0])
        price = cp.eval_price(bench, train, refs)
        for name in cp.CONTESTANTS:
            p = cp.run_contestant(name, bench, train, refs, 8, 0, price)
            assert p.train_J <= J0 + 1e-12, name
            assert p.train_J == pytest.approx(float(bench.evaluate(p.theta[None], train, refs)[0]), rel=1e-12), name
            if name == "gradient":
                assert p.steps >= 1 and p.trials == p.steps + 1 and p.evals > p.trials
            else:
                assert p.trials == 8 and p.evals == 8
        th = np.vstack([cp.paper_theta(), cp.paper_theta() + 0.3])
        whole = cp.judge_paths(bench, th, trajs, refs)[0]  # 3 paths in chunks of 2, the last padded
        one = np.hstack([cp.judge_paths(bench, th, jax.tree_util.tree_map(lambda x: x[k:k + 1], trajs), refs)[0]
                         for k in range(3)])
        np.testing.assert_allclose(whole, one, rtol=1e-12)
    with pytest.raises(ValueError, match="contestant"):
        cp.run_contestant("nsga2", bench, train, refs, 8, 0, price)


def test_config_check_names_the_field():
    import tomllib
    from testlib import REPO
    good = tomllib.loads((REPO / "studies" / "configs" / "tuners_paired.toml").read_text())
    assert cp.check_config(good) is good
    for change, msg in [({"budget": 1}, "budget"), ({"contestants": ["nsga2"]}, "contestants"),
                        ({"seeds": []}, "seeds"), ({"n_heldout": 0}, "n_heldout")]:
        with pytest.raises(ValueError, match=msg):
            cp.check_config({**good, **change})
    with pytest.raises(ValueError, match="missing keys"):
        cp.check_config({k: v for k, v in good.items() if k != "mu"})


def test_tpe_asks_the_paper_gains_first_when_told():
    """samplers.run_optuna(x0_first=True): TPE's first trial is x0 (here the paper's gains), and not without it."""
    from typing import NamedTuple
    from fdc_jax.studies.samplers import LOG_BOX, run_optuna

    class M(NamedTuple):  # the metrics fields J reads, (N, 1)
        pos_err_rms_mm: np.ndarray
        rot_err_rms_deg: np.ndarray
        qd_ratio_max: np.ndarray
        qdd_ratio_max: np.ndarray
        diverged: np.ndarray

    ev = lambda th, _: M(np.exp(th[:, :1]), np.ones((len(th), 1)), np.zeros((len(th), 1)), np.zeros((len(th), 1)),
                         np.zeros((len(th), 1), bool))
    cfg = {"mu": 1.0, "batch": 4, "n_trials": 8}
    first = run_optuna("tpe", ev, None, (1.0, 1.0), cfg, 0, box=LOG_BOX, x0=paper_gains(), x0_first=True)[0][0]
    plain = run_optuna("tpe", ev, None, (1.0, 1.0), cfg, 0, box=LOG_BOX, x0=paper_gains())[0][0]
    np.testing.assert_allclose(first, cp.paper_theta(), rtol=1e-12)
    assert not np.allclose(plain, cp.paper_theta())
