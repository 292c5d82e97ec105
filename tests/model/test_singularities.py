"""The singular kinds: the Indy7's known wrist, elbow and shoulder, a 7-DOF arm against NumPy's SVD of
MuJoCo C's Jacobian, an arm no model file describes, determinism."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fdc_jax.model import singularities as sg
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.sim.trajectories.singular import ELBOW_SPEC, WRIST_SPEC
from fdc_jax.sim.trajectories.timing import A2, A3

N_STARTS = 128  # small: a test, not a survey
SINGULAR = 1e-6  # sigma_min at a found q*
LOST_TOL = 1e-6  # 1 - |u . u_numpy|


# A 7-DOF arm of spherical shoulder, elbow and wrist (offsets 0.36, 0.42, 0.40, 0.126 m), no model file:
# its singularities are known in closed form: q4 = 0 (arm stretched, axes 3 and 5 collinear), q6 = 0
# (wrist, axes 5 and 7 collinear), q2 = 0 (shoulder, axes 1 and 3 collinear).
SPHERICAL7 = """
<mujoco><compiler angle="radian"/>
  <default><joint type="hinge" axis="0 0 1" range="-2.9 2.9"/></default>
  <worldbody><body pos="0 0 0.36"><joint/><inertial pos="0 0 -0.1" mass="4" diaginertia="0.05 0.05 0.02"/>
    <body quat="0.7071068 0.7071068 0 0"><joint range="-2 2"/><inertial pos="0 0.1 0" mass="4" diaginertia="0.05 0.05 0.02"/>
    <body pos="0 -0.42 0" quat="0.7071068 -0.7071068 0 0"><joint/><inertial pos="0 0 -0.1" mass="3" diaginertia="0.03 0.03 0.01"/>
    <body quat="0.7071068 -0.7071068 0 0"><joint range="-2 2"/><inertial pos="0 -0.1 0" mass="3" diaginertia="0.03 0.03 0.01"/>
    <body pos="0 0.4 0" quat="0.7071068 0.7071068 0 0"><joint/><inertial pos="0 0 -0.1" mass="2" diaginertia="0.02 0.02 0.01"/>
    <body quat="0.7071068 0.7071068 0 0"><joint range="-2 2"/><inertial pos="0 0 0" mass="1.5" diaginertia="0.01 0.01 0.01"/>
    <body quat="0.7071068 -0.7071068 0 0"><joint/><inertial pos="0 0 0.03" mass="0.5" diaginertia="0.002 0.002 0.002"/>
      <site name="tcp" pos="0 0 0.126"/>
    </body></body></body></body></body></body></body>
  </worldbody>
