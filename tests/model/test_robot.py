"""Robot loading and robot terms, checked against independent references.

- MuJoCo C on the same model file (every `RobotTerms` field, both backends, both Indy7 models);
- the reference URDF of the Indy7 loaded by MuJoCo (forward kinematics, Jacobian, inertials);
- the closed-form det J and the table of SOURCE.md section 6 (singular and regular postures);
- central finite differences (Jdot qdot);
- vmap against a loop, and vmap over `mjx.Model` fields against MuJoCo C on an edited MjModel.

Compilation dominates the run time, so every batched check goes through one jitted, vmapped
function per (model, dtype, backend), at one batch size per backend (`_CHUNK`, inputs zero-padded
and split). MJX runs slowly on CPU once vmapped (about 0.1 s per state on two cores), so its checks
use fewer random states than the chain backend's (`_N_RANDOM`).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from fdc_jax.model.robot import RobotTerms
from fdc_jax.model.terms import forward_dynamics, passive_torque, robot_terms
from fdc_jax.model.robot import NOMINAL_MODEL, REAL_MODEL, load_robot, with_payload
# The MuJoCo C reference and its tolerances (the other test files import them from here too)
from fdc_jax.model.mujoco_reference import Q_MAX as _Q_MAX
from fdc_jax.model.mujoco_reference import RTOL_F32 as _RTOL_F32
from fdc_jax.model.mujoco_reference import TOL_F64 as _TOL_F64
from fdc_jax.model.mujoco_reference import mujoco_terms, random_states
# float32 against MuJoCo C (test_float32_matches_mujoco_c), relative to the largest entry: measured
# 1-4e-7 for p, R, J, M, C qdot and g, 9e-7 for det J, under _RTOL_F32 = 1e-5 (about 170 u)

BACKENDS = ("chain", "mjx")

_TOL_URDF = 1e-9  # models/indy7.xml vs the reference URDF, both in MuJoCo C [m, -]
_TOL_DET = 1e-10  # det J vs the closed form of SOURCE.md section 6 [m^3]
_TOL_SINGULAR_DET = 1e-12  # |det J| at an exact singularity [m^3]
_TOL_SINGULAR_DET_PUBLISHED = 1e-10
"""|det J| [m^3] at the same postures for indy7.xml as published.

