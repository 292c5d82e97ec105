"""The derived real plant of any arm (fdc_jax.model.real_plant) on a 7-DOF published-style arm with
a light wrist: every mismatch is sized by the arm's own joint inertia, friction and mass, nothing is
added where the model has it, and the Indy7 keeps its hand-written models/indy7_real.xml."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fdc_jax.model import real_plant as rp
from fdc_jax.model.robot import NOMINAL_MODEL, REAL_MODEL, load_robot

from published_mjcf import write_arm



@pytest.fixture(scope="module")
def light_arm(tmp_path_factory):
    path = write_arm(tmp_path_factory.mktemp("real_plant"), "light_wrist.xml")
    nominal = load_robot(path)
    return nominal, rp.derive_real_plant(nominal)


def test_rotor_inertia_is_a_fraction_of_the_joints_own_inertia(light_arm):
    nominal, derived = light_arm
    m0, m1 = nominal.mj_model(), derived.robot.mj_model()
    assert np.all(m0.dof_armature == 0)  # the model has none: the fraction rule applies
    Mii = rp._home_inertia(nominal)
    assert Mii[-1] < 1e-2  # a light wrist (the old 0.25 kg m^2 floor was > 25x its inertia)
    np.testing.assert_allclose(m1.dof_armature, rp.ARMATURE_FRACTION * Mii, rtol=1e-12)


def test_friction_is_scaled_where_the_model_has_it_and_sized_where_not(light_arm):
    nominal, derived = light_arm
    m0, m1 = nominal.mj_model(), derived.robot.mj_model()
    assert np.all(m0.dof_damping > 0) and np.all(m0.dof_frictionloss == 0)
    np.testing.assert_allclose(m1.dof_damping, rp.FRICTION_SCALE * m0.dof_damping, rtol=1e-12)
    M_real = rp._home_inertia(nominal) + m1.dof_armature  # M_ii(home) with the real rotor inertia
    np.testing.assert_allclose(m1.dof_frictionloss, rp.COULOMB_ACCEL * M_real, rtol=1e-12)
    assert any("damping x1.5 where the model has it" in r for r in derived.rules)


def test_payload_is_sized_by_the_arm_and_kinematics_kept(light_arm):
    nominal, derived = light_arm
    m0, m1 = nominal.mj_model(), derived.robot.mj_model()
    moving = sum(m0.body_mass[b] for b in range(m0.nbody) if any(nominal.carries[b]))
    pid = mujoco.mj_name2id(m1, mujoco.mjtObj.mjOBJ_BODY, "payload")
    assert m1.body_mass[pid] == pytest.approx(rp.PAYLOAD_FRACTION * moving, rel=1e-12)
    assert derived.robot.nv == nominal.nv == 7
    d0, d1 = mujoco.MjData(m0), mujoco.MjData(m1)
    q = np.random.default_rng(3).uniform(-1, 1, 7)
    d0.qpos[:], d1.qpos[:] = q, q
    mujoco.mj_kinematics(m0, d0)
    mujoco.mj_kinematics(m1, d1)
    np.testing.assert_allclose(d1.site_xpos[nominal.site_id], d0.site_xpos[nominal.site_id], atol=1e-12)


def test_a_model_with_friction_and_armature_is_scaled_not_replaced(tmp_path):
    text = write_arm(tmp_path, "geared.xml").read_text().replace('damping="0.1"', 'damping="0.1" armature="0.05" '
                                                                   'frictionloss="0.3"')
    (tmp_path / "geared2.xml").write_text(text)
    nominal = load_robot(tmp_path / "geared2.xml")
    m0, m1 = nominal.mj_model(), rp.derive_real_plant(nominal).robot.mj_model()
    geared = m0.dof_armature > 0
    assert geared.sum() == 4
    np.testing.assert_allclose(m1.dof_armature[geared], rp.ARMATURE_SCALE * 0.05, rtol=1e-12)
    np.testing.assert_allclose(m1.dof_frictionloss[geared], rp.FRICTION_SCALE * 0.3, rtol=1e-12)


def test_indy7_keeps_its_hand_written_real_plant():
    robot, info = rp.real_plant_for(load_robot(NOMINAL_MODEL))
    assert info == {"source": str(REAL_MODEL)} and robot.path == str(REAL_MODEL.resolve())
