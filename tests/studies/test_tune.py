"""Gradient tuning: optax steps lower the loss, gradients are finite and match central differences,
diverged members are masked, the jitted step compiles once, and run_tune writes gains that
round-trip through JSON into `make_gains`."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pandas as pd
import pytest

from fdc_jax.control.gains import Gains, make_gains, paper
from fdc_jax.sim.metrics import Metrics
from fdc_jax.studies.config_reader import parse_study_config
from fdc_jax.studies.sweep import stack_trajectories
from fdc_jax.control.targets import Trajectory
from fdc_jax.studies.gains_file import gains_from_json, gains_to_json
from fdc_jax.studies.tune import make_problem, TuneProblem
from fdc_jax.studies.tune_step import _jitted_step, make_step
from fdc_jax.studies.tune_objective import Multipliers, StepAux, combine_terms, common_direction, initial_multipliers
from fdc_jax.studies.tune import WARMUP_FRACTION, _optimizer
from fdc_jax.studies.config import config_hash
from fdc_jax.studies.tune_run import data_order, gradient_step_cost, run_tune
from testlib import wrist_line

_FD_STEP = 1e-4  # central-difference step on log f_cut
_FD_TOLERANCE = 1e-6  # relative (observed: < 1e-8)

# Two mildly violating training paths (peak |qd_5| ~ 1.05 x its limit), one held-out path.
TUNE = {
    "study": {"name": "tiny", "duration": 0.1, "mode": "JD+CFS"},
    "base": {"f_cut": 60.0},
    "tune": {"params": ["f_cut", "b0", "a"], "epochs": 2, "batch_size": 2, "chunk": 20, "learning_rate": 0.05,
             "constraint": "penalty", "penalty": 10.0, "pos_ref_mm": 1.0, "rot_ref_deg": 1.0},
    "train": {"builtin": ["wrist"]},  # replaced by TRAIN in these tests
    "holdout": {"builtin": ["elbow"]},
}


def train_set():
    return {"a": wrist_line(q5_end_deg=-80.0), "b": wrist_line(q5_end_deg=-81.0)}


@pytest.fixture(scope="module")
def setup():
    """The tiny problem, its jitted step (one compile shared by the tests) and the inputs."""
    cfg = parse_study_config(TUNE)
    problem = make_problem(cfg)
    opt = optax.adam(cfg.tune.learning_rate)
    step = make_step(problem, opt)
    trajs = jax.tree_util.tree_map(jnp.asarray, stack_trajectories(train_set(), cfg.study.dt, np.float64))
    mult = initial_multipliers(cfg)  # fixed penalty 10 / s
    refs = jnp.ones(2, np.float64)
    return problem, opt, step, trajs, mult, refs


def test_steps_reduce_loss_with_finite_gradients(setup):
    problem, opt, step, trajs, mult, refs = setup
    theta = problem.theta0()
    state = opt.init(theta)
    losses, programs = [], _jitted_step._cache_size()
    for _ in range(4):
        theta, state, loss, aux, grads, ok = step(theta, state, mult, trajs, refs)
        assert bool(ok) and all(np.isfinite(float(g)) for g in grads.values())
        assert int(aux.n_diverged) == 0
        losses.append(float(loss))
    assert losses[-1] < losses[0], losses
    assert float(aux.violation.sum()) > 0  # the constraint term is active
    assert _jitted_step._cache_size() <= programs + 1  # multipliers and parameters are traced: no recompile


def test_gradient_matches_central_differences(setup):
    """d L / d log p for p = f_cut, b0, a against central differences of the same jitted loss."""
    problem, opt, step, trajs, mult, refs = setup
    theta = problem.theta0()
    state = opt.init(theta)
    _, _, _, _, grads, _ = step(theta, state, mult, trajs, refs)
    programs = _jitted_step._cache_size()
    scale = max(abs(float(g)) for g in grads.values())
    for k in theta:
        def loss_at(dx):
            return float(step({**theta, k: theta[k] + dx}, state, mult, trajs, refs)[2])

        fd = (loss_at(_FD_STEP) - loss_at(-_FD_STEP)) / (2 * _FD_STEP)
        assert abs(float(grads[k])) > 1e-5, k  # each parameter matters on this path
        np.testing.assert_allclose(float(grads[k]), fd, rtol=_FD_TOLERANCE, atol=1e-5 * scale, err_msg=k)
    assert _jitted_step._cache_size() == programs


class _FakeProblem(TuneProblem):
    """Metrics in closed form, x = f_cut: pos = x, rot = 2x, peak qd ratio 1 + x^2; the member with
    t = 1 diverged, its metrics and their gradients NaN."""

    def member_metrics(self, theta, traj, *args, **kw):
        x, bad = jnp.exp(theta["f_cut"]), traj.t > 0.5
        e = jnp.where(bad, jnp.nan, 1.0)
        zero, six = jnp.zeros(()), jnp.zeros(6)
        fields = {f: zero for f in Metrics._fields}
        return Metrics(**{**fields, "pos_err_rms_mm": x**e, "rot_err_rms_deg": 2 * x**e, "qd_ratio": six,
                          "qdd_ratio": six, "qd_ratio_max": 1.0 + x ** (2 * e), "diverged": bad})


def test_diverged_members_are_masked(setup):
    problem = setup[0]
    fake = _FakeProblem(**{f: getattr(problem, f) for f in problem.__dataclass_fields__})
    theta = {"f_cut": jnp.log(jnp.asarray(2.0))}
    flags = Trajectory(*(jnp.array([0.0, 1.0]),) * 8)
    mult = Multipliers(jnp.array([1.0, 0.0]), jnp.asarray(0.0))
    (loss, aux), grads = fake.value_and_grad(theta, flags, mult, jnp.ones(2))
    assert float(loss) == pytest.approx(2 + 4 + 4)  # member 0 only: pos 2 + rot 4 + qd peak excess 4
    assert int(aux.n_diverged) == 1
    assert float(grads["f_cut"]) == pytest.approx(2 + 4 + 8)  # d/dlog x of (3x + x^2) at x = 2
    assert float(fake.objective(theta, flags, mult, jnp.ones(2))[0]) == pytest.approx(10.0)


def test_tail_term_through_the_problem_and_the_config(setup):
    """tune.tail_fraction / tail_target reach the problem with the penalty as the weight, are
    hashed only when set and checked; on the closed-form problem the tail of two members (one
    diverged, ranked last) is member 0's peak ratio 1 + x^2, so L and its gradient gain
    w (1 + x^2 - target) and w 2x^2."""
    cfg = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "tail_fraction": 0.5, "tail_target": 1.5}})
    problem = make_problem(cfg)
    assert problem.tail == (0.5, 1.5, 10.0) and make_problem(parse_study_config(TUNE)).tail == (0.0, 1.0, 0.0)
    default = parse_study_config(TUNE)
    assert "tail_fraction" not in default.to_dict()["tune"] and config_hash(cfg) != config_hash(default)
    for bad in ({"tail_fraction": 1.5}, {"tail_fraction": -0.1}, {"tail_target": 0.0}):
        with pytest.raises(ValueError, match="tune.tail_"):
            parse_study_config({**TUNE, "tune": {**TUNE["tune"], **bad}})
    fields = {f: getattr(setup[0], f) for f in setup[0].__dataclass_fields__}
    fake = _FakeProblem(**{**fields, "tail_fraction": 0.5, "tail_target": 1.5, "tail_weight": 10.0})
    theta = {"f_cut": jnp.log(jnp.asarray(2.0))}
    flags = Trajectory(*(jnp.array([0.0, 1.0]),) * 8)
    mult = Multipliers(jnp.array([1.0, 0.0]), jnp.asarray(0.0))
    (loss, _), grads = fake.value_and_grad(theta, flags, mult, jnp.ones(2))
    assert float(loss) == pytest.approx(10.0 + 10.0 * (5.0 - 1.5))
    assert float(grads["f_cut"]) == pytest.approx(14.0 + 10.0 * 8.0)


def test_log_tracking_counts_relative_change(setup):
    problem = setup[0]
    fields = {f: getattr(problem, f) for f in problem.__dataclass_fields__}
    fake = _FakeProblem(**{**fields, "tracking": "log"})
    theta = {"f_cut": jnp.log(jnp.asarray(2.0))}
    flags = Trajectory(*(jnp.array([0.0, 1.0]),) * 8)
    mult = Multipliers(jnp.array([1.0, 0.0]), jnp.asarray(0.0))
    (loss, _), grads = fake.value_and_grad(theta, flags, mult, jnp.ones(2))
    assert float(loss) == pytest.approx(np.log(2.0) + np.log(4.0) + 4)  # log pos + log rot + qd excess
    assert float(grads["f_cut"]) == pytest.approx(1 + 1 + 8)  # d/dlog x of log x + log 2x + x^2
    assert parse_study_config({**TUNE, "tune": {**TUNE["tune"], "tracking": "log"}}).tune.tracking == "log"
    with pytest.raises(ValueError, match="key 'tune.tracking'"):
        parse_study_config({**TUNE, "tune": {**TUNE["tune"], "tracking": "square"}})


class _BowlProblem(TuneProblem):
    """Metrics in closed form, x = f_cut: pos = x + 1/x (least at x = 1), rot = 0, no excess; the
    member with t = 1 diverges where x < 1.5."""

    def member_metrics(self, theta, traj, *args, **kw):
        x = jnp.exp(theta["f_cut"])
        zero, six = jnp.zeros(()), jnp.zeros(6)
        fields = {f: zero for f in Metrics._fields}
        return Metrics(**{**fields, "pos_err_rms_mm": x + 1 / x, "qd_ratio": six, "qdd_ratio": six,
                          "diverged": (traj.t > 0.5) & (x < 1.5)})


@pytest.mark.parametrize("lr, flags, taken", [
    (0.05, (0.0, 0.0), 1.0),   # a small descent step: taken whole
    (-0.05, (0.0, 0.0), 0.0),  # uphill (gradient ascent): refused, theta stays
    (1.0, (0.0, 0.0), 0.5),    # the whole step overshoots the bowl's floor (L 2.69 > 2.5), half lands at 2.003
    (0.3, (0.0, 1.0), 0.5),    # the whole step would lower the loss of the member left, but diverges the other
])
def test_line_search_takes_the_best_fraction_or_none(setup, lr, flags, taken):
    """tune.line_search: from x = 2 (L = 2.5, dL/dlog x = 1.5) plain SGD steps of size lr, tried at 1
    and 1/2; the step taken is the best fraction that lowers L with no new diverged member."""
    fields = {f: getattr(setup[0], f) for f in setup[0].__dataclass_fields__}
    bowl = _BowlProblem(**{**fields, "line_search": 2})
    opt = optax.sgd(lr)
    theta = {"f_cut": jnp.log(jnp.asarray(2.0))}
    mult = Multipliers(jnp.zeros(2), jnp.asarray(0.0))
    trajs = Trajectory(*(jnp.array(flags),) * 8)
    new, _, loss, aux, grads, ok = make_step(bowl, opt)(theta, opt.init(theta), mult, trajs, jnp.ones(2))
    assert bool(ok) and float(loss) == pytest.approx(2.5) and float(grads["f_cut"]) == pytest.approx(1.5)
    assert float(aux.step_taken) == taken
    np.testing.assert_allclose(float(new["f_cut"]), float(theta["f_cut"]) - taken * lr * 1.5, rtol=1e-12)
    if taken:
        assert float(bowl.objective(new, trajs, mult, jnp.ones(2))[0]) < 2.5
    # without the line search the same step is taken whole, whatever it does to L
    plain, *_ = make_step(_BowlProblem(**{**fields, "line_search": 0}), opt)(theta, opt.init(theta), mult, trajs,
                                                                             jnp.ones(2))
    np.testing.assert_allclose(float(plain["f_cut"]), float(theta["f_cut"]) - lr * 1.5, rtol=1e-12)


def test_line_search_never_raises_the_batch_loss_of_real_rollouts(setup):
    """On the tiny problem's rollouts with adam steps of 1 in log-gains (a factor e): every step
    either lowers L on its batch or leaves theta where it was. (The batch and the multipliers stay
    the same, so each step's incoming loss is the last step's outcome.)"""
    import dataclasses
    problem, _, _, trajs, mult, refs = setup
    ls = dataclasses.replace(problem, line_search=2)
    opt = optax.adam(1.0)
    step = make_step(ls, opt)
    theta = ls.theta0()
    state = opt.init(theta)
    losses, taken, thetas = [], [], []
    for _ in range(4):
        thetas.append(theta)
        theta, state, loss, aux, _, ok = step(theta, state, mult, trajs, refs)
        assert bool(ok) and float(aux.step_taken) in (0.0, 0.5, 1.0)
        losses.append(float(loss))
        taken.append(float(aux.step_taken))
    for i in range(3):
        if taken[i]:
            assert losses[i + 1] < losses[i], (losses, taken)
        else:
            assert losses[i + 1] == losses[i] and all(float(thetas[i + 1][k]) == float(thetas[i][k]) for k in theta)
    assert any(taken[:3]), taken  # it does move


class _CliffProblem(_BowlProblem):
    """pos = sqrt(x - 2): at x = 2 its value is 0 and its derivative infinite."""

    def member_metrics(self, theta, traj, *args, **kw):
        m = super().member_metrics(theta, traj)
        return m._replace(pos_err_rms_mm=jnp.sqrt(jnp.exp(theta["f_cut"]) - 2.0), diverged=jnp.zeros((), bool))


@pytest.mark.parametrize("k", [0, 2])
def test_a_step_with_a_non_finite_gradient_leaves_theta(setup, k):
    fields = {f: getattr(setup[0], f) for f in setup[0].__dataclass_fields__}
    cliff = _CliffProblem(**{**fields, "line_search": k})
    opt = optax.sgd(0.1)
    theta = {"f_cut": jnp.log(jnp.asarray(2.0))}
    trajs = Trajectory(*(jnp.array([0.0, 0.0]),) * 8)
    new, _, _, aux, grads, ok = make_step(cliff, opt)(theta, opt.init(theta), Multipliers(jnp.zeros(2), jnp.asarray(0.0)),
                                                      trajs, jnp.ones(2))
    assert not bool(ok) and not np.isfinite(float(grads["f_cut"])) and float(aux.step_taken) == 0.0
    assert float(new["f_cut"]) == float(theta["f_cut"])


class _ShiftedBowl(_BowlProblem):
    """pos = x / c + c / x with c = 1 + t per member: each member's floor at x = c."""

    def member_metrics(self, theta, traj, *args, **kw):
        x, c = jnp.exp(theta["f_cut"]), 1.0 + traj.t
        return super().member_metrics(theta, traj)._replace(pos_err_rms_mm=x / c + c / x, diverged=jnp.zeros((), bool))


