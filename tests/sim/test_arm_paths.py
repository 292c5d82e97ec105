"""Families of any arm: paths pass through their singular posture, keep the speed fraction of the
limits (checked on the inverse kinematics of the path), are deterministic per seed."""

from __future__ import annotations

import numpy as np
import pytest

from fdc_jax.control.limits import load_limits
from fdc_jax.model import ik
from fdc_jax.model import singularities as sg
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.sim.trajectories import arm_paths as af
from fdc_jax.sim.trajectories.joint_paths import joint_path_kinematics

DT = 0.002  # coarse sampling keeps the test short; the builders take any dt
FRACTION = 0.4
POSE_TOL = 1e-9  # [m] the path's pose at its crossing sample against FK(q*)
PEAK_TOL = 0.03  # relative: finite-difference peaks of the IK joint path against f x limits


@pytest.fixture(scope="module")
def ur5e():
    robot = load_robot(MODELS_DIR / "ur5e.xml")
    return robot, load_limits(MODELS_DIR / "ur5e_limits.json", robot.nv), sg.find_singularities(robot, 96, 0)


@pytest.fixture(scope="module")
def paths(ur5e):
    robot, limits, kinds = ur5e
    return af.arm_families(robot, limits, seed=3, kinds=kinds, duration=2.0, speed_fraction=FRACTION, dt=DT,
                           families=("crossing", "line", "near", "nonsingular"), max_kinds=2)


def test_paths_pass_through_q_star(ur5e, paths):
    robot = ur5e[0]
    singular = [p for p in paths if p.family in ("crossing", "line")]
    assert {p.family for p in singular} == {"crossing", "line"} and len({p.kind for p in singular}) == 2
    for p in singular:
        p_star = joint_path_kinematics(robot, p.q_star[None])[0][0]
        assert np.min(np.linalg.norm(np.asarray(p.traj.p) - p_star, axis=1)) < POSE_TOL, p.name
        assert sg.sigma_min(robot, p.q_star[None])[0] < 1e-9


def test_crossing_keeps_speed_fraction_and_reaches_the_minimum(ur5e, paths):
    robot, limits, _ = ur5e
    for p in (x for x in paths if x.family == "crossing"):
        q, _, _ = ik.ik_along(robot, np.asarray(p.traj.p), np.asarray(p.traj.R), np.asarray(p.traj.q0))
        qd, qdd = np.gradient(q, DT, axis=0), np.gradient(np.gradient(q, DT, axis=0), DT, axis=0)
        rate = np.max(np.abs(qd) / np.asarray(limits.qd_max))
        acc = np.max(np.abs(qdd) / np.asarray(limits.qdd_max))
        assert abs(rate - FRACTION) < PEAK_TOL * FRACTION or rate < FRACTION and acc > FRACTION * (1 - PEAK_TOL), (rate, acc)
        assert acc < FRACTION * (1 + PEAK_TOL) and rate < FRACTION * (1 + PEAK_TOL)
        assert np.min(sg.sigma_min(robot, q)) < 1e-6  # the path reaches the kind's minimum, sigma_min = 0


def test_near_lines_miss_by_the_offset(ur5e, paths):
    robot, _, kinds = ur5e
    by_name = {k.name: k for k in kinds}
    for p in (x for x in paths if x.family == "near"):
        k = by_name[p.kind]
        step = p.q_star - k.q
        assert abs(np.linalg.norm(step) - af.NEAR_OFFSET) < 1e-12
        assert np.linalg.norm(k.normal @ step) > (1 - 1e-9) * af.NEAR_OFFSET  # off along the normal
        assert sg.sigma_min(robot, p.q_star[None])[0] > 1e-4


def test_nonsingular_line_stays_away(ur5e, paths):
    robot = ur5e[0]
    (p,) = [x for x in paths if x.family == "nonsingular"]
    q, _, _ = ik.ik_along(robot, np.asarray(p.traj.p)[::10], np.asarray(p.traj.R)[::10], np.asarray(p.traj.q0))
    assert np.min(sg.sigma_min(robot, q)) > 1e-2


def test_deterministic_per_seed(ur5e, paths):
    robot, limits, kinds = ur5e
    again = af.arm_families(robot, limits, seed=3, kinds=kinds, duration=2.0, speed_fraction=FRACTION, dt=DT,
                            families=("crossing",), max_kinds=1)
    assert np.array_equal(np.asarray(again[0].traj.p), np.asarray(paths[0].traj.p))
    other = af.arm_families(robot, limits, seed=4, kinds=kinds, duration=2.0, speed_fraction=FRACTION, dt=DT,
                            families=("crossing",), max_kinds=1)
    assert not np.array_equal(np.asarray(other[0].traj.p), np.asarray(paths[0].traj.p))


def test_bad_input(ur5e):
    robot, limits, kinds = ur5e
    with pytest.raises(ValueError, match="speed fraction"):
        af.arm_families(robot, limits, kinds=kinds, speed_fraction=1.5)
    with pytest.raises(ValueError, match="families"):
        af.arm_families(robot, limits, kinds=kinds, families=("bogus",))
    with pytest.raises(ValueError, match="joints"):
        af.arm_families(robot, limits.__class__(limits.qd_max[:5], limits.qdd_max[:5]), kinds=kinds)
