"""The example arms beside the Indy7 (issue 13): a 6-DOF UR5e and a 7-DOF (redundant) Franka Panda.

- every `RobotTerms` field against MuJoCo C on the same file (both backends), and the forward
  kinematics against the makers' DH tables (independent code);
- the singular postures named in the model files (sigma_min of J from MuJoCo C);
- the null-space posture term of a redundant arm: no task-space acceleration or force, bounded
  at a singularity; a 6-DOF arm skips it (its results are unchanged bit for bit);
- a URDF end effector given as a link (the reference Indy7 URDF, with and without its meshes);
- a straight line through a singularity tracked within the arm's own limits with the default gains
  (JD+CFS, nominal plant), on short horizons.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from fdc_jax.control.config import mode
from fdc_jax.control.fdc import fdc_step, impedance_acceleration, init_state
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import load_limits, read_limits_deg
from fdc_jax.control.nullspace import null_space_projector_T, posture_torque
from fdc_jax.control.targets import TargetSample
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim import trajectories as tr
from fdc_jax.sim.rollout import simulate_jit

from test_fdc import wrist_path  # noqa: F401  (fixture)
from test_robot import _N_RANDOM, _TOL_F64, assert_terms_close, mujoco_terms, terms_at

UR5E, PANDA = MODELS_DIR / "ur5e.xml", MODELS_DIR / "panda.xml"
_D = np.pi / 180
_TOL_DH = 1e-12  # [m, -] tcp pose vs the DH tables (the models place bodies exactly at DH frames)
_TOL_SINGULAR = 1e-12  # sigma_min of J at the singular postures named in the model files
_TOL_NULL = 1e-9  # task-space acceleration / force of the null-space term, relative to the unprojected
_TOL_NV6_PROJECTOR = 1e-7
"""max |N^T| for a square J (an empty null space), had the term not been skipped: rounding of
J^T (J M^-1 J^T)^-1 J M^-1 = I (measured 5e-9 at the Indy7's home posture)."""

# Straight singular lines (sigma from -1 to +1 in one minimum-jerk pass): posture q*, joint step d [deg].
LINES = {
    "ur5e": (UR5E, "shoulder", [0, -139.173, 90, -90, -90, 0], [20, -15, 0, 10, -10, 10], 1.0),
    "panda": (PANDA, "shoulder", [0, 0, -90, -120, 0, 120, 45], [10, 15, 5, 10, 25, -10, 10], 2.0),
}


@pytest.fixture(scope="module", params=["ur5e", "panda"])
def arm(request):
    path = UR5E if request.param == "ur5e" else PANDA
    return request.param, load_robot(path)


def _dh_standard(q, a, d, alpha):
    T = np.eye(4)
    for qi, ai, di, al in zip(q, a, d, alpha):
        ct, st, ca, sa = np.cos(qi), np.sin(qi), np.cos(al), np.sin(al)
        T = T @ np.array([[ct, -st * ca, st * sa, ai * ct], [st, ct * ca, -ct * sa, ai * st],
                          [0, sa, ca, di], [0, 0, 0, 1]])
    return T


def _dh_craig(q, a, d, alpha):
    T = np.eye(4)
    for qi, ai, di, al in zip(q, a, d, alpha):
        ct, st, ca, sa = np.cos(qi), np.sin(qi), np.cos(al), np.sin(al)
        T = T @ np.array([[ct, -st, 0, ai], [st * ca, ct * ca, -sa, -sa * di],
                          [st * sa, ct * sa, ca, ca * di], [0, 0, 0, 1]])
    return T


def dh_tcp(name: str, q: np.ndarray) -> np.ndarray:
    """Flange pose (4, 4) from the maker's DH table (UR: standard DH; Franka: Craig's, + flange)."""
    if name == "ur5e":
        return _dh_standard(q, [0, -0.425, -0.3922, 0, 0, 0], [0.1625, 0, 0, 0.1333, 0.0997, 0.0996],
                            [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0])
    return _dh_craig(list(q) + [0.0], [0, 0, 0, 0.0825, -0.0825, 0, 0.088, 0],
                     [0.333, 0, 0.316, 0, 0.384, 0, 0, 0.107],
                     [0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, 0])


def test_models_are_hinge_chains_with_their_limits(arm):
    name, robot = arm
    assert robot.nv == {"ur5e": 6, "panda": 7}[name]
    limits = load_limits(MODELS_DIR / f"{name}_limits.json", robot.nv)
    assert limits.nv == robot.nv and np.all(np.asarray(limits.qdd_max) > 0)


@pytest.mark.parametrize("backend", ["chain", "mjx"])
def test_terms_match_mujoco_c(arm, backend):
    name, robot = arm
    rng = np.random.default_rng(13)
    n = _N_RANDOM[backend]
    q, qd = rng.uniform(-2.5, 2.5, (n, robot.nv)), rng.uniform(-2.0, 2.0, (n, robot.nv))
    got = terms_at(robot, q, qd, backend)
    want = mujoco_terms(robot.mj_model(), q, qd)
    assert_terms_close(got, want, _TOL_F64)  # det_J: det J (UR5e), w = sqrt(det(J J^T)) (Panda)


def test_forward_kinematics_matches_the_dh_table(arm):
    name, robot = arm
    q = np.random.default_rng(7).uniform(-3.0, 3.0, (20, robot.nv))
    got = terms_at(robot, q)
    for k in range(len(q)):
        T = dh_tcp(name, q[k])
        assert np.max(np.abs(got.p[k] - T[:3, 3])) <= _TOL_DH
        assert np.max(np.abs(got.R[k] - T[:3, :3])) <= _TOL_DH


SINGULAR = {
    "ur5e": {"wrist q5 = 0": [0, -100, 100, -90, 0, 0], "elbow q3 = 0": [0, -60, 0, -90, -90, 0],
             "shoulder": [0, -139.173, 90, -90, -90, 0]},
    "panda": {"elbow stretched, q5 = 0": [0, 20, 0, -np.degrees(np.arctan(0.0825 / 0.316) + np.arctan(0.0825 / 0.384)),
                                          0, 90, 0],
              "q2 = 0, q3 = -90, q5 = 0": [0, 0, -90, -120, 0, 120, 45]},
}


def test_singular_postures_of_the_model_files(arm):
    name, robot = arm
    m = robot.mj_model()
    for label, deg in SINGULAR[name].items():
        q = np.asarray(deg, float) * _D
        if name == "ur5e" and label == "shoulder":
            q[1] = _ur5e_shoulder_q2(q)
        J = mujoco_terms(m, q, np.zeros(robot.nv)).J[0]
        sigma = np.linalg.svd(J, compute_uv=False)
        assert sigma[-1] <= _TOL_SINGULAR, f"{name} {label}: sigma_min {sigma[-1]:.2e}"
        assert sigma[-2] > 1e-3, f"{name} {label}: two singularities at once"


def _posture_setup(robot, q, seed=0):
    rng = np.random.default_rng(seed)
    qd = rng.uniform(-1, 1, robot.nv)
    t = robot_terms(robot, jnp.asarray(q), jnp.asarray(qd), "chain")
    dt, D, b = 5e-4, np.asarray(paper().D), 20.0
    Mbar = t.M + dt * (t.J.T * D) @ t.J + dt * b * jnp.eye(robot.nv)
    tau0 = posture_torque(jnp.asarray(q), jnp.asarray(qd), jnp.asarray(q) + 0.3, 10.0, 5.0)
    return t, Mbar, tau0


def test_null_space_term_gives_no_task_space_force():
    robot = load_robot(PANDA)
    for q in (np.asarray([0, -45, 0, -135, 0, 90, 45]) * _D, np.random.default_rng(3).uniform(-1.5, -0.2, 7)):
        t, Mbar, tau0 = _posture_setup(robot, q)
        NT = null_space_projector_T(t.J, Mbar)
        tau_n = NT @ tau0
        scale = float(jnp.linalg.norm(t.J @ jnp.linalg.solve(Mbar, tau0)))
        acc = jnp.linalg.norm(t.J @ jnp.linalg.solve(Mbar, tau_n))  # task-space acceleration it causes
        Minv_Jt = jnp.linalg.solve(Mbar, t.J.T)
        Jbar = Minv_Jt @ jnp.linalg.inv(t.J @ Minv_Jt)
        force = jnp.linalg.norm(Jbar.T @ tau_n)  # its task-space force
        assert acc <= _TOL_NULL * scale and force <= _TOL_NULL * float(jnp.linalg.norm(Jbar.T @ tau0))
        assert float(jnp.linalg.norm(tau_n)) > 1e-3 * float(jnp.linalg.norm(tau0))  # the self-motion is driven


def test_null_space_term_is_bounded_at_a_singularity():
    robot = load_robot(PANDA)
    t, Mbar, tau0 = _posture_setup(robot, np.asarray(SINGULAR["panda"]["q2 = 0, q3 = -90, q5 = 0"]) * _D)
    tau_n = null_space_projector_T(t.J, Mbar) @ tau0
    assert np.all(np.isfinite(np.asarray(tau_n)))
    assert float(jnp.linalg.norm(tau_n)) <= 1e3 * float(jnp.linalg.norm(tau0))


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_null_space_term_is_finite_at_an_exact_singularity(dtype):
    """A Jacobian of rank 5 exactly: the floor must survive rounding (a 1e-12 floor vanished in float32,
    and a 7-DOF float32 rollout through q4 = 0 of the iiwa14 turned NaN)."""
    rng = np.random.default_rng(5)
    U, V = np.linalg.qr(rng.normal(size=(6, 6)))[0], np.linalg.qr(rng.normal(size=(7, 7)))[0]
    J = U @ np.hstack([np.diag([2.0, 1.5, 1.0, 0.5, 0.2, 0.0]), np.zeros((6, 1))]) @ V.T
    B = rng.normal(size=(7, 7))
    M = B @ B.T + 7 * np.eye(7)
    NT = np.asarray(null_space_projector_T(jnp.asarray(J, dtype), jnp.asarray(M, dtype)))
    assert NT.dtype == dtype and np.all(np.isfinite(NT)) and np.abs(NT).max() < 1e3
    tau = rng.normal(size=7)
    acc = np.linalg.norm(J @ np.linalg.solve(M, NT.astype(np.float64) @ tau))  # the task acceleration it leaks
    # at rank 5 it is O(rounding / floor): 5e-5 in float64; 1e-4 to 2e-2 in float32 whatever the floor (16 to
    # 65536 eps tried)
    assert acc <= (5e-2 if dtype == jnp.float32 else 1e-3) * np.linalg.norm(J @ np.linalg.solve(M, tau))


def test_six_dof_arm_skips_the_null_space_term_bit_for_bit(nominal, wrist_path):
    q0 = wrist_path.q0
    assert init_state(q0).q_rest is None
    target = jax.tree_util.tree_map(lambda x: x[10], wrist_path.samples())
    t = robot_terms(nominal, q0, jnp.zeros(6))
    cfg = mode("JD+CFS")
    plain = impedance_acceleration(t, paper(), cfg, jnp.zeros(6), target)
    forced = impedance_acceleration(t, paper(), cfg, jnp.zeros(6), target, q0, q0 + 0.3)
    for a, b in zip(plain, forced):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    # and the projector of a square J is zero anyway: the term could add nothing
    NT = null_space_projector_T(t.J, t.M)
    assert float(jnp.max(jnp.abs(NT))) <= _TOL_NV6_PROJECTOR


def test_redundant_step_keeps_the_rest_posture_in_its_state():
    robot = load_robot(PANDA)
    q0 = jnp.asarray(np.asarray([0, -45, 0, -135, 0, 90, 45]) * _D)
    state = init_state(q0)
    p, R = robot_terms(robot, q0, jnp.zeros(7)).p, robot_terms(robot, q0, jnp.zeros(7)).R
    target = TargetSample(p, R, *(jnp.zeros(3),) * 4)
    new, log = fdc_step(robot, None, paper(nv=7), mode("JD+CFS"), state, target)
    assert np.array_equal(np.asarray(new.q_rest), np.asarray(q0)) and log.q.shape == (7,)


def test_urdf_end_effector_is_a_link(shared_dir, nominal):
    ref = shared_dir / "reference" / "indy7"
    q = np.random.default_rng(5).uniform(-2.5, 2.5, (8, 6))
    want = terms_at(nominal, q)
    for name in ("indy7_nomesh.urdf", "indy7.urdf"):  # the second one's meshes do not resolve
        robot = load_robot(ref / name)
        assert robot.nv == 6 and robot.site == "tcp"
        assert_terms_close(terms_at(robot, q), want, _TOL_F64, ("p", "R", "J"))
    with pytest.raises(ValueError, match="no end-effector site or body named 'flange'"):
        load_robot(ref / "indy7_nomesh.urdf", site="flange")


def test_urdf_velocity_limits_are_read_for_the_chain(shared_dir, tmp_path):
    """The `<limit velocity>` of each chain joint, not the same names in ros2_control or transmission
    blocks; None where any is missing or the file is not a URDF."""
    from fdc_jax.model.arm_limits import urdf_velocity_limits
    ref = shared_dir / "reference" / "indy7" / "indy7_nomesh.urdf"
    names = [f"joint{i}" for i in range(6)]
    v = urdf_velocity_limits(ref, names)
    text = ref.read_text()
    assert v is not None and v.shape == (6,) and np.all(v > 0)
    assert np.isclose(v[0], 2.6179938779914944) and "2.6179938779914944" in text
    extra = tmp_path / "extra.urdf"  # a ros2_control block naming joint0 after the chain's joint0
    extra.write_text(text.replace("</robot>", '<ros2_control name="x" type="system"><joint name="joint0">'
                                              '<command_interface name="position"/></joint></ros2_control></robot>'))
    np.testing.assert_array_equal(urdf_velocity_limits(extra, names), v)
    missing = tmp_path / "missing.urdf"
    missing.write_text(text.replace(' velocity="2.6179938779914944"', "", 1))
    assert urdf_velocity_limits(missing, names) is None
    assert urdf_velocity_limits(MODELS_DIR / "ur5e.xml", names) is None


@pytest.mark.parametrize("name", sorted(LINES))
def test_singular_line_within_the_arms_limits_with_default_gains(name):
    path, kind, qs, d, duration = LINES[name]
    robot = load_robot(path)
    spec = tr.SingularSpec(kind, np.asarray(qs, float) * _D, np.asarray(d, float) * _D,
                           np.zeros(robot.nv), 0.0, duration, 1)
    if name == "ur5e":
        spec = spec._replace(q_singular=np.r_[spec.q_singular[:1], _ur5e_shoulder_q2(spec.q_singular),
                                              spec.q_singular[2:]])
    line = tr.singular_line(robot, spec, duration)
    limits = load_limits(MODELS_DIR / f"{name}_limits.json", robot.nv)
    metrics, log = simulate_jit(robot, paper(nv=robot.nv), line, mode("JD+CFS"), limits)
    assert not bool(metrics.diverged)
    assert float(np.min(np.abs(np.asarray(tr.det_j_along(robot, line, every=50).det_J)))) < 1e-2
    assert float(metrics.qd_ratio_max) <= 1.0 and float(metrics.qdd_ratio_max) <= 1.0, (
        f"{name}: peak ratios {float(metrics.qd_ratio_max):.3f}, {float(metrics.qdd_ratio_max):.3f}")


def _ur5e_shoulder_q2(q):
    """q2 [rad] putting the UR5e's wrist centre on the base axis: a2 c2 + a3 c23 + d5 s234 = 0."""
    from scipy.optimize import brentq
    return brentq(lambda x: -0.425 * np.cos(x) - 0.3922 * np.cos(x + q[2]) + 0.0997 * np.sin(x + q[2] + q[3]),
                  -170 * _D, -100 * _D)


def test_derived_real_plant_follows_its_rules():
    from fdc_jax.model import real_plant as rp
    nominal = load_robot(UR5E)
    derived = rp.derive_real_plant(nominal)
    real, m0, m1 = derived.robot, nominal.mj_model(), derived.robot.mj_model()
    assert real.nv == nominal.nv and len(derived.rules) == 5
    links = m0.body_mass > 0
    assert np.allclose(m1.body_mass[: m0.nbody][links], rp.MASS_SCALE * m0.body_mass[links], rtol=1e-12)
    assert np.allclose(m1.body_inertia[: m0.nbody][links], rp.INERTIA_SCALE * m0.body_inertia[links], rtol=1e-9)
    assert np.all(m0.dof_armature > 0)  # the UR5e's own rotor inertia, scaled
    assert np.allclose(m1.dof_armature, rp.ARMATURE_SCALE * m0.dof_armature, rtol=1e-12)
    assert np.all(m1.dof_damping > 0) and np.all(m1.dof_frictionloss > 0)
    pid = mujoco.mj_name2id(m1, mujoco.mjtObj.mjOBJ_BODY, "payload")
    moving = sum(m0.body_mass[b] for b in range(m0.nbody) if any(nominal.carries[b]))
    assert pid >= 0 and m1.body_mass[pid] == pytest.approx(rp.PAYLOAD_FRACTION * moving, rel=1e-12)
    # the same kinematics: the end effector is where the nominal one is
    q = np.random.default_rng(2).uniform(-2, 2, (4, 6))
    assert_terms_close(terms_at(real, q), terms_at(nominal, q), _TOL_F64, ("p", "R", "J"))


def test_study_config_takes_the_arm_from_its_model(tmp_path):
    from fdc_jax.studies.config_reader import load_study_config
    (tmp_path / "arm").mkdir()
    for f in ("panda.xml", "panda_limits.json"):
        (tmp_path / "arm" / f).write_text((MODELS_DIR / f).read_text())
    np.savez(tmp_path / "line.npz", t=np.zeros(2))  # existence is what the reader checks
    body = ('[study]\nnominal_model = "arm/panda.xml"\nsite = "tcp"\nduration = 0.1\n'
            '[design]\nkind = "sobol"\nn = 2\n[vary.f_cut]\nrange = [20.0, 200.0]\n'
            '[trajectories]\nfiles = ["line.npz"]\n')
    (tmp_path / "ok.toml").write_text(body)
    cfg = load_study_config(tmp_path / "ok.toml")  # paths relative to the config file
    assert cfg.study.nv == 7 and len(cfg.base.Ka) == 7 and len(cfg.limits.qdd_max_deg) == 7
    assert cfg.limits.qdd_max_deg == read_limits_deg(MODELS_DIR / "panda_limits.json")[1]
    bad = {"limits.qd_max_deg": body + "[limits]\nqd_max_deg = [180.0, 180.0, 180.0, 180.0, 180.0, 180.0]\n"
                                       "qdd_max_deg = 1000.0\n",
           "base.Ka": body + "[base]\nKa = [400.0, 400.0, 400.0, 400.0, 600.0, 600.0]\n"}
    (tmp_path / "own.toml").write_text(body.replace('files = ["line.npz"]', 'builtin = ["wrist"]\nrandom = { n = 2 }'))
    own = load_study_config(tmp_path / "own.toml")  # the arm's own lines and random crossings (studies.designs)
    assert own.trajectories.count == 3 and own.study.nv == 7
    for key, text in bad.items():
        (tmp_path / "bad.toml").write_text(text)
        with pytest.raises(ValueError, match=f"key '{key}'"):
            load_study_config(tmp_path / "bad.toml")