@pytest.mark.parametrize("check_t, taken", [
    (0.0, 1.0),  # the check paths share the batch's floor (x = 1): the step down from x = 2 is taken
    (2.0, 0.0),  # their floor is at x = 3: the same step raises L on them and is refused
])
def test_line_search_on_the_next_paths_takes_only_steps_that_carry_over(setup, check_t, taken):
    """tune.line_search_paths = "next": the trials and the start are judged on the check paths, not on
    the batch the gradient came from (on which the step lowers L in both cases)."""
    fields = {f: getattr(setup[0], f) for f in setup[0].__dataclass_fields__}
    held = _ShiftedBowl(**{**fields, "line_search": 2, "line_search_paths": "next"})
    opt = optax.sgd(0.2)
    theta = {"f_cut": jnp.log(jnp.asarray(2.0))}
    mult = Multipliers(jnp.zeros(2), jnp.asarray(0.0))
    batch, check = Trajectory(*(jnp.zeros(2),) * 8), Trajectory(*(jnp.full(2, check_t),) * 8)
    step = make_step(held, opt)
    new, _, loss, aux, grads, ok = step(theta, opt.init(theta), mult, batch, jnp.ones(2), None, (check, mult, None))
    assert bool(ok) and float(loss) == pytest.approx(2.5) and float(aux.step_taken) == taken
    np.testing.assert_allclose(float(new["f_cut"]), float(theta["f_cut"]) - taken * 0.2 * 1.5, rtol=1e-12)
    same, *_ = make_step(dataclasses.replace(held, line_search_paths="batch"), opt)(
        theta, opt.init(theta), mult, batch, jnp.ones(2))
    assert float(same["f_cut"]) < float(theta["f_cut"])  # judged on its own batch it always steps
    with pytest.raises(ValueError, match="needs the check batch"):
        step(theta, opt.init(theta), mult, batch, jnp.ones(2))


