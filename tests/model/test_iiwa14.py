"""models/iiwa14.xml (written from mujoco_menagerie's numbers): a 7-joint hinge chain with its limits,
KUKA's stretched height, and the singular sets its header names, checked with MuJoCo C."""

import mujoco
import numpy as np
import pytest

from fdc_jax.control.limits import load_limits
from fdc_jax.model.ik import home_posture
from fdc_jax.model.robot import MODELS_DIR, load_robot
from testlib import sigma_min_and_tcp

_TOL = 1e-12  # [m, -] MuJoCo C, float64
IIWA = MODELS_DIR / "iiwa14.xml"


def test_loads_with_its_limits_and_height():
    robot = load_robot(IIWA)
    assert robot.nv == 7 and robot.site == "tcp"
    lim = load_limits(MODELS_DIR / "iiwa14_limits.json", 7)
    assert np.allclose(np.rad2deg(np.asarray(lim.qd_max)), [85, 85, 100, 75, 130, 135, 135])
    _, p = sigma_min_and_tcp(robot.mj_model(), np.zeros(7))
    np.testing.assert_allclose(p, [0.0, 0.0, 1.306], atol=_TOL)


@pytest.mark.parametrize("zero, singular", [((3,), True), ((1, 5), True), ((5,), False), ((1,), False)])
def test_singular_sets_of_the_header(zero, singular):
    m = mujoco.MjModel.from_xml_path(str(IIWA))
    for q in np.random.default_rng(3).uniform(-1.5, 1.5, (4, 7)):
        q[list(zero)] = 0.0
        s, _ = sigma_min_and_tcp(m, q)
        assert (s < _TOL) == singular, (zero, q, s)
    s, _ = sigma_min_and_tcp(m, home_posture(load_robot(IIWA)))
    assert s > 0.1  # the home keyframe is far from every set
