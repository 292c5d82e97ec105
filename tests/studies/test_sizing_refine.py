"""The refinement of derived gains (`fdc_jax.studies.sizing_refine`, ours): its pick is feasible, its
paths are drawn from a seed of their own (never the check's nor the fit's hidden seed 0), and it is
deterministic. A tiny setting (0.25 s paths, one kind, 4 sets) keeps it to seconds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax import load_robot
from fdc_jax.control.limits import load_limits
from fdc_jax.studies import sizing_refine as sr
from fdc_jax.studies.recommended import recommendation
from fdc_jax.studies.sizing_check import CHECK_SEED, check_gains, scaled_gains

jax.config.update("jax_enable_x64", True)
MODELS = __import__("pathlib").Path(__file__).resolve().parents[2] / "models"
TINY = dict(duration=0.25, speeds=(1.0,), max_kinds=1, n_starts=8)
SETS = sr.factor_sets((0.5, 1.0), (1.0, 16.0), (1.0,))
HIDDEN_SEED = 0  # the seed of studies/sizing_fit.py's paths, which the refinement is judged on


@pytest.fixture(scope="module")
def ur5e():
    robot = load_robot(MODELS / "ur5e.xml", site="tcp", dtype=jnp.float64)
    lim = load_limits(MODELS / "ur5e_limits.json", robot.nv)
    rec = recommendation(lim, robot=robot)
    return robot, lim, rec, sr.refine_paths(robot, lim, **TINY)


def test_the_seeds_are_disjoint(ur5e):
    assert len({sr.REFINE_SEED, CHECK_SEED, HIDDEN_SEED}) == 3
    robot, lim, _, paths = ur5e
    assert paths.info["seed"] == sr.REFINE_SEED
    other = sr.refine_paths(robot, lim, seed=HIDDEN_SEED, **TINY)  # what the hidden seed would draw
    assert not np.allclose(np.asarray(paths.trajs.p), np.asarray(other.trajs.p))


def test_the_pick_is_feasible_and_deterministic(ur5e):
    robot, lim, rec, paths = ur5e
    a = sr.refine(robot, rec.gains, lim, rec.config, paths=paths, sets=SETS)
    b = sr.refine(robot, rec.gains, lim, rec.config, paths=paths, sets=SETS)
    assert a is not None and a["pick"] == b["pick"] and a["gm_err_mm"] == b["gm_err_mm"]
    assert a["factors"] == SETS[a["pick"]] and 1 <= a["feasible"] <= len(SETS)
    again = check_gains(robot, paths, lim, {"pick": scaled_gains(rec.gains, a["factors"])}, rec.config)["pick"]
    assert sr.feasible(again) and again["gm_err_mm"] == pytest.approx(a["gm_err_mm"], rel=1e-12)
    assert a["gm_err_mm"] <= a["rule_gm_err_mm"]  # the rule's own point is among the sets


def test_feasible_rejects_a_path_over_the_limits_or_diverged():
    row = lambda peak, div: {"err_mean_mm": 1.0, "err_max_mm": 1.0, "peak_ratio": peak, "diverged": div}
    assert sr.feasible({"gm_err_mm": 1.0, "paths": {"a": row(0.9, False), "b": row(1.0, False)}})
    assert not sr.feasible({"gm_err_mm": 1.0, "paths": {"a": row(0.9, False), "b": row(1.2, False)}})
    assert not sr.feasible({"gm_err_mm": None, "paths": {"a": row(0.5, True)}})


def test_no_feasible_set_keeps_the_rule(ur5e, monkeypatch):
    robot, lim, rec, paths = ur5e
    monkeypatch.setattr(sr, "feasible", lambda r, peak_max=1.0: False)  # nothing is inside
    assert sr.refine(robot, rec.gains, lim, rec.config, paths=paths, sets=SETS) is None