class _LeakyBowl(_BowlProblem):
    """The bowl, and the member with t = 1 outside its qd limit where x > 0.6 (peak ratio x / 0.6)."""

    def member_metrics(self, theta, traj, *args, **kw):
        m = super().member_metrics(theta, traj)
        x = jnp.exp(theta["f_cut"])
        return m._replace(qd_ratio_max=jnp.where(traj.t > 0.5, x / 0.6, 0.0), diverged=jnp.zeros((), bool))


@pytest.mark.parametrize("paths", ["batch", "next"])
@pytest.mark.parametrize("keep, taken", [(False, 1.0), (True, 0.5)])
def test_line_search_keep_inside_refuses_a_trial_that_takes_a_path_out(setup, paths, keep, taken):
    """From x = 0.5 (L = 2.5, no penalty weight) sgd's whole step lands at x = 0.675, L 2.16, with the
    second member at 1.125 x its limit; the half step at 0.581 keeps it inside (0.968), L 2.30.
    tune.line_search_keep_inside takes the half step; without it the whole one is taken."""
    fields = {f: getattr(setup[0], f) for f in setup[0].__dataclass_fields__}
    leaky = _LeakyBowl(**{**fields, "line_search": 2, "line_search_paths": paths, "line_search_keep_inside": keep})
    opt = optax.sgd(0.2)
    theta = {"f_cut": jnp.log(jnp.asarray(0.5))}
    mult = Multipliers(jnp.zeros(2), jnp.asarray(0.0))
    trajs = Trajectory(*(jnp.array([0.0, 1.0]),) * 8)
    check = (trajs, mult, None) if paths == "next" else None
    new, _, loss, aux, _, ok = make_step(leaky, opt)(theta, opt.init(theta), mult, trajs, jnp.ones(2), None, check)
    assert bool(ok) and float(loss) == pytest.approx(2.5) and float(aux.step_taken) == taken
    m = leaky.member_metrics(new, Trajectory(*(jnp.ones(()),) * 8))
    assert (float(m.qd_ratio_max) <= 1.0) == keep


