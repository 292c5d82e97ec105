"""The study's pieces that need no rollout: the design around the derived gains, the pick rule, the
budget arithmetic, the stage records, and the any-arm path family's speeds and ranges."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fdc_jax.studies.budget import gradient_budget, step_cost, sweep_row_steps
from fdc_jax.studies.stages import Stages
from fdc_jax.studies.study import design, pick
from fdc_jax.studies.study_settings import make_settings


def test_design_is_the_derived_gains_then_a_box_around_them():
    c = np.log([300.0, 50.0, 0.04])
    s = make_settings(n_sweep=64, span=10.0)
    th = design(c, s)
    assert th.shape == (65, 3) and np.array_equal(th[0], c)
    assert np.all(np.abs(th[1:] - c) <= np.log(10.0) + 1e-12)
    assert np.all(th[1:].max(0) - th[1:].min(0) > 1.5 * np.log(10.0))  # the box is filled, not a corner
    assert np.array_equal(design(c, s), th)  # deterministic in the seed
    assert not np.array_equal(design(c, make_settings(n_sweep=64, seed=1)), th)
    k = design(c, make_settings(n_sweep=8, k_span=4.0))
    assert k.shape == (9, 4) and k[0, 3] == 0.0 and np.all(np.abs(k[:, 3]) <= np.log(4.0) + 1e-12)


def test_pick_is_the_feasible_set_of_least_J_else_the_least_excess():
    sweep = {"J": [3.0, 1.0, 2.0, float("nan")], "feasible": [True, False, True, False],
             "worst_excess": [0.0, 0.5, 0.0, 10.0]}
    assert pick(sweep) == 2
    sweep["feasible"] = [False] * 4
    sweep["worst_excess"] = [0.3, 0.2, 0.2, 10.0]
    assert pick(sweep) == 1  # least excess, ties by J


def test_gradient_budget_buys_whole_epochs():
    # the sweep's 16 sets x 8 paths x 2001 samples, steps of 4 paths at 3 rollouts each
    row = sweep_row_steps(16, 8, 2001)
    b = gradient_budget(row, 8, 4, 2001, step_cost())
    assert (b.steps, b.epochs, b.steps_per_epoch) == (10, 5, 2)  # floor(16 * 8 / 12) = 10 steps, 5 epochs of 2
    assert b.row_steps == 3 * 10 * 4 * 2001 <= row
    assert step_cost(2, True, True) == 7
    with pytest.raises(ValueError, match="less than one epoch"):
        gradient_budget(row, 200, 4, 2001, step_cost())


def test_stages_are_keyed_by_their_settings(tmp_path):
    st = Stages(tmp_path, {"a": 1}, resume=False)
    st.put("x y", {"v": [1.0, float("nan")]})
    assert Stages(tmp_path, {"a": 1}, resume=True).get("x y") == {"v": [1.0, None]}  # strict JSON
    with pytest.raises(ValueError, match="another config"):
        Stages(tmp_path, {"a": 2}, resume=True).get("x y")
    assert Stages(tmp_path, {"a": 1}, resume=False).get("x y") is None  # a fresh study forgets them
    assert not list(tmp_path.glob("stages/.*"))  # no temporary file left behind


def test_arm_family_keeps_its_speeds_and_ranges():
    import jax
    jax.config.update("jax_enable_x64", True)
    from fdc_jax.control.limits import load_limits
    from fdc_jax.model.robot import load_robot
    from fdc_jax.studies import arm_paths
    from testlib import REPO
    robot = load_robot(REPO / "models" / "panda.xml")
    limits = load_limits(REPO / "models" / "panda_limits.json", 7)
    lo, hi = arm_paths.joint_ranges(robot)
    rng = np.random.default_rng(0)
    qd_max, qdd_max = np.asarray(limits.qd_max), np.asarray(limits.qdd_max)
    dt = 0.001
    for _ in range(5):
        qs = lo + rng.uniform(size=7) * (hi - lo)
        d = rng.normal(size=7)
        d /= np.linalg.norm(d)
        q, qd, qdd = arm_paths.joint_sweep(qs, d, limits, lo, hi, 1.0, dt)
        assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
        speed = max(np.max(np.abs(qd) / qd_max), np.max(np.abs(qdd) / qdd_max))
        at_range = np.isclose(q, lo, atol=1e-9).any() or np.isclose(q, hi, atol=1e-9).any()
        assert speed <= arm_paths.SPEED * (1 + 1e-3) and (speed > arm_paths.SPEED * 0.99 or at_range)
        np.testing.assert_allclose(q[len(q) // 2], qs, atol=1e-9)  # through the chosen posture at mid-path
        np.testing.assert_allclose(np.gradient(q, dt, axis=0)[1:-1], qd[1:-1], atol=1e-4 * np.max(np.abs(qd)) + 1e-9)
    trajs, names = arm_paths.arm_family(robot, limits, 3, seed=0, stream=1, duration=0.5, dt=0.005)
    again, _ = arm_paths.arm_family(robot, limits, 3, seed=0, stream=1, duration=0.5, dt=0.005)
    assert names == ["sweep-0", "sweep-1", "sweep-2"] and np.array_equal(trajs.p, again.p)
    other, _ = arm_paths.arm_family(robot, limits, 3, seed=0, stream=2, duration=0.5, dt=0.005)
    assert not np.allclose(trajs.p, other.p)
