"""A study's builtin and random paths follow its arm: the Indy7 keeps the paper's paths bit for bit,
the UR5e and the Panda get their own, and no Indy7 posture reaches them."""

from __future__ import annotations

import numpy as np
import pytest

from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.sim.trajectories import random_singular, singular_paths, start_offset, starts_off_path
from fdc_jax.studies.config import TrajectorySpec
from fdc_jax.studies import designs
from fdc_jax.studies.designs import load_trajectories

DT = 0.002
DURATION = 0.5
SPEC = TrajectorySpec(builtin=("wrist", "elbow"), random_n=2, random_seed=5)


def _indy7_paths():
    paths = singular_paths(duration=DURATION, dt=DT)
    batch = random_singular(5, 2, duration=DURATION, dt=DT)
    rand = [np.asarray(batch.q0)[i] for i in range(2)]
    return paths, batch, [np.asarray(paths["wrist"].q0), np.asarray(paths["elbow"].q0), *rand]


@pytest.mark.parametrize("robot", [None, "indy7"])
def test_indy7_keeps_its_paths_bit_for_bit(robot, nominal):
    got = load_trajectories(SPEC, DT, DURATION, None if robot is None else nominal)
    paths, batch, _ = _indy7_paths()
    assert list(got) == ["wrist", "elbow", "random-5-0", "random-5-1"]
    for name in ("wrist", "elbow"):
        for a, b in zip(got[name], paths[name]):
            assert np.array_equal(np.asarray(a), np.asarray(b))
    for i in range(2):
        for a, b in zip(got[f"random-5-{i}"], batch):
            assert np.array_equal(np.asarray(a), np.asarray(b)[i])


@pytest.mark.parametrize("model", ["ur5e.xml", "panda.xml"])
def test_another_arm_gets_its_own_paths(model, monkeypatch):
    monkeypatch.setattr(designs, "ARM_KIND_STARTS", 64)  # a short search: a test, not a survey
    monkeypatch.setattr(designs, "_ARM_KINDS", {})
    robot = load_robot(MODELS_DIR / model)
    got = load_trajectories(SPEC, DT, DURATION, robot)
    assert len(got) == 4 and not {"wrist", "elbow"} & set(got)
    _, _, indy_q0 = _indy7_paths()
    for name, traj in got.items():
        q0 = np.asarray(traj.q0)
        assert q0.shape == (robot.nv,)
        assert not starts_off_path(start_offset(robot, traj)), name  # built on this arm's kinematics
        assert all(q0.shape != q.shape or np.max(np.abs(q0 - q)) > 1e-3 for q in indy_q0), name


def test_another_arm_needs_its_limits(tmp_path):
    (tmp_path / "arm.xml").write_text((MODELS_DIR / "ur5e.xml").read_text())
    with pytest.raises(ValueError, match="limits"):
        load_trajectories(TrajectorySpec(random_n=1), DT, DURATION, load_robot(tmp_path / "arm.xml"))


def test_another_arms_paths_are_timed_by_the_limits_given(monkeypatch):
    """The limits a study gives time the arm's paths (the sweep and the tuner pass the config's); without
    them, its <model>_limits.json does."""
    from fdc_jax.control.limits import limits_beside, load_limits
    monkeypatch.setattr(designs, "ARM_KIND_STARTS", 64)
    monkeypatch.setattr(designs, "_ARM_KINDS", {})
    robot = load_robot(MODELS_DIR / "ur5e.xml")
    own = load_limits(limits_beside(robot.path), robot.nv)
    spec = TrajectorySpec(builtin=("wrist",), random_n=1, random_seed=5)
    default, same, half = (load_trajectories(spec, DT, DURATION, robot, lim) for lim in (None, own, own.scaled(0.5)))
    for name in default:
        assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(default[name], same[name]))
        assert not all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(default[name], half[name]))