def test_line_search_paths_is_read_checked_and_hashed_only_when_set(tmp_path):
    default = parse_study_config(TUNE)
    cfg = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "line_search": 1, "line_search_paths": "next"}})
    assert default.tune.line_search_paths == "batch" and make_problem(cfg).line_search_paths == "next"
    assert "line_search_paths" not in default.to_dict()["tune"]
    assert config_hash(cfg) != config_hash(parse_study_config({**TUNE, "tune": {**TUNE["tune"], "line_search": 1}}))
    keep = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "line_search": 1, "line_search_keep_inside": True}})
    assert not default.tune.line_search_keep_inside and make_problem(keep).line_search_keep_inside
    assert "line_search_keep_inside" not in default.to_dict()["tune"] and config_hash(keep) != config_hash(default)
    for bad in ({"line_search_keep_inside": True}, {"line_search": 1, "line_search_keep_inside": "yes"}):
        with pytest.raises(ValueError, match="tune.line_search_keep_inside"):
            parse_study_config({**TUNE, "tune": {**TUNE["tune"], **bad}})
    with pytest.raises(ValueError, match="tune.line_search_paths.*needs tune.line_search"):
        parse_study_config({**TUNE, "tune": {**TUNE["tune"], "line_search_paths": "next"}})
    with pytest.raises(ValueError, match="tune.line_search_paths"):
        parse_study_config({**TUNE, "tune": {**TUNE["tune"], "line_search": 1, "line_search_paths": "all"}})
    # two training paths in batches of two: no other paths to judge a step on, refused before compute
    with pytest.raises(ValueError, match="needs more training paths than tune.batch_size"):
        run_tune(cfg, tmp_path, progress=False, train=train_set(), holdout={"h": wrist_line(q5_end_deg=-70.0)})


def test_line_search_is_read_and_hashed_only_when_set():
    default = parse_study_config(TUNE)
    cfg = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "line_search": 3}})
    assert default.tune.line_search == 0 and make_problem(cfg).line_search == 3
    assert config_hash(default) != config_hash(cfg)
    assert "line_search" not in default.to_dict()["tune"]  # a run saved before the option resumes
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="tune.line_search"):
            parse_study_config({**TUNE, "tune": {**TUNE["tune"], "line_search": bad}})


def test_data_seed_reorders_the_same_paths_and_is_hashed_only_when_set():
    """tune.data_seed draws the data order (study.seed where it is None): other seeds give other
    batches of the same epochs, each epoch still every path once."""
    base = {**TUNE, "tune": {**TUNE["tune"], "epochs": 3, "batch_size": 4}}
    default = parse_study_config(base)
    same = parse_study_config({**base, "tune": {**base["tune"], "data_seed": 0}})
    other = parse_study_config({**base, "tune": {**base["tune"], "data_seed": 7}})
    order = lambda cfg: [[i.tolist() for i in ep] for ep in data_order(cfg, 10, 4)]
    assert default.tune.data_seed is None and order(default) == order(same)  # study.seed is 0
    assert order(other) != order(default)
    for ep in order(other):  # 10 paths in 3 batches of 4: each path once, the last batch topped up
        flat = sum(ep, [])
        assert len(ep) == 3 and sorted(set(flat)) == list(range(10)) and len(flat) == 12
    assert "data_seed" not in default.to_dict()["tune"] and config_hash(default) != config_hash(other)
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="tune.data_seed"):
            parse_study_config({**base, "tune": {**base["tune"], "data_seed": bad}})