Its frame rotations are 1.570796327 rad, pi/2 + 2.05e-10, so axes that are parallel in the ideal
arm are 1e-10 rad apart and det J keeps a residue of that order (measured up to 3e-11), which is
still 2e-9 of det J at home.
"""
_TOL_SINGULAR_SIGMA = 1e-9  # smallest singular value of J at an exact singularity (both arms)
_TOL_VMAP = 1e-12  # vmapped vs one-at-a-time evaluation (same arithmetic, other fusion)
_TOL_FORWARD = 1e-9  # forward dynamics vs MuJoCo's qacc [rad/s^2]
_FD_STEP = 1e-5  # [s] central-difference step of J along qdot
_TOL_FD = 1e-7  # Jdot qdot vs central differences: h^2 |d^3 J| ~ 1e-9, rounding eps / h ~ 1e-11

_CHUNK = {"chain": 64, "mjx": 16}  # rows of one compiled, vmapped evaluation per backend
_N_RANDOM = {"chain": 50, "mjx": 16}  # random states per check and backend

_A2, _A3, _E, _DELTA = 0.45, 0.35, 0.183, 0.0035  # [m] SOURCE.md section 6


# --------------------------------------------------------------------------------------------
# Jitted evaluations (one compile per model, dtype and backend) and MuJoCo C references
# --------------------------------------------------------------------------------------------

@functools.partial(jax.jit, static_argnames="backend")
def _batched_terms(robot, q, qd, backend):
    return jax.vmap(lambda q, qd: robot_terms(robot, q, qd, backend=backend))(q, qd)


_single_terms = jax.jit(robot_terms, static_argnames="backend")


def terms_at(robot, q, qd=None, backend="chain") -> RobotTerms:
    """`robot_terms` at the rows of q (n, nv) and qd, through `_batched_terms`; numpy, n rows."""
    q = np.atleast_2d(np.asarray(q))
    qd = np.zeros_like(q) if qd is None else np.atleast_2d(np.asarray(qd))
    n, chunk = len(q), _CHUNK[backend]
    pad = ((0, -n % chunk), (0, 0))
    q, qd = np.pad(q, pad), np.pad(qd, pad)
    outs = [_batched_terms(robot, jnp.asarray(q[i:i + chunk]), jnp.asarray(qd[i:i + chunk]), backend)
            for i in range(0, len(q), chunk)]
    return RobotTerms(*(np.concatenate([np.asarray(x) for x in f])[:n] for f in zip(*outs)))


def assert_terms_close(got: RobotTerms, want: RobotTerms, atol: float, fields=RobotTerms._fields):
    for name in fields:
        g, w = np.asarray(getattr(got, name), np.float64), np.asarray(getattr(want, name))
        assert g.shape == w.shape, f"{name}: shape {g.shape} != {w.shape}"
        err = np.max(np.abs(g - w))
        assert err <= atol, f"{name}: max |error| {err:.3e} > {atol:.0e}"


def fresh_mj_model(path) -> mujoco.MjModel:
    """A private MjModel to edit (Robot.mj_model() is cached and shared)."""
    return mujoco.MjModel.from_xml_path(str(path))


def det_J_closed_form(q: np.ndarray) -> np.ndarray:
    """det J of SOURCE.md section 6, for configurations q (n, 6) [rad]."""
    s2, s3, s4, s5 = (np.sin(q[:, k]) for k in (1, 2, 3, 4))
    c3, c4, c5 = (np.cos(q[:, k]) for k in (2, 3, 4))
    s23 = np.sin(q[:, 1] + q[:, 2])
    return -_A2 * (s5 * (_A3 * s3 - _E * c3 * s4) * (_A2 * s2 + _A3 * s23)
                   - _E * c5 * s2 * s4 * (_A2 * s3 * c4 - _DELTA * s4))


# --------------------------------------------------------------------------------------------
# The model file against the published robot description
# --------------------------------------------------------------------------------------------

def _urdf_model(shared_dir) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(shared_dir / "reference" / "indy7" / "indy7_nomesh.urdf"))


def test_kinematics_match_reference_urdf(nominal, shared_dir):
    """Site 'tcp' pose and Jacobian of indy7.xml equal those of the URDF's tcp body (MuJoCo C)."""
    u = _urdf_model(shared_dir)
    d = mujoco.MjData(u)
    tcp = mujoco.mj_name2id(u, mujoco.mjtObj.mjOBJ_BODY, "tcp")
    assert tcp >= 0 and u.nv == 6
    q, _ = random_states(seed=1, n=_N_RANDOM["chain"])
    ours = terms_at(nominal, q)
    for i, qi in enumerate(q):
        d.qpos[:] = qi
        mujoco.mj_kinematics(u, d)
        mujoco.mj_comPos(u, d)
        jacp, jacr = np.zeros((3, 6)), np.zeros((3, 6))
        mujoco.mj_jacBody(u, d, jacp, jacr, tcp)
        np.testing.assert_allclose(ours.p[i], d.xpos[tcp], rtol=0, atol=_TOL_URDF)
        np.testing.assert_allclose(ours.R[i], d.xmat[tcp].reshape(3, 3), rtol=0, atol=_TOL_URDF)
        np.testing.assert_allclose(ours.J[i], np.vstack([jacp, jacr]), rtol=0, atol=_TOL_URDF)


