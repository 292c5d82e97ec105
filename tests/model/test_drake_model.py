"""The Drake chain rebuilt from a `Robot` (the Drake peer's model): forward kinematics, the frame
Jacobian and the joint ranges against MuJoCo C, at random postures on the three arms of models/."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fdc_jax.model.drake_model import to_drake  # imports Drake only when called
from fdc_jax.model.robot import MODELS_DIR, load_robot
from testlib import mujoco_site_kinematics

_TOL_FK = 1e-9  # [m], rotation-matrix entries: Drake's frame pose vs mj_kinematics
_TOL_JAC = 1e-9  # spatial Jacobian (world frame, about the site) vs mj_jacSite


@pytest.fixture(scope="module")
def drake():
    """Drake (the optional drake extra)."""
    return pytest.importorskip("pydrake.multibody.tree", reason="the optional drake extra is not installed")


@pytest.mark.parametrize("arm", ["indy7.xml", "ur5e.xml", "panda.xml"])
def test_fk_jacobian_and_ranges_match_mujoco(arm, drake):
    robot = load_robot(MODELS_DIR / arm)
    plant, frame = to_drake(robot)
    assert frame.name() == robot.site
    context = plant.CreateDefaultContext()
    mj = mujoco.MjModel.from_xml_path(str(robot.path))
    md = mujoco.MjData(mj)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(-3.0, 3.0, robot.nv)
        pos, R, jp, jr = mujoco_site_kinematics(robot, mj, md, q)
        plant.SetPositions(context, q)
        X = frame.CalcPoseInWorld(context)
        np.testing.assert_allclose(X.translation(), pos, rtol=0, atol=_TOL_FK)
        np.testing.assert_allclose(X.rotation().matrix(), R, rtol=0, atol=_TOL_FK)
        J = plant.CalcJacobianSpatialVelocity(context, drake.JacobianWrtVariable.kV, frame, np.zeros(3),
                                              plant.world_frame(), plant.world_frame())  # rows (w, v)
        np.testing.assert_allclose(J, np.vstack([jr, jp]), rtol=0, atol=_TOL_JAC)
    limited = mj.jnt_limited.astype(bool)
    np.testing.assert_array_equal(plant.GetPositionLowerLimits()[limited], mj.jnt_range[limited, 0])
    np.testing.assert_array_equal(plant.GetPositionUpperLimits()[limited], mj.jnt_range[limited, 1])


def test_rejects_a_non_hinge_joint(tmp_path, drake):
    xml = tmp_path / "slide.xml"
    xml.write_text("""<mujoco><worldbody><body><joint type="slide" axis="1 0 0"/>
      <geom size="0.1" mass="1"/><site name="tcp"/></body></worldbody></mujoco>""")
    with pytest.raises(ValueError, match="hinge"):
        to_drake(load_robot(xml))