def test_clip_norm_keeps_one_spike_from_steering_the_steps_after_it():
    """tune.clip_norm: adam after one gradient 1000x the others keeps its direction for steps
    (beta2 = 0.999); clipped to the ordinary gradients' norm first, the steps soon follow them."""
    base = {**TUNE, "tune": {**TUNE["tune"], "learning_rate": 0.1}}
    plain = parse_study_config(base)
    clipped = parse_study_config({**base, "tune": {**base["tune"], "clip_norm": 1.0}})
    theta = {"x": jnp.asarray(0.0), "y": jnp.asarray(0.0)}
    grads = [{"x": jnp.asarray(1000.0), "y": jnp.asarray(0.0)}] + [{"x": jnp.asarray(-0.6), "y": jnp.asarray(0.8)}] * 3
    moves = {}
    for name, c in (("plain", plain), ("clipped", clipped)):
        opt = _optimizer(c)
        state, ups = opt.init(theta), []
        for g in grads:
            upd, state = opt.update(g, state, theta)
            ups.append((float(upd["x"]), float(upd["y"])))
        moves[name] = ups
    assert moves["plain"][0] == pytest.approx(moves["clipped"][0])  # adam's first step: lr whatever the scale
    assert all(ux < 0 for ux, _ in moves["plain"][1:])  # x still moves against the spike's gradient
    # clipped, adam's momentum (beta1 = 0.9) carries the spike one step, at a third of the size,
    # and then x follows the ordinary gradients
    assert abs(moves["clipped"][1][0]) < 0.3 * abs(moves["plain"][1][0])
    assert all(ux > 0 for ux, _ in moves["clipped"][2:])
    assert plain.tune.clip_norm is None and "clip_norm" not in plain.to_dict()["tune"]
    assert config_hash(plain) != config_hash(clipped)
    for bad in (0, -1.0, "big"):
        with pytest.raises(ValueError, match="tune.clip_norm"):
            parse_study_config({**base, "tune": {**base["tune"], "clip_norm": bad}})


def test_cosine_schedule_settles_and_exact_saturation_is_the_judged_one():
    """schedule = "cosine": adam's steps shrink to 0 by the run's end (the last iterate settles);
    gradient_saturation = "exact": the gradient flows through the study's own saturation. Both
    leave the hash of a config that does not set them unchanged."""
    default = parse_study_config(TUNE)
    cfg = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "schedule": "cosine",
                                               "gradient_saturation": "exact"}})
    assert make_problem(default).control.saturation == "smooth"  # the surrogate of JD+CFS's "continuous"
    assert make_problem(cfg).control.saturation == default.study.controller().saturation == "continuous"
    n = 10
    theta = {"x": jnp.asarray(0.0)}
    moves = {}
    for name, c in (("constant", default), ("cosine", cfg)):
        opt = _optimizer(c, n)
        state, sizes = opt.init(theta), []
        for _ in range(n):
            upd, state = opt.update({"x": jnp.asarray(1.0)}, state, theta)
            sizes.append(abs(float(upd["x"])))
        moves[name] = sizes
    lr = cfg.tune.learning_rate
    np.testing.assert_allclose(moves["constant"], lr, rtol=1e-6)  # adam on a constant gradient: lr per step
    assert moves["cosine"][0] == pytest.approx(lr) and moves["cosine"][-1] < 0.03 * lr
    assert all(a >= b for a, b in zip(moves["cosine"], moves["cosine"][1:]))
    warm = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "schedule": "warmup_cosine"}})
    opt, n = _optimizer(warm, 50), 50
    state, sizes = opt.init(theta), []
    for _ in range(n):
        upd, state = opt.update({"x": jnp.asarray(1.0)}, state, theta)
        sizes.append(abs(float(upd["x"])))
    k = round(WARMUP_FRACTION * n)  # the step size rises from 0 to lr over k steps, then decays
    assert sizes[0] == 0.0 and sizes[1] == pytest.approx(lr / k) and max(sizes) == pytest.approx(lr)
    assert all(a < b for a, b in zip(sizes[:k], sizes[1:k + 1])) and sizes[-1] < 0.01 * lr
    assert all(a >= b for a, b in zip(sizes[k:], sizes[k + 1:]))
    assert config_hash(parse_study_config({**TUNE, "tune": {**TUNE["tune"], "schedule": "constant",
                                                              "gradient_saturation": "smooth"}})) \
        == config_hash(default) != config_hash(cfg)
    for key in ("schedule", "gradient_saturation"):
        with pytest.raises(ValueError, match=f"key 'tune.{key}'"):
            parse_study_config({**TUNE, "tune": {**TUNE["tune"], key: "sometimes"}})


def test_gains_json_round_trip(tmp_path):
    g = paper().replace(f_cut=jnp.asarray(123.5), b0=jnp.asarray(7.0))
    text = gains_to_json(g, tmp_path / "g.json")
    obj = json.loads(text)
    assert set(obj) == set(Gains.__dataclass_fields__) and isinstance(obj["K"], list) and obj["f_cut"] == 123.5
    for src in (text, tmp_path / "g.json"):
        back = gains_from_json(src)
        for k in obj:
            np.testing.assert_array_equal(np.asarray(getattr(back, k)), np.asarray(getattr(g, k)))
    make_gains(**{k: v for k, v in obj.items()})  # make_gains accepts the file's fields as they are
    with pytest.raises(ValueError, match="missing fields"):
        gains_from_json('{"K": [1, 1, 1, 1, 1, 1]}')
    with pytest.raises(ValueError, match="gain 'a'"):
        gains_from_json(text.replace('"a": 0.04', '"a": -1.0'))


@pytest.fixture(scope="module")
def tuned_dir(tmp_path_factory):
    """One `run_tune` of the tiny problem (two steps, one held-out path), shared by the tests of its files."""
    out = tmp_path_factory.mktemp("tune")
    run_tune(TUNE, out, progress=False, train=train_set(), holdout={"h": wrist_line(q5_end_deg=-70.0)})
    return out