</mujoco>
"""


def _mj_jacobian(robot, q):
    """The (6, nv) site Jacobian from MuJoCo C (world frame, linear rows first)."""
    m = robot.mj_model()
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, jr, robot.site_id)
    return np.vstack([jp, jr])


def _svd_min(robot, q):
    return np.linalg.svd(_mj_jacobian(robot, q), compute_uv=False)[-1]


@pytest.fixture(scope="module")
def indy_kinds(nominal):
    return sg.find_singularities(nominal, N_STARTS, seed=0)


@pytest.fixture(scope="module")
def panda():
    return load_robot(MODELS_DIR / "panda.xml")


@pytest.fixture(scope="module")
def panda_kinds(panda):
    return sg.find_singularities(panda, N_STARTS, seed=0)


def test_indy7_wrist_kind(nominal, indy_kinds):
    k = indy_kinds[sg.classify(nominal, indy_kinds, WRIST_SPEC.q_singular)]
    assert abs(k.q[4]) < 1e-6, np.degrees(k.q)
    assert (3, 5) in k.aligned and "joints 4 and 6 parallel" in k.note
    assert _svd_min(nominal, k.q) < SINGULAR


def test_indy7_elbow_kind(nominal, indy_kinds):
    i = sg.classify(nominal, indy_kinds, ELBOW_SPEC.q_singular)
    assert i is not None
    k = indy_kinds[i]
    assert "3" in k.note.split("leaves along ")[1].split(";")[0], k.note
    assert _svd_min(nominal, k.q) < SINGULAR
    q = np.concatenate([k.members for k in indy_kinds])
    stretched = q[(np.abs(q[:, 2]) < 1e-6) & (np.abs(q[:, 3]) < 1e-6) & (np.abs(q[:, 4]) > 0.1)]
    assert len(stretched), "no q3 = 0 (arm stretched) posture found"  # the elbow of SOURCE.md
    assert max(_svd_min(nominal, x) for x in stretched) < SINGULAR


def test_indy7_shoulder_kind(nominal, indy_kinds):
    """A kind whose q* puts the wrist point above the base axis, a2 s2 + a3 s23 = 0, away from q3 = 0 and q5 = 0."""
    q = np.concatenate([k.members for k in indy_kinds])
    shoulder = q[(np.abs(A2 * np.sin(q[:, 1]) + A3 * np.sin(q[:, 1] + q[:, 2])) < 1e-6)
                 & (np.abs(q[:, 2]) > 0.1) & (np.abs(q[:, 4]) > 0.1) & (np.abs(q[:, 3]) < 1e-9)]
    assert len(shoulder), "no shoulder posture found"
    assert max(_svd_min(nominal, x) for x in shoulder) < SINGULAR
    assert sg.classify(nominal, indy_kinds, np.zeros(6) + 0.3) is None  # not singular


def test_panda_rank_deficient_against_numpy(panda, panda_kinds):
    assert len(panda_kinds) >= 2
    for k in panda_kinds:
        J = _mj_jacobian(panda, k.q)
        U, S, _ = np.linalg.svd(J)
        assert S[-1] < SINGULAR and k.rank_deficiency == int(np.sum(S < sg.RANK_TOL))
        assert 1 - abs(float(U[:, -1] @ k.lost_world)) < LOST_TOL, k.name
        assert k.normal.shape == (2, 7)  # codimension 2 for a 6 x 7 Jacobian losing one rank


def test_panda_elbow_of_its_model_file(panda, panda_kinds):
    """The stretched elbow the model file documents: q4 = -26.757 deg with q5 = 0."""
    q = np.concatenate([k.members for k in panda_kinds])
    assert np.any((np.abs(np.degrees(q[:, 3]) + 26.757) < 0.01) & (np.abs(q[:, 4]) < 1e-6))


def test_deterministic_and_bad_input(nominal, indy_kinds):
    again = sg.find_singularities(nominal, N_STARTS, seed=0)
    assert [k.name for k in again] == [k.name for k in indy_kinds]
    assert all(np.array_equal(a.q, b.q) for a, b in zip(again, indy_kinds))
    other = sg.seed_postures(nominal, N_STARTS, seed=1)[0]
    assert not np.array_equal(other, sg.seed_postures(nominal, N_STARTS, seed=0)[0])
    with pytest.raises(ValueError, match="n_starts"):
        sg.find_singularities(nominal, 0)


def test_unseen_spherical_arm(tmp_path):
    """An arm no model file describes: its three closed-form kinds, each with its collinear axes."""
    path = tmp_path / "spherical7.xml"
    path.write_text(SPHERICAL7)
    robot = load_robot(path)
    kinds = sg.find_singularities(robot, 64, seed=0)
    found = {}
    for k in kinds:
        for joint, pair in ((3, (2, 4)), (5, (4, 6)), (1, (0, 2))):  # q4 = 0, q6 = 0, q2 = 0 (0-based)
            if abs(k.q[joint]) < 1e-9 and pair in k.aligned:
                found.setdefault(joint, k)
    assert set(found) == {1, 3, 5}, [k.note for k in kinds]
    for k in found.values():
        assert _svd_min(robot, k.q) < SINGULAR
