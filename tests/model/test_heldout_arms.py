"""The arms held out of the gain-sizing fit (models/gen3.xml, models/ur10e.xml, written from
mujoco_menagerie's numbers): each loads with its limits file as its source states them, its flange sits
where the file's link offsets put it (MuJoCo C against the sum of the offsets), its home keyframe is
away from the singular sets, and neither arm is among those the rule was fitted on."""

import mujoco
import numpy as np
import pytest

from fdc_jax.control.limits import load_limits
from fdc_jax.model.ik import home_posture
from fdc_jax.model.robot import MODELS_DIR, load_robot
from testlib import sigma_min_and_tcp
from fdc_jax.studies.arm_rule_fit import ARMS, HELDOUT

_TOL = 1e-12  # [m] MuJoCo C, float64
# name: (joints, qd_max [deg/s], qdd_max [deg/s^2], flange at q = 0 [m] from the file's link offsets)
ARM_DATA = {
    "gen3": (7, [80.0021] * 4 + [70.004] * 3, [492.7437] * 7,  # 1.3963 / 1.2218 rad/s, 8.6 rad/s^2
             [None, None, 0.15643 + 0.12838 + 0.21038 + 0.21038 + 0.20843 + 0.10593 + 0.10593 + 0.061525]),
    "ur10e": (6, [120.0, 120.0, 180.0, 180.0, 180.0, 180.0], [1600.0, 1100.0, 2000.0, 2000.0, 2000.0, 2000.0],
              [-(0.613 + 0.571), -(0.176 - 0.137 + 0.135 + 0.11655), 0.181 - 0.12]),  # a2 + a3; d4 + d6; d1 - d5
}


def test_held_out_arms_are_not_fitted_arms():
    assert set(HELDOUT) == set(ARM_DATA) and set(HELDOUT).isdisjoint(ARMS)


@pytest.mark.parametrize("name", sorted(ARM_DATA))
def test_loads_with_its_limits(name):
    nv, qd, qdd, _ = ARM_DATA[name]
    robot = load_robot(MODELS_DIR / f"{name}.xml")
    assert robot.nv == nv and robot.site == "tcp"
    lim = load_limits(MODELS_DIR / f"{name}_limits.json", nv)
    np.testing.assert_allclose(np.rad2deg(np.asarray(lim.qd_max, np.float64)), qd, rtol=1e-6)
    np.testing.assert_allclose(np.rad2deg(np.asarray(lim.qdd_max, np.float64)), qdd, rtol=1e-6)
    s, _ = sigma_min_and_tcp(robot.mj_model(), home_posture(robot))
    assert s > 0.05  # the home keyframe (IK seed, start of built paths) is far from every singular set


def test_flange_at_the_offsets():
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "ur10e.xml"))
    _, p = sigma_min_and_tcp(m, np.zeros(6))
    np.testing.assert_allclose(p, ARM_DATA["ur10e"][3], atol=_TOL)
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "gen3.xml"))
    s, p = sigma_min_and_tcp(m, np.zeros(7))
    np.testing.assert_allclose(p[2], ARM_DATA["gen3"][3][2], atol=_TOL)  # upright: the axial offsets add up
    assert s < 1e-9  # and stretched: an elbow singularity