def test_run_tune_writes_gains_history_and_holdout(tuned_dir):
    out = tuned_dir
    tuned = gains_from_json(out / "gains.json")
    hist = pd.read_csv(out / "history.csv")
    assert len(hist) == 2 and np.isfinite(hist[["loss", "grad_log_f_cut", "grad_log_b0"]]).all().all()
    assert hist["f_cut"][0] == pytest.approx(60.0) and float(tuned.f_cut) != pytest.approx(60.0)
    hold = pd.read_csv(out / "holdout.csv")
    assert list(hold["gains"]) == ["base", "tuned"] and {"qd_ratio_max", "time_outside_s", "feasible"} <= set(hold)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 2 and summary["holdout"] == ["h"] and summary["train"] == ["a", "b"]
    assert summary["gradient_step"]["step_s"] > 0 and summary["gains_valid"] is True
    assert (out / "history.png").stat().st_size > 1000


def test_run_tune_judges_each_step_on_the_next_steps_paths(tmp_path, monkeypatch):
    """line_search_paths = "next" in run_tune: step j gets the paths of step j + 1 as its check batch
    (the last step: the first step's), in the run's data order. (What a step does with its check
    batch: test_line_search_on_the_next_paths_takes_only_steps_that_carry_over; the step and the
    judgement are stubbed here, so nothing compiles.)"""
    import fdc_jax.studies.tune_run as tr
    seen = []
    train = {f"p{i}": wrist_line(q5_end_deg=-80.0 - i) for i in range(3)}
    tag = lambda trajs: [float(x) for x in np.asarray(trajs.R)[:, -1].sum((-1, -2))]  # tells the paths apart

    class FakeStep:  # make_step's jitted step: records which paths come as batch and as check
        def lower(self, *args):
            return self

        def compile(self):
            return self

        def memory_analysis(self):
            return None

        def __call__(self, theta, state, mult, trajs, refs, payload=None, check=None):
            seen.append((tag(trajs), tag(check[0])))
            z = jnp.zeros(())
            aux = StepAux(z, jnp.zeros(2), z, jnp.zeros((trajs.t.shape[0], 2)), z)
            return theta, state, z, aux, theta, jnp.array(True)

    monkeypatch.setattr(tr, "make_step", lambda problem, opt: FakeStep())
    monkeypatch.setattr(tr, "_judge", lambda *a, **k: pd.DataFrame(columns=["gains", "diverged"]))
    cfg = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "batch_size": 1, "epochs": 2, "line_search": 1,
                                               "line_search_paths": "next"}})
    run_tune(cfg, tmp_path, progress=False, train=train, holdout={"h": wrist_line(q5_end_deg=-70.0)})
    batches = [b for b, _ in seen]
    assert len(seen) == 6 and len({tuple(b) for b in batches}) == 3  # every path, in 2 epochs of 3 steps
    assert [c for _, c in seen] == batches[1:] + batches[:1]
    assert batches == [tag(jax.tree_util.tree_map(lambda x: x[idx], tr._trajectories(
        cfg.train, train, cfg.study, np.float64)[1])) for epoch in data_order(cfg, 3, 1) for idx in epoch]


def test_run_tune_reruns_are_bit_identical(tuned_dir, tmp_path, monkeypatch):
    """The same config, paths and seed twice: the same gains file, history and held-out rows, bit for bit
    (timing columns aside); the second run reuses the first's traced step (`make_step`)."""
    traces = []
    value_and_grad = TuneProblem.value_and_grad  # called only while the step is traced
    monkeypatch.setattr(TuneProblem, "value_and_grad", lambda self, *a: traces.append(1) or value_and_grad(self, *a))
    run_tune(TUNE, tmp_path, progress=False, train=train_set(), holdout={"h": wrist_line(q5_end_deg=-70.0)})
    assert traces == []
    a, b = tuned_dir, tmp_path
    assert (a / "gains.json").read_text() == (b / "gains.json").read_text()
    for name in ("history.csv", "holdout.csv"):
        x, y = pd.read_csv(a / name), pd.read_csv(b / name)
        timing = [c for c in x.columns if "time" in c or c.endswith("_s")]
        pd.testing.assert_frame_equal(x.drop(columns=timing), y.drop(columns=timing), check_exact=True)


def test_gradient_step_cost_reports_memory_and_time():
    cost = gradient_step_cost(TUNE, repeats=1, train=train_set())
    assert cost["batch"] == 2 and cost["steps_per_trajectory"] == 200 and cost["step_s"] > 0
    assert "temp_size_in_bytes" in cost, sorted(cost)  # the memory a tuning run reports
    assert cost["temp_size_in_bytes"] > 0


@pytest.mark.parametrize("path, value, key", [
    ("tune.params", ["f_cut", "K"], "tune.params"),
    ("tune.params", [], "tune.params"),
    ("tune.margin", 1.0, "tune.margin"),
    ("tune.constraint", "barrier", "tune.constraint"),
    ("tune.chunk", 0, "tune.chunk"),
    ("tune.rho_growth", 0.5, "tune.rho_growth"),
    ("study.mode", "JD", "tune.params"),  # f_cut has no effect without saturation
    ("holdout", None, "holdout"),
])
def test_tune_config_errors(path, value, key):
    cfg = json.loads(json.dumps(TUNE))
    head, last = path.split(".") if "." in path else (None, path)
    if value is None:
        cfg.pop(last)
    else:
        (cfg[head] if head else cfg)[last] = value
    with pytest.raises(ValueError, match=f"key '{key}'"):
        parse_study_config(cfg)


