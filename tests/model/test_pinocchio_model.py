"""The Pinocchio chain rebuilt from a `Robot` (the Pink peer's model): forward kinematics, the
frame Jacobian and the joint ranges against MuJoCo C, on the three arms of models/."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fdc_jax.model.robot import MODELS_DIR, load_robot
from testlib import mujoco_site_kinematics

from fdc_jax.model.pinocchio_model import to_pinocchio  # imports Pinocchio only when called

# Pinocchio is imported by the tests, not at collection: every xdist worker collects every file, and
# XLA's CPU compiler has crashed in processes that had Pinocchio's libraries loaded (tests/conftest.py
# runs these files last, as one group).


@pytest.fixture(scope="module")
def pin():
    """Pinocchio (the optional peers extra)."""
    return pytest.importorskip("pinocchio")

_TOL_FK = 1e-9  # [m], rotation-matrix entries: Pinocchio FK vs mj_kinematics
_TOL_JAC = 1e-9  # frame Jacobian (world-aligned) vs mj_jacSite


@pytest.mark.parametrize("arm", ["indy7.xml", "ur5e.xml", "panda.xml"])
def test_fk_jacobian_and_ranges_match_mujoco(arm, pin):
    robot = load_robot(MODELS_DIR / arm)
    model, frame = to_pinocchio(robot)
    data, fid = model.createData(), model.getFrameId(frame)
    mj = mujoco.MjModel.from_xml_path(str(robot.path))
    md = mujoco.MjData(mj)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-3.0, 3.0, robot.nv)
        pos, R, jp, jr = mujoco_site_kinematics(robot, mj, md, q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        T = data.oMf[fid]
        np.testing.assert_allclose(T.translation, pos, rtol=0, atol=_TOL_FK)
        np.testing.assert_allclose(T.rotation, R, rtol=0, atol=_TOL_FK)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J, np.vstack([jp, jr]), rtol=0, atol=_TOL_JAC)
    limited = mj.jnt_limited.astype(bool)
    np.testing.assert_array_equal(model.lowerPositionLimit[limited], mj.jnt_range[limited, 0])
    np.testing.assert_array_equal(model.upperPositionLimit[limited], mj.jnt_range[limited, 1])


def test_rejects_a_non_hinge_joint(tmp_path, pin):
    xml = tmp_path / "slide.xml"
    xml.write_text("""<mujoco><worldbody><body><joint type="slide" axis="1 0 0"/>
      <geom size="0.1" mass="1"/><site name="tcp"/></body></worldbody></mujoco>""")
    with pytest.raises(ValueError, match="hinge"):
        to_pinocchio(load_robot(xml))
