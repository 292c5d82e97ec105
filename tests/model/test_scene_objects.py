"""A scene file around an arm (Menagerie's scene.xml includes the arm and adds a floor, lights and
free objects) loads: bodies in another tree of the world than the arm's carry nothing of it, so
their joints (an unnamed <freejoint/>, a second arm's hinges) are welded where they are, with one
note naming them (fdc_jax.model.published); a second branch of the arm itself is still refused."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fdc_jax.model.published import notes_line
from fdc_jax.model.robot import load_robot

from published_mjcf import arm_xml

_OBJECTS = ('<geom name="floor" type="plane" size="1 1 0.05"/>'
            '<body name="cube" pos="0.5 0 0.03"><freejoint/><geom type="box" size="0.02 0.02 0.02" mass="0.1"/></body>'
            '<body name="other_arm" pos="-1 0 0"><joint name="other_j0" axis="0 0 1"/>'
            '<geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04" mass="2"/></body>')


def test_scene_objects_are_welded_and_named(tmp_path):
    path = tmp_path / "scene.xml"
    xml = arm_xml(n=6).replace('<light name="top" pos="0 0 2"/>', '<light name="top" pos="0 0 2"/>' + _OBJECTS, 1)
    path.write_text(xml)
    m_file = mujoco.MjModel.from_xml_path(str(path))
    assert m_file.njnt == 8  # the arm's 6, the cube's free joint, the other arm's hinge
    robot = load_robot(path)
    assert robot.nv == 6
    line = notes_line(robot.notes)
    assert "welded the bodies ['cube', 'other_arm']" in line, line
    # The arm's dynamics are those of the arm alone.
    alone = load_robot(_write(tmp_path, arm_xml(n=6)))
    for b in (f"link{i}" for i in range(6)):
        np.testing.assert_array_equal(robot.mj_model().body(b).mass, alone.mj_model().body(b).mass)
        np.testing.assert_array_equal(robot.mj_model().body(b).inertia, alone.mj_model().body(b).inertia)


def _write(folder, xml):
    path = folder / "alone.xml"
    path.write_text(xml)
    return path


def test_a_branch_of_the_arm_itself_is_still_refused(tmp_path):
    branch = '<body name="side" pos="0.1 0 0"><joint name="side_joint"/><geom size="0.05" mass="1"/></body>'
    xml = arm_xml(n=6).replace('<joint name="joint2"', branch + '<joint name="joint2"', 1)
    with pytest.raises(ValueError, match="side_joint.*second branch"):
        load_robot(_write(tmp_path, xml))