def test_payload_per_path_travels_with_its_path(tmp_path):
    """train.payload_kg: each training path drives the real plant with its own payload, the draw of
    `path_payloads`, in the objective and in the judgement. (`with_payload` against simulate is
    checked in test_compare_tuners.py; here: the pairing of payload and path.)"""
    from fdc_jax.studies.designs import path_payloads
    cfg = json.loads(json.dumps(TUNE))
    cfg["study"].update(nric=True, duration=0.02)
    cfg["tune"].update(epochs=1, chunk=10)
    cfg["train"]["payload_kg"] = [0.0, 3.0]
    cfg["holdout"]["payload_kg"] = [2.0, 2.5]
    parsed = parse_study_config(cfg)
    kg = path_payloads((0.0, 3.0), 2, parsed.train.random_seed)
    assert kg.shape == (2,) and np.all((kg >= 0) & (kg <= 3)) and abs(kg[0] - kg[1]) > 0.1
    np.testing.assert_array_equal(kg, path_payloads((0.0, 3.0), 2, parsed.train.random_seed))  # deterministic
    assert path_payloads(None, 2, 0) is None
    problem = make_problem(parsed)
    trajs = jax.tree_util.tree_map(jnp.asarray, stack_trajectories(train_set(), parsed.study.dt, np.float64))
    flip = jax.tree_util.tree_map(lambda x: x[::-1], trajs)
    theta = problem.theta0()
    f = jax.jit(problem.metrics)
    m = f(theta, trajs, jnp.asarray(kg))
    np.testing.assert_allclose(f(theta, flip, jnp.asarray(kg[::-1])).qdd_ratio_max[::-1], m.qdd_ratio_max,
                               rtol=1e-12)  # the payload goes with its path, wherever the path sits
    swapped = f(theta, trajs, jnp.asarray(kg[::-1]))
    assert not np.allclose(swapped.qdd_ratio_max, m.qdd_ratio_max, rtol=1e-6)  # and reaches the plant
    run_tune(cfg, tmp_path, progress=False, train=train_set(), holdout={"h": wrist_line(q5_end_deg=-70.0)})
    summary = json.loads((tmp_path / "summary.json").read_text())
    np.testing.assert_array_equal(summary["train_payload_kg"], kg)
    hold = pd.read_csv(tmp_path / "holdout.csv")
    assert hold["payload_kg"].between(2.0, 2.5).all()
    assert np.isfinite(pd.read_csv(tmp_path / "history.csv")["grad_log_f_cut"]).all()
    with pytest.raises(ValueError, match="key 'train.payload_kg' needs study.nric"):
        parse_study_config({**cfg, "study": {**cfg["study"], "nric": False}})
    with pytest.raises(ValueError, match="key 'holdout.payload_kg' must be \\[lo, hi\\]"):
        parse_study_config({**cfg, "holdout": {**cfg["holdout"], "payload_kg": [3.0, 1.0]}})


def test_tune_margin_tightens_the_measure_not_the_controller():
    """tune.margin m: the peak ratios are measured against (1 - m) x eq. (3), while the governor
    keeps the limits the gains are deployed with, so the trained controller is the judged one."""
    import dataclasses
    base = {**TUNE, "study": {**TUNE["study"], "governor": "clip"}}
    traj1 = jax.tree_util.tree_map(jnp.asarray, wrist_line(q5_end_deg=-80.0))
    problems = {m: make_problem(parse_study_config({**base, "tune": {**base["tune"], "margin": m}}))
                for m in (0.0, 0.2)}
    theta = problems[0.0].theta0()
    run = lambda p, th: jax.jit(lambda t: p.member_metrics(t, traj1, checkpoint=False))(th)
    m0, m2 = run(problems[0.0], theta), run(problems[0.2], theta)
    assert max(float(m0.qd_ratio_max), float(m0.qdd_ratio_max)) > 0.9  # the governor bites on this path
    np.testing.assert_allclose(float(m2.qd_ratio_max) * 0.8, float(m0.qd_ratio_max), rtol=1e-12)
    np.testing.assert_allclose(float(m2.qdd_ratio_max) * 0.8, float(m0.qdd_ratio_max), rtol=1e-12)
    assert float(m2.pos_err_rms_mm) == float(m0.pos_err_rms_mm)
    # a governor held to the tightened limits moves the arm otherwise: the check above can fail
    tight = dataclasses.replace(problems[0.2], control_limits=problems[0.2].limits)
    assert abs(float(run(tight, theta).pos_err_rms_mm) - float(m0.pos_err_rms_mm)) > 1e-6


def test_common_direction_descends_both_or_neither():
    d = common_direction({"a": jnp.array(3.0), "b": jnp.array(3.0)}, {"a": jnp.array(0.1), "b": jnp.array(-0.1)})
    np.testing.assert_allclose([float(d["a"]), float(d["b"])], [2 ** -0.5, 0.0], atol=1e-15)  # scale-free
    rng = np.random.default_rng(0)
    for _ in range(20):  # -d is a descent direction of both whenever they are not opposite
        gf, gt = rng.normal(size=3), rng.normal(size=3)
        v = np.asarray(jax.flatten_util.ravel_pytree(common_direction({"x": jnp.asarray(gf)}, {"x": jnp.asarray(gt)}))[0])
        assert gf @ v > 0 and gt @ v > 0
        cos = gf @ gt / np.linalg.norm(gf) / np.linalg.norm(gt)
        np.testing.assert_allclose(np.linalg.norm(v), np.sqrt((1 + cos) / 2), rtol=1e-12)  # cos(phi / 2)
    opposite = common_direction({"x": jnp.array([1.0, 2.0])}, {"x": jnp.array([-2.0, -4.0])})
    np.testing.assert_allclose(np.asarray(opposite["x"]), 0.0, atol=1e-15)
    alone = common_direction({"x": jnp.array([3.0, 4.0])}, {"x": jnp.zeros(2)})  # a tail that does not move
    np.testing.assert_allclose(np.asarray(alone["x"]), [0.6, 0.8])