def test_inertials_match_reference_urdf(nominal, shared_dir):
    """indy7.xml carries the published masses, COMs and inertia tensors verbatim (SOURCE.md sec. 3)."""
    u, m = _urdf_model(shared_dir), nominal.mj_model()

    def tensor(model, b):
        Q = np.zeros(9)
        mujoco.mju_quat2Mat(Q, model.body_iquat[b])
        Q = Q.reshape(3, 3)
        return Q @ np.diag(model.body_inertia[b]) @ Q.T

    for k in range(7):
        name = f"link{k}"
        bu = mujoco.mj_name2id(u, mujoco.mjtObj.mjOBJ_BODY, name)
        bm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        assert bu >= 0 and bm >= 0, name
        np.testing.assert_allclose(m.body_mass[bm], u.body_mass[bu], rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(m.body_ipos[bm], u.body_ipos[bu], rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(tensor(m, bm), tensor(u, bu), rtol=0, atol=1e-9, err_msg=name)


# --------------------------------------------------------------------------------------------
# det J and the singular postures of SOURCE.md section 6
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
def test_det_J_matches_closed_form(nominal, backend):
    q, _ = random_states(seed=2, n=_N_RANDOM[backend])
    t = terms_at(nominal, q, backend=backend)
    np.testing.assert_allclose(t.det_J, det_J_closed_form(q), rtol=0, atol=_TOL_DET)
    np.testing.assert_allclose(t.det_J, np.linalg.det(t.J), rtol=0, atol=_TOL_DET)
    assert t.det_J.min() < -1e-2 and t.det_J.max() > 1e-2  # the sample spans both signs of det J


def _singular_postures(n: int = 5, seed: int = 3) -> dict[str, np.ndarray]:
    """Exact wrist, elbow and shoulder singularities, with q4 = 0 (mod 180 deg) as section 6 needs.

    Only kinematics use them, so q4 = 180 deg may lie beyond the +-175 deg joint limit.
    """
    rng = np.random.default_rng(seed)
    q = rng.uniform(-_Q_MAX, _Q_MAX, (3, n, 6))
    q4 = rng.choice([0.0, np.pi], n)
    wrist, elbow, shoulder = q
    wrist[:, 3], wrist[:, 4] = q4, 0.0
    elbow[:, 3], elbow[:, 2] = q4, 0.0
    # a2 sin q2 + a3 sin(q2 + q3) = 0, with |q2| small enough for a solution inside the limits.
    q2 = rng.uniform(-0.8, 0.8, n)
    shoulder[:, 1], shoulder[:, 2], shoulder[:, 3] = q2, np.arcsin(-_A2 * np.sin(q2) / _A3) - q2, q4
    return {"wrist": wrist, "elbow": elbow, "shoulder": shoulder}


# SOURCE.md section 6, numbers from MuJoCo: q [deg], det J [m^3] and its printed resolution,
# smallest singular value and its printed resolution. The shoulder row (0, 30, -70.01, 0, -90, 0)
# is left out: at the printed 0.01 deg its det J is 3e-6, not 0; test_singular_postures has the
# exact shoulder postures.
_SOURCE_TABLE = [
    ((0, 0, -90, 0, -90, 0), 0.055125, 0.188, 1e-3),  # home
    ((0, 0, -90, 0, 180, 0), 0.0, 0.0, 1e-3),
    ((0, 20, -90, 30, 0, 0), -0.005513, 0.022, 1e-3),  # q5 = 0, q4 != 0: not singular
    ((0, 20, -90, 90, 0, 0), -0.000099, 0.00049, 1e-5),  # near-singular
    ((0, 30, 0, 45, -90, 0), -0.023292, 0.056, 1e-3),  # q3 = 0, q4 != 0: not singular
    ((10, 20, -100, 30, -60, 40), 0.021730, 0.081, 1e-3),  # generic
]


@pytest.fixture(scope="module")
def ideal_nominal(nominal, tmp_path_factory):
    """indy7.xml with its frame rotations at exactly pi/2 instead of the published 1.570796327 rad."""
    text = NOMINAL_MODEL.read_text()
    assert text.count("1.570796327") == 8
    path = tmp_path_factory.mktemp("ideal") / "indy7_ideal.xml"
    path.write_text(text.replace("1.570796327", repr(np.pi / 2)))
    quat = nominal.model.body_quat
    # device_put to the same placement: an uncommitted array would compile _batched_terms again.
    return nominal.replace_model(body_quat=jax.device_put(mujoco.MjModel.from_xml_path(str(path)).body_quat,
                                                          quat.sharding))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("arm, det_tol", [("ideal_nominal", _TOL_SINGULAR_DET),
                                          ("nominal", _TOL_SINGULAR_DET_PUBLISHED)])
def test_singular_postures(arm, det_tol, backend, request):
    postures = _singular_postures()
    q = np.concatenate(list(postures.values()))
    # The same postures moved off the singular set by 0.1 rad (evaluated in the same call).
    both = terms_at(request.getfixturevalue(arm), np.concatenate([q, q + 0.1 * np.array([0, 1, 1, 1, 1, 0])]),
                    backend=backend)
    t, away = (RobotTerms(*(x[rows] for x in both)) for rows in (slice(0, len(q)), slice(len(q), None)))
    sigma = np.linalg.svd(t.J, compute_uv=False)[:, -1]
    start = 0
    for name, qs in postures.items():
        det, smin = t.det_J[start:start + len(qs)], sigma[start:start + len(qs)]
        start += len(qs)
        assert np.max(np.abs(det)) < det_tol, f"{name}: |det J| = {np.max(np.abs(det)):.1e}"
        assert np.max(smin) < _TOL_SINGULAR_SIGMA, f"{name}: sigma_min = {np.max(smin):.1e}"
    assert np.min(np.abs(away.det_J)) > 1e-6


@pytest.mark.parametrize("backend", BACKENDS)
def test_source_table(nominal, backend):
    q = np.deg2rad([row[0] for row in _SOURCE_TABLE])
    t = terms_at(nominal, q, backend=backend)
    sigma = np.linalg.svd(t.J, compute_uv=False)[:, -1]
    for (qdeg, det, smin, smin_res), det_i, sigma_i in zip(_SOURCE_TABLE, t.det_J, sigma):
        assert abs(det_i - det) <= 5e-7, f"q = {qdeg} deg: det J = {det_i:.7f}, table {det}"  # printed to 1e-6
        assert abs(sigma_i - smin) <= 0.5 * smin_res, f"q = {qdeg} deg: sigma_min = {sigma_i:.5f}, table {smin}"
    home = t.det_J[0]
    assert abs(home - 0.055125) < 1e-6 and sigma[0] > 0.1  # home is well away from singularity
    # Section 2's home TCP, to the published rpy's rounding (pi/2 + 2e-10 rad).
    np.testing.assert_allclose(t.p[0], [0.35, -0.1865, 0.5215], rtol=0, atol=_TOL_URDF)
    np.testing.assert_allclose(t.R[0] @ [0, 0, 1], [0, 0, -1], rtol=0, atol=_TOL_URDF)  # points down


# --------------------------------------------------------------------------------------------
# Both backends against MuJoCo C
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("model", ["nominal", "real"])
def test_terms_match_mujoco_c(model, backend, request):
    robot = request.getfixturevalue(model)
    q, qd = random_states(seed=4, n=_N_RANDOM[backend])
    assert_terms_close(terms_at(robot, q, qd, backend=backend), mujoco_terms(robot.mj_model(), q, qd),
                       atol=_TOL_F64)


@pytest.mark.parametrize("backend", BACKENDS)
def test_real_inertia_includes_armature(real, backend):
    """M of indy7_real.xml exceeds MuJoCo's M of the same model without armature by diag(armature)."""
    armature = real.mj_model().dof_armature
    assert np.all(armature > 0)
    m0 = fresh_mj_model(REAL_MODEL)
    m0.dof_armature[:] = 0.0
    q, qd = random_states(seed=5, n=8)
    dM = terms_at(real, q, qd, backend=backend).M - mujoco_terms(m0, q, qd).M
    np.testing.assert_allclose(dM, np.broadcast_to(np.diag(armature), dM.shape), rtol=0, atol=_TOL_F64)


# MJX on the nominal model compiles five times slower than on the real one (28 s against 6 s on
# two CPU cores), so float32 MJX runs on the real model only.
@pytest.mark.parametrize("path, backend", [(NOMINAL_MODEL, "chain"), (REAL_MODEL, "chain"), (REAL_MODEL, "mjx")],
                         ids=["nominal-chain", "real-chain", "real-mjx"])
def test_float32_matches_mujoco_c(path, backend):
    robot32 = load_robot(path, dtype=jnp.float32)
    q, qd = (x.astype(np.float32) for x in random_states(seed=6, n=_N_RANDOM[backend]))
    got = terms_at(robot32, q, qd, backend=backend)
    want = mujoco_terms(robot32.mj_model(), q.astype(np.float64), qd.astype(np.float64))
    for name in RobotTerms._fields:
        g, w = np.asarray(getattr(got, name), np.float64), getattr(want, name)
        scale = np.max(np.abs(w))
        err = np.max(np.abs(g - w))
        assert err <= _RTOL_F32 * scale, f"{name}: max |error| {err:.2e} > {_RTOL_F32:.0e} x {scale:.2e}"


@pytest.mark.parametrize("backend", ["chain", "mjx"])
def test_float32_stays_float32(backend):
    robot32 = load_robot(REAL_MODEL, dtype=jnp.float32)
    q, qd = (x.astype(np.float32) for x in random_states(seed=6, n=2))
    out = terms_at(robot32, q, qd, backend=backend)
    wrong = {k: str(v.dtype) for k, v in out._asdict().items() if v.dtype != np.float32}
    assert not wrong, f"fields not float32: {wrong}"


# --------------------------------------------------------------------------------------------
# Jdot qdot, backends against each other, vmap
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("model", ["nominal", "real"])
def test_jdot_qdot_matches_finite_differences(model, backend, request):
    """Jdot qdot = (J(q + h qdot) - J(q - h qdot)) / 2h @ qdot, to O(h^2)."""
    robot = request.getfixturevalue(model)
    n = _CHUNK[backend] // 2  # both displaced configurations in one evaluation
    q, qd = random_states(seed=7, n=n)
    h = _FD_STEP
    J = terms_at(robot, np.concatenate([q + h * qd, q - h * qd]), backend=backend).J
    fd = np.einsum("nij,nj->ni", (J[:n] - J[n:]) / (2 * h), qd)
    got = terms_at(robot, q, qd, backend=backend).Jdot_qdot
    assert np.max(np.abs(fd)) > 1.0  # the check has something to compare
    np.testing.assert_allclose(got, fd, rtol=0, atol=_TOL_FD)


@pytest.mark.parametrize("model", ["nominal", "real"])
def test_chain_equals_mjx(model, request):
    robot = request.getfixturevalue(model)
    q, qd = random_states(seed=8, n=_N_RANDOM["mjx"])
    assert_terms_close(terms_at(robot, q, qd, backend="chain"), terms_at(robot, q, qd, backend="mjx"),
                       atol=_TOL_F64)


@pytest.mark.parametrize("backend", BACKENDS)
def test_vmap_equals_loop(real, backend):
    q, qd = random_states(seed=9, n=3)
    batched = terms_at(real, q, qd, backend=backend)
    for i in range(len(q)):
        one = _single_terms(real, jnp.asarray(q[i]), jnp.asarray(qd[i]), backend=backend)
        row = RobotTerms(*(x[i] for x in batched))
        assert_terms_close(one, row, atol=_TOL_VMAP)


# --------------------------------------------------------------------------------------------
# vmap over mjx.Model fields, against MuJoCo C on an MjModel edited the same way
# --------------------------------------------------------------------------------------------

@functools.partial(jax.jit, static_argnames="backend")
def _terms_over_models(robot, body_mass, payload_mass, payload_com, payload_inertia, q, qd, backend):
    """Terms of `robot` with body masses (B, nbody), then a payload (B,), (B, 3), (B, 3), at (B, nv)."""
    def one(body_mass, mass, com, inertia, q, qd):
        edited = with_payload(robot.replace_model(body_mass=body_mass), mass, com, inertia)
        return robot_terms(edited, q, qd, backend=backend)
    return jax.vmap(one)(body_mass, payload_mass, payload_com, payload_inertia, q, qd)


_N_MODELS = 5


def _check_models_against_mujoco(robot, body_mass, payload_mass, com, inertia, backend, seed):
    """`_terms_over_models` equals MuJoCo C on the MjModel edited the same way; returns C's terms."""
    q, qd = random_states(seed=seed, n=_N_MODELS)
    got = _terms_over_models(robot, *(jnp.asarray(x) for x in (body_mass, payload_mass, com, inertia, q, qd)),
                             backend=backend)
    m = fresh_mj_model(robot.path)
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
    m.body_sameframe[bid] = 0  # MuJoCo C skips body_ipos of a body whose inertial frame was its own
    wants = []
    for i in range(_N_MODELS):
        m.body_mass[:] = body_mass[i]
        m.body_mass[bid], m.body_ipos[bid], m.body_inertia[bid] = payload_mass[i], com[i], inertia[i]
        wants.append(mujoco_terms(m, q[i], qd[i]))
        assert_terms_close(RobotTerms(*(x[i:i + 1] for x in got)), wants[-1], atol=_TOL_F64)
    return wants


@pytest.mark.parametrize("backend", BACKENDS)
def test_vmap_over_body_mass(real, backend):
    m0 = real.mj_model()
    bid = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_BODY, "payload")
    scale = np.random.default_rng(10).uniform(0.5, 2.0, (_N_MODELS, m0.nbody))
    body_mass = scale * m0.body_mass
    com, inertia = np.tile(m0.body_ipos[bid], (_N_MODELS, 1)), np.tile(m0.body_inertia[bid], (_N_MODELS, 1))
    wants = _check_models_against_mujoco(real, body_mass, body_mass[:, bid], com, inertia, backend, seed=11)
    # The edit matters: the model's own masses give another M.
    q, qd = random_states(seed=11, n=_N_MODELS)
    assert np.min(np.abs(mujoco_terms(m0, q, qd).M - np.concatenate([w.M for w in wants])).max(axis=(1, 2))) > 1e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_vmap_over_payload(real, backend):
    """with_payload vmapped over payload mass [kg], COM [m] and principal inertia [kg m^2]."""
    rng = np.random.default_rng(12)
    mass = np.array([0.0, 0.5, 1.0, 3.0, 7.0])  # up to the rated payload
    com = rng.uniform(-0.05, 0.05, (_N_MODELS, 3)) + [0.0, 0.0, 0.05]
    inertia = rng.uniform(1e-4, 2e-2, (_N_MODELS, 3))
    body_mass = np.tile(real.mj_model().body_mass, (_N_MODELS, 1))
    wants = _check_models_against_mujoco(real, body_mass, mass, com, inertia, backend, seed=13)
    # The edit matters: the real model's own payload (1 kg) gives another g(q) for every other mass.
    q, qd = random_states(seed=13, n=_N_MODELS)
    dg = np.abs(mujoco_terms(real.mj_model(), q, qd).gravity - np.stack([w.gravity[0] for w in wants])).max(axis=1)
    assert np.all((dg > 1e-2) | (mass == 1.0))


def test_payload_change_does_not_recompile(real):
    traces = []

    @jax.jit
    def gravity(robot, q):
        traces.append(None)
        return robot_terms(robot, q, jnp.zeros_like(q), backend="chain").gravity

    q = jnp.asarray(random_states(seed=14, n=1)[0][0])
    g = [gravity(with_payload(real, mass), q) for mass in (0.0, 2.0, 5.0)]
    # One trace, and one executable in jit's cache (a leaf placed differently would add one
    # without a new trace).
    assert len(traces) == 1 and gravity._cache_size() == 1
    assert not np.allclose(g[0], g[1]) and not np.allclose(g[1], g[2])


# --------------------------------------------------------------------------------------------
# Passive torque and forward dynamics
# --------------------------------------------------------------------------------------------

def test_passive_torque(real, nominal):
    b = np.array([2.0, 2.0, 1.5, 0.5, 0.5, 0.5])  # [N m s/rad], models/indy7_real.xml
    fc = np.array([6.0, 6.0, 4.0, 1.5, 1.5, 1.5])  # [N m]
    np.testing.assert_array_equal(real.mj_model().dof_damping, b)
    np.testing.assert_array_equal(real.mj_model().dof_frictionloss, fc)
    qd = np.array([1.0, -2.0, 0.5, -0.003, 0.001, 0.0])  # saturated, saturated, ..., linear range, 0
    want = -b * qd - fc * np.tanh(qd / 0.01)
    np.testing.assert_allclose(passive_torque(real, jnp.asarray(qd)), want, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(want[:3], -b[:3] * qd[:3] - fc[:3] * np.sign(qd[:3]), rtol=1e-12)
    # The viscous part is MuJoCo's damper force.
    m = fresh_mj_model(REAL_MODEL)
    d = mujoco.MjData(m)
    d.qvel[:] = qd
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qfrc_damper, -b * qd, rtol=1e-14)
    # Smooth at rest: d tau / d qdot = -b - fc / v.
    slope = jax.jacfwd(lambda v: passive_torque(real, v))(jnp.zeros(6))
    np.testing.assert_allclose(slope, np.diag(-b - fc / 0.01), rtol=1e-12)
    np.testing.assert_array_equal(passive_torque(nominal, jnp.asarray(qd)), np.zeros(6))
    # A wider friction (a smooth surrogate of the plant) changes only the width v.
    wide = dataclasses.replace(real, friction_velocity=0.1)
    np.testing.assert_allclose(passive_torque(wide, jnp.asarray(qd)), -b * qd - fc * np.tanh(qd / 0.1),
                               rtol=1e-14, atol=1e-14)
    slope = jax.jacfwd(lambda v: passive_torque(wide, v))(jnp.zeros(6))
    np.testing.assert_allclose(slope, np.diag(-b - fc / 0.1), rtol=1e-12)


_batched_forward_dynamics = jax.jit(jax.vmap(forward_dynamics))


def test_forward_dynamics_matches_mujoco(nominal):
    """qddot of eq. (1) at tau = 0 equals mj_forward's qacc (nominal: no passive forces, no actuators)."""
    m = nominal.mj_model()
    assert m.nu == 0 and not np.any(m.dof_damping) and not np.any(m.dof_frictionloss)
    q, qd = random_states(seed=15, n=_N_RANDOM["chain"])
    t = terms_at(nominal, q, qd, backend="chain")
    got = np.asarray(_batched_forward_dynamics(t, jnp.zeros_like(jnp.asarray(q))))
    d = mujoco.MjData(m)
    for i in range(len(q)):
        d.qpos[:], d.qvel[:] = q[i], qd[i]
        mujoco.mj_forward(m, d)
        assert d.nefc == 0  # no limit constraint: qacc is the unconstrained acceleration
        np.testing.assert_allclose(got[i], d.qacc, rtol=0, atol=_TOL_FORWARD)


# --------------------------------------------------------------------------------------------
# load_robot and friends: errors named in one line
# --------------------------------------------------------------------------------------------

_VALID = """
<mujoco>
  <worldbody>
    <body name="a">
      <joint name="j0" type="hinge" axis="0 0 1"/>
      <geom type="sphere" size="0.1" mass="1"/>
      <body name="b" pos="0.5 0 0">
        <joint name="j1" type="hinge" axis="0 1 0"/>
        <geom type="sphere" size="0.1" mass="1"/>
        <site name="tcp" pos="0.5 0 0"/>
      </body>
      <!-- sibling -->
    </body>
  </worldbody>
</mujoco>
"""

_INVALID = {
    # name: (edit of _VALID, pattern the one-line message must match)
    "malformed": (lambda s: s.replace("</worldbody>", ""), r"could not be loaded"),
    "slide": (lambda s: s.replace('name="j1" type="hinge"', 'name="j1" type="slide"'),
              r"\['j1 \(slide\)'\] are not hinges"),
    "ball": (lambda s: s.replace('name="j1" type="hinge" axis="0 1 0"', 'name="j1" type="ball"'),
             r"\['j1 \(ball\)'\] are not hinges"),
    "no_tcp": (lambda s: s.replace('name="tcp"', 'name="flange"'), r"no end-effector site or body named 'tcp'"),
    "branched": (lambda s: s.replace("<!-- sibling -->", '<body name="c" pos="0 0.5 0"><joint name="j2"/>'
                                     '<geom type="sphere" size="0.1" mass="1"/></body>'),
                 r"\['j2'\] are not on the chain .* second branch"),
}


def test_valid_inline_model_loads(tmp_path):
    """The base of the error cases below is itself valid, so each case fails for its one edit."""
    path = tmp_path / "valid.xml"
    path.write_text(_VALID)
    robot = load_robot(path)
    assert robot.nv == 2 and robot.site_body == mujoco.mj_name2id(
        robot.mj_model(), mujoco.mjtObj.mjOBJ_BODY, "b")


@pytest.mark.parametrize("case", list(_INVALID))
def test_load_robot_rejects(tmp_path, case):
    edit, pattern = _INVALID[case]
    path = tmp_path / f"{case}.xml"
    path.write_text(edit(_VALID))
    assert path.read_text() != _VALID
    with pytest.raises(ValueError, match=pattern) as exc:
        load_robot(path)
    assert "\n" not in str(exc.value)


def test_load_robot_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"model file not found: .*absent\.xml$") as exc:
        load_robot(tmp_path / "absent.xml")
    assert "\n" not in str(exc.value)


def test_with_payload_needs_payload_body(nominal):
    with pytest.raises(ValueError, match=r"no payload body named 'payload'"):
        with_payload(nominal, 1.0)


def test_unknown_backend(nominal):
    with pytest.raises(ValueError, match=r"unknown backend 'warp'"):
        robot_terms(nominal, jnp.zeros(6), jnp.zeros(6), backend="warp")


def test_float32_on_a_redundant_arm_carries_a_note():
    """float32 is shown to agree with float64 on the Indy7 only (benchmarks/precision.py): a 7-joint arm held in
    float32 gets the one-line caution, float64 or 6 joints get none."""
    from fdc_jax.model.robot import float32_note
    from testlib import REPO
    iiwa = REPO / "models" / "iiwa14.xml"
    note = float32_note(load_robot(iiwa, dtype=jnp.float32))
    assert "7-joint arm" in note and "judge in float64" in note and "\n" not in note
    assert float32_note(load_robot(iiwa, dtype=jnp.float64)) == ""
    assert float32_note(load_robot(dtype=jnp.float32)) == ""
