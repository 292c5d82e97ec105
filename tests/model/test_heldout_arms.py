"""The arms held out of the gain-sizing fit (models/<name>.xml of HELDOUT, written from mujoco_menagerie's
numbers): each loads with its limits file as its source states them, its flange sits
where the file's link offsets put it (MuJoCo C against the sum of the offsets), its home keyframe is
away from the singular sets, and none is among those the rule was fitted on."""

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
    "crx5ia": (6, [180.0] * 6, [2000.0] * 6, [0.43 + 0.145, -0.13, 0.185 + 0.41]),  # forearm + flange; wrist; d1 + a2
    "m1013": (6, [120.0, 120.0, 180.0, 225.0, 225.0, 225.0], [2000.0, 1500.0, 2000.0, 2000.0, 2000.0, 2000.0],
              [None, None, 0.1525 + 0.62 + 0.559 + 0.121]),  # upright (its quaternions are rounded: 5e-8 off)
    "xarm7": (7, [180.0] * 7, [2000.0] * 7, [0.0525 + 0.0775 + 0.076, 0.0, 0.12 + 0.267 + 0.293 - 0.3425 - 0.097]),
    "lite6": (6, [180.0] * 6, [2000.0] * 6, [0.087, 0.0, 0.2435 + 0.2002 - 0.22761 - 0.0625]),  # folded over itself
    "z1": (6, [180.0] * 6, [2000.0] * 6, [-0.35 + 0.218 + 0.07 + 0.0492, 0.0, 0.0585 + 0.045 + 0.057]),  # folded
    "sawyer": (7, [120.0] * 4 + [180.0] * 3, [1000.0, 600.0, 1700.0, 1100.0, 300.0, 400.0, 500.0],
               [None, None, 0.08 + 0.237]),  # stretched level with the shoulder
}
_FLANGE_TOL = {"m1013": 1e-7, "lite6": 1e-5, "sawyer": 1e-6}  # [m] where the file's link rotations are rounded
_REGULAR_AT_ZERO = ("ur10e", "z1")  # zero postures that are no singular set's member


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


@pytest.mark.parametrize("name", sorted(ARM_DATA))
def test_flange_at_the_offsets(name):
    nv, _, _, flange = ARM_DATA[name]
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / f"{name}.xml"))
    s, p = sigma_min_and_tcp(m, np.zeros(nv))
    given = [i for i, x in enumerate(flange) if x is not None]
    np.testing.assert_allclose(p[given], [flange[i] for i in given], atol=_FLANGE_TOL.get(name, _TOL))
    if name not in _REGULAR_AT_ZERO:  # the others are stretched or folded there
        assert s < 1e-9


def test_wrist_posture_says_when_it_finds_none():
    """The hidden paths' wrist posture: where no start reaches sigma_min(J) < 1e-4 in its rounds of steps, one
    line says so (the Lite 6 needs a second round of 300 steps; one step reaches nothing on any arm)."""
    from fdc_jax.studies.arm_rule_fit import arm, wrist_posture
    robot, _ = arm("lite6")
    with pytest.raises(ValueError, match="no wrist posture with sigma_min"):
        wrist_posture(robot, n=4, steps=1, rounds=2)
