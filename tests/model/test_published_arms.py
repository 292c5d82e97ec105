"""Published arm models load (fdc_jax.model.published): what MJX refuses and FDC does not use is
dropped with one note, a gripper's joints are locked, missing meshes are optional, and what cannot
be a serial hinge chain is refused with one line naming the joints, sites and bodies.

The arms are written inline (`published_mjcf`) the way published MJCF files are; each test first
shows that MuJoCo C or `mjx.put_model` refuses the file as written, so the test can fail.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from fdc_jax import cli
from fdc_jax.model._mjx import mjx
from fdc_jax.model.arm_limits import arm_limits
from fdc_jax.model.ik import home_posture
from fdc_jax.model.published import notes_line
from fdc_jax.model.robot import load_robot

from published_mjcf import FORCE, RANGE, arm_xml, write_arm
from test_robot import _TOL_F64, assert_terms_close, mujoco_terms, terms_at

_N = 4  # random states per comparison


@pytest.fixture
def main(monkeypatch, capsys):
    """`cli.main(argv)` in this process -> (exit code, stderr)."""
    monkeypatch.setattr(cli, "_setup_jax", lambda dtype: None)

    def run(*argv):
        capsys.readouterr()
        rc = cli.main([str(a) for a in argv])
        return rc, capsys.readouterr().err
    return run


def _states(nv: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, (_N, nv)), rng.uniform(-1.0, 1.0, (_N, nv))


def test_published_arm_is_refused_by_mjx_as_written(tmp_path):
    path = write_arm(tmp_path, "raw.xml")
    with pytest.raises(NotImplementedError, match="CYLINDER.*BOX"):
        mjx.put_model(mujoco.MjModel.from_xml_path(str(path)))
    no_pair = re.sub(r"<pair [^>]*/>", "", arm_xml())
    m = mujoco.MjModel.from_xml_string(no_pair)
    m.geom_contype[:], m.geom_conaffinity[:] = 0, 0  # no contact at all: then the implicit integrator
    with pytest.raises(NotImplementedError, match="IMPLICIT"):
        mjx.put_model(m)


def test_published_arm_loads_with_its_dynamics(tmp_path):
    """The dropped parts change no term FDC reads: MuJoCo C on the loaded model equals MuJoCo C on
    the file as written (model/test_robot.py checks `robot_terms` against MuJoCo C for any model)."""
    path = write_arm(tmp_path, "arm.xml")
    robot = load_robot(path)
    assert robot.nv == 7
    line = notes_line(robot.notes)
    for words in ("integrator implicit -> Euler", "contact pairs", "7 actuators", "1 sensors"):
        assert words in line, line
    raw = mujoco.MjModel.from_xml_path(str(path))  # the file as written
    q, qd = _states(7)
    assert_terms_close(mujoco_terms(robot.mj_model(), q, qd), mujoco_terms(raw, q, qd), _TOL_F64)
    np.testing.assert_array_equal(robot.mj_model().dof_damping, raw.dof_damping)
    np.testing.assert_array_equal(robot.mj_model().dof_armature, raw.dof_armature)


def test_published_arm_terms_in_jax(tmp_path):
    robot = load_robot(write_arm(tmp_path, "arm_jax.xml"))
    q, qd = _states(7, 2)
    assert_terms_close(terms_at(robot, q[:1], qd[:1]), mujoco_terms(robot.mj_model(), q[:1], qd[:1]), _TOL_F64)


def test_torque_limits_and_ranges_survive_the_actuators(tmp_path):
    robot = load_robot(write_arm(tmp_path, "limits.xml"))
    assert robot.mj_model().nu == 0
    lim = arm_limits(robot.mj_model())
    np.testing.assert_array_equal(lim.tau_max, FORCE)
    np.testing.assert_array_equal(lim.q_max, RANGE)
    np.testing.assert_array_equal(lim.q_min, -np.asarray(RANGE))


def test_arm_limits_of_motors_and_servos():
    xml = """<mujoco><compiler angle="radian"/><worldbody>
      <body><joint name="a" range="-1 2"/><geom size="0.1" mass="1"/>
      <body pos="0 0 0.2"><joint name="b" actuatorfrcrange="-7 7"/><geom size="0.1" mass="1"/>
      <body pos="0 0 0.2"><joint name="c"/><geom size="0.1" mass="1"/></body></body></body></worldbody>
      <actuator><motor joint="a" gear="10" ctrlrange="-3 2"/><position joint="b" kp="10" forcerange="-9 9"/>
      <position joint="c" kp="10"/></actuator></mujoco>"""
    lim = arm_limits(mujoco.MjModel.from_xml_string(xml))
    np.testing.assert_array_equal(lim.tau_max, [20.0, 7.0, np.inf])  # gear x |ctrl|; min(frcrange, 9); servo
    np.testing.assert_array_equal(lim.q_min, [-1.0, -np.inf, -np.inf])
    np.testing.assert_array_equal(lim.q_max, [2.0, np.inf, np.inf])


def test_gripper_joints_are_locked(tmp_path):
    path = write_arm(tmp_path, "gripper.xml", gripper=True)
    raw = mujoco.MjModel.from_xml_path(str(path))
    assert raw.njnt == 9
    robot = load_robot(path)
    assert robot.nv == 7
    assert "finger_left" in notes_line(robot.notes) and "finger_right" in notes_line(robot.notes)
    m = robot.mj_model()
    assert m.body_mass.sum() == pytest.approx(raw.body_mass.sum(), rel=1e-14)  # the fingers' mass stays
    np.testing.assert_array_equal(home_posture(robot), raw.key_qpos[0][:7])  # keyframe trimmed
    q, qd = _states(7, 1)
    want = mujoco_terms(raw, np.pad(q, ((0, 0), (0, 2))), np.pad(qd, ((0, 0), (0, 2))))
    got = mujoco_terms(robot.mj_model(), q, qd)
    for name in ("p", "R", "gravity", "coriolis"):  # fingers at qpos0 = 0 and at rest: the same arm
        w = getattr(want, name)
        w = w[..., :7] if name in ("gravity", "coriolis") else w
        np.testing.assert_allclose(getattr(got, name), w, atol=_TOL_F64, rtol=0)
    np.testing.assert_allclose(got.M, want.M[:, :7, :7], atol=_TOL_F64, rtol=0)
    np.testing.assert_allclose(got.J, want.J[:, :, :7], atol=_TOL_F64, rtol=0)


def test_gripper_joints_are_named_when_not_locked(tmp_path):
    with pytest.raises(ValueError, match=r"\['finger_left', 'finger_right'\].*gripper") as exc:
        load_robot(write_arm(tmp_path, "gripper_strict.xml", gripper=True), lock_tool_joints=False)
    assert "\n" not in str(exc.value)


def test_missing_meshes_are_optional(tmp_path):
    path = write_arm(tmp_path, "meshes.xml", meshes=True)
    with pytest.raises(ValueError, match="link0.stl"):
        mujoco.MjModel.from_xml_path(str(path))
    robot = load_robot(path)
    line = notes_line(robot.notes)
    assert "7 assets with missing files and their 7 geoms" in line, line
    assert "['link1']" in line  # its inertia came from geoms, one of them a mesh
    # The bodies with <inertial> keep it exactly: the same as the file without its mesh geoms.
    bare = mujoco.MjModel.from_xml_string(arm_xml(meshes=False))
    m = robot.mj_model()
    for b in (1, 3, 4, 5, 6, 7):  # link0, link2..link6 (link1 has no <inertial> with meshes)
        np.testing.assert_array_equal(m.body_mass[b], bare.body_mass[b])
        np.testing.assert_array_equal(m.body_inertia[b], bare.body_inertia[b])


def test_missing_site_lists_sites_and_bodies(tmp_path):
    with pytest.raises(ValueError) as exc:
        load_robot(write_arm(tmp_path, "nosite.xml", n=6), site="flange")
    msg = str(exc.value)
    assert "'flange'" in msg and "'tcp'" in msg and "'link5'" in msg and "\n" not in msg


_BRANCH = """<mujoco><worldbody>
  <body name="base"><joint name="j0" {base}/><geom size="0.05" mass="1"/>
    <body name="l1" pos="0 0 0.2"><joint name="j1" axis="0 1 0"/><geom size="0.05" mass="1"/>
      <body name="l2" pos="0 0 0.2"><joint name="j2" {j2}/><geom size="0.05" mass="1"/><site name="tcp"/></body>
    </body>
    <body name="side" pos="0.1 0 0"><joint name="side_joint"/><geom size="0.05" mass="1"/></body>
  </body></worldbody></mujoco>"""


@pytest.mark.parametrize("base, j2, words", [
    ("", "", ["'side_joint'", "second branch"]),
    ('type="free"', "", ["j0 (free)"]),
    ("", 'type="slide"', ["j2 (slide)"]),
])
def test_joints_that_are_not_a_serial_hinge_chain_are_named(tmp_path, base, j2, words):
    path = tmp_path / f"branch_{len(base)}_{len(j2)}.xml"
    xml = _BRANCH.format(base=base, j2=j2)
    if base or j2:
        xml = xml.replace('<body name="side" pos="0.1 0 0"><joint name="side_joint"/>', '<body name="side">')
    path.write_text(xml)
    with pytest.raises(ValueError) as exc:
        load_robot(path)
    for w in words:
        assert w in str(exc.value), str(exc.value)


def test_cli_prints_one_note_for_a_published_arm(tmp_path, main):
    path = write_arm(tmp_path, "cli_arm.xml")
    rc, err = main("terms", "--model", path, "--limits", _limits_file(tmp_path))
    assert rc == 0, err
    notes = [line for line in err.splitlines() if "note:" in line]
    assert len(notes) == 1 and "integrator implicit -> Euler" in notes[0], err


def test_cli_missing_site_is_one_line(tmp_path, main):
    rc, err = main("terms", "--model", write_arm(tmp_path, "cli_nosite.xml"), "--site", "flange")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "its bodies" in err, err


def _limits_file(folder):
    path = folder / "limits.json"
    path.write_text('{"qd_max_deg": 120, "qdd_max_deg": 600}')
    return path


def test_gravity_compensation_is_dropped_with_a_note(tmp_path):
    """Menagerie's Piper sets gravcomp on its links: MuJoCo adds it as a passive force, which no term FDC
    reads includes (its torque carries g(q), eq. (9)); the model keeps the same terms without it."""
    raw_xml = arm_xml().replace('<body name="link3"', '<body name="link3" gravcomp="1"', 1)
    assert raw_xml != arm_xml()
    path = tmp_path / "grav.xml"
    path.write_text(raw_xml)
    robot = load_robot(path)
    assert "gravity compensation of 1 bodies" in notes_line(robot.notes)
    assert not robot.mj_model().body_gravcomp.any()
    raw = mujoco.MjModel.from_xml_path(str(path))
    assert raw.body_gravcomp.any()
    q, qd = _states(7)
    assert_terms_close(mujoco_terms(robot.mj_model(), q, qd), mujoco_terms(raw, q, qd), _TOL_F64)