class _TwoGains(TuneProblem):
    """Closed form in x = f_cut, y = b0: tracking pos = x, rot = y; peak qd ratio 0.5 x / y on the
    members with t < 0.5 and 0.5 y / x^2 on the others (below the limits: no excess)."""

    def member_metrics(self, theta, traj, *args, **kw):
        x, y = jnp.exp(theta["f_cut"]), jnp.exp(theta["b0"])
        zero, six = jnp.zeros(()), jnp.zeros(6)
        fields = {f: zero for f in Metrics._fields}
        r = jnp.where(traj.t < 0.5, 0.5 * x / y, 0.5 * y / x ** 2)
        return Metrics(**{**fields, "pos_err_rms_mm": x, "rot_err_rms_deg": y, "qd_ratio": six, "qdd_ratio": six,
                          "qd_ratio_max": r, "diverged": jnp.zeros((), bool)})


@pytest.mark.parametrize("check_t, taken", [
    (0.0, 1.0),  # the check paths are the batch's kind: tracking and tail both fall, the step is taken
    (1.0, 0.0),  # on them a lower x raises the tail (0.5 y / x^2): refused, though L falls there too
])
def test_common_descent_steps_only_where_tracking_and_tail_both_fall(setup, check_t, taken):
    """tune.descent = "common" at x = y = 1: dL/dlog(x, y) = (1, 1), dCVaR/dlog(x, y) = (0.5, -0.5);
    the direction is the mean of their unit vectors, (1/sqrt 2, 0), the tail is no penalty in L, and a
    trial must lower L and not raise the tail CVaR on the paths that judge it."""
    fields = {f: getattr(setup[0], f) for f in setup[0].__dataclass_fields__}
    two = _TwoGains(**{**fields, "params": ("f_cut", "b0"), "tail_fraction": 0.5, "tail_target": 0.1,
                       "tail_weight": 10.0, "descent": "common", "line_search": 1, "line_search_paths": "next"})
    assert two.tail == (0.5, 0.1, 0.0)
    theta = {"f_cut": jnp.zeros(()), "b0": jnp.zeros(())}
    mult = Multipliers(jnp.zeros(2), jnp.asarray(0.0))
    batch, check = Trajectory(*(jnp.zeros(2),) * 8), Trajectory(*(jnp.full(2, check_t),) * 8)
    (loss, aux), d = two.value_and_grad(theta, batch, mult, jnp.ones(2))
    assert float(loss) == pytest.approx(2.0) and float(aux.tail) == pytest.approx(0.5)  # no tail penalty
    np.testing.assert_allclose([float(d["f_cut"]), float(d["b0"])], [2 ** -0.5, 0.0], atol=1e-12)
    opt = optax.sgd(0.2)
    new, _, _, aux, _, ok = make_step(two, opt)(theta, opt.init(theta), mult, batch, jnp.ones(2), None,
                                                (check, mult, None))
    assert bool(ok) and float(aux.step_taken) == taken
    np.testing.assert_allclose(float(new["f_cut"]), -taken * 0.2 * 2 ** -0.5, rtol=1e-12)
    with pytest.raises(ValueError, match="tail_fraction > 0"):
        _TwoGains(**{**fields, "descent": "common"})


def test_common_descent_through_real_rollouts_and_the_config(setup):
    """tune.descent = "common" on the tiny problem: read, checked and hashed only when set; sgd, not
    adam; its direction is the mean of the unit gradients of L and of the tail CVaR, each as jax.grad
    gives it through the rollouts (the two cotangents share one backward pass)."""
    from fdc_jax.sim.metrics import cvar
    from fdc_jax.studies.tune import _per_path
    spec = {**TUNE, "tune": {**TUNE["tune"], "tail_fraction": 0.5, "descent": "common"}}
    cfg = parse_study_config(spec)
    with pytest.raises(ValueError, match="tune.descent"):
        parse_study_config({**TUNE, "tune": {**TUNE["tune"], "descent": "common"}})
    with pytest.raises(ValueError, match="tune.descent"):
        parse_study_config({**spec, "tune": {**spec["tune"], "descent": "both"}})
    tail_only = parse_study_config({**TUNE, "tune": {**TUNE["tune"], "tail_fraction": 0.5}})
    assert "descent" not in tail_only.to_dict()["tune"] and config_hash(cfg) != config_hash(tail_only)
    first = lambda c: float(_optimizer(c).update({"x": jnp.array(0.1)}, _optimizer(c).init({"x": jnp.zeros(())}))[0]["x"])
    assert first(cfg) == pytest.approx(-0.05 * 0.1) and first(tail_only) == pytest.approx(-0.05, rel=1e-6)  # sgd, adam
    problem = make_problem(cfg)
    _, _, _, trajs, mult, refs = setup
    theta = problem.theta0()
    (loss, aux), d = jax.jit(problem.value_and_grad)(theta, trajs, mult, refs)
    joint = dataclasses.replace(problem, descent="joint", tail_weight=0.0)  # L alone, as "common" has it

    @jax.jit
    def both(th):  # jax.jacrev of (L, CVaR): one forward pass through the rollouts, a backward pass for each
        def f(t):
            terms, ok = _per_path(lambda tr, kg: problem.member_terms(t, tr, refs, kg), trajs, None)
            return combine_terms(terms, ok, mult, joint.aggregate, joint.temperature, joint.tail)[0], cvar(terms[:, 3], 0.5)
        return jax.jacrev(f)(th)

    g_f, g_t = both(theta)
    want = common_direction(g_f, g_t)
    for k in theta:
        np.testing.assert_allclose(float(d[k]), float(want[k]), rtol=1e-9, atol=1e-12, err_msg=k)
    assert float(aux.tail) > 0 and np.isfinite(float(loss))
