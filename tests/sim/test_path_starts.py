"""A line's start posture stays inside the joint ranges (fdc_jax.sim.trajectories.arm_paths): IK
from a seed inside them can converge outside (found on Menagerie's Piper, whose lines started 25
deg past a joint stop, and the rollout then reported a negative range margin of 42 deg). A start
off by whole turns is brought back (the same pose); any other is refused, so another path is drawn."""

from __future__ import annotations

import numpy as np
import pytest

from fdc_jax.control.targets import Trajectory
from fdc_jax.model import singularities as sing
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.sim.trajectories.arm_paths import _start_inside


@pytest.fixture(scope="module")
def panda():
    return load_robot(MODELS_DIR / "panda.xml")


def _traj(q0):
    z = np.zeros((2, 3))
    return Trajectory(np.zeros(2), z, np.stack([np.eye(3)] * 2), z, z, z, z, np.asarray(q0))


def test_a_start_inside_is_kept(panda):
    lo, hi = sing.model_ranges(panda)
    q = (lo + hi) / 2
    np.testing.assert_array_equal(np.asarray(_start_inside(panda, _traj(q)).q0), q)


def test_a_start_off_by_a_turn_is_brought_back(panda):
    lo, hi = sing.model_ranges(panda)
    q = (lo + hi) / 2
    off = q.copy()
    off[6] += 2 * np.pi
    np.testing.assert_allclose(np.asarray(_start_inside(panda, _traj(off)).q0), q, atol=1e-12)


def test_a_start_past_a_stop_is_refused(panda):
    lo, hi = sing.model_ranges(panda)
    q = (lo + hi) / 2
    q[3] = hi[3] + 0.4  # the Panda's elbow: no turn brings it back
    with pytest.raises(ValueError, match="outside the joint ranges"):
        _start_inside(panda, _traj(q))
