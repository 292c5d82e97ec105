"""Self-checks of the NumPy/MuJoCo-C peer (`fdc_jax.sim.numpy_peer`).

Its robot terms against finite differences of MuJoCo kinematics and of the energies, its SO(3) log,
and the regulation behaviour the paper reports in Fig. 4 (SPD converges at k = 1e6, explicit PD
does not at k = 5000), plus the continuous spring-force bound of eq. (18).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fdc_jax.sim import numpy_peer as peer

_FD_STEP = 1e-6  # [rad] central-difference step
_FD_TOLERANCE = 1e-6  # absolute, on O(1) quantities
_DET_J_HOME = 0.055125  # |J| at the home posture
_OFFSET = (0.05, 0.05, 0.05)  # [m] regulation step, |.| = 86.6 mm


@pytest.fixture(scope="module")
def terms():
    return peer.MujocoTerms()


@pytest.fixture(scope="module")
def state():
    rng = np.random.default_rng(0)
    q = peer.home_q() + rng.uniform(-0.3, 0.3, 6)
    qd = rng.uniform(-1.0, 1.0, 6)
    return q, qd


def _pose(terms, q):
    t = terms(q, np.zeros(6))
    return t.p, t.R


def _potential(terms, q):
    """V(q) = -sum_b m_b g . c_b from MuJoCo's body COM positions."""
    m, d = terms.m, terms.d
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    return -float(np.sum(m.body_mass * (d.xipos @ m.opt.gravity)))


def test_det_J_at_home(terms):
    t = terms(peer.home_q(), np.zeros(6))
    assert t.det_J == pytest.approx(_DET_J_HOME, abs=1e-9)


def test_jacobian_matches_finite_differences(terms, state):
    q, qd = state
    t = terms(q, qd)
    h = _FD_STEP
    J_fd = np.zeros((6, 6))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        p1, R1 = _pose(terms, q + dq)
        p0, R0 = _pose(terms, q - dq)
        J_fd[:3, i] = (p1 - p0) / (2 * h)
        J_fd[3:, i] = peer.so3_log(R1 @ R0.T) / (2 * h)  # world-frame angular rate
    np.testing.assert_allclose(t.J, J_fd, atol=_FD_TOLERANCE)


def test_jacobian_rate_matches_finite_differences(terms, state):
    q, qd = state
    t = terms(q, qd)
    h = _FD_STEP
    J1 = terms(q + h * qd, qd).J
    J0 = terms(q - h * qd, qd).J
    np.testing.assert_allclose(t.Jdot_qd, (J1 - J0) / (2 * h) @ qd, atol=_FD_TOLERANCE)


def test_inertia_is_symmetric_and_matches_forward_dynamics(terms, state):
    q, qd = state
    t = terms(q, qd)
    np.testing.assert_allclose(t.M, t.M.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(t.M) > 0)
    # The staged terms reproduce MuJoCo's full pipeline: qacc = M^-1 (tau - C qd - g).
    m = terms.m
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q, qd
    d.qfrc_applied[:] = np.arange(1.0, 7.0)
    mujoco.mj_forward(m, d)
    qacc = np.linalg.solve(t.M, d.qfrc_applied - t.C_qd - t.gravity)
    np.testing.assert_allclose(qacc, d.qacc, rtol=1e-9, atol=1e-9)


def test_gravity_is_gradient_of_potential(terms, state):
    q, _ = state
    g = terms(q, np.zeros(6)).gravity
    h = _FD_STEP
    g_fd = np.array([(_potential(terms, q + h * e) - _potential(terms, q - h * e)) / (2 * h)
                     for e in np.eye(6)])
    np.testing.assert_allclose(g, g_fd, atol=1e-5)


def test_coriolis_matches_inertia_derivatives(terms, state):
    """C(q, qd) qd = Mdot qd - 1/2 d/dq (qd^T M qd), both by central differences of M."""
    q, qd = state
    t = terms(q, qd)
    h = _FD_STEP
    M = lambda x: terms(x, np.zeros(6)).M  # noqa: E731
    Mdot = (M(q + h * qd) - M(q - h * qd)) / (2 * h)
    dKE = np.array([qd @ (M(q + h * e) - M(q - h * e)) @ qd / (2 * h) for e in np.eye(6)])
    np.testing.assert_allclose(t.C_qd, Mdot @ qd - 0.5 * dKE, atol=1e-5)


@pytest.mark.parametrize("th", [0.0, 1e-9, 1e-3, 1.0, 2.5, np.pi - 1e-3, np.pi - 1e-9])
def test_so3_log_inverts_exp(th):
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    w = th * axis
    np.testing.assert_allclose(peer.so3_log(peer.so3_exp(w)), w, atol=1e-7)


def _regulation(terms, k, impedance, steps):
    q0 = peer.home_q()
    tgt = peer.regulation_targets(q0, _OFFSET, steps, terms)
    K = k * np.ones(6)
    return peer.peer_rollout(q0, **tgt, K=K, D=10 * peer.DT * K, b0=0.0, a=1.0, f_cut=np.inf,
                             impedance=impedance, joint_damping=False, terms=terms)


def test_spd_high_gain_regulation_converges(terms):
    r = _regulation(terms, 1e6, "spd", steps=201)  # 0.1 s
    assert r["metrics"]["pos_err_max_mm"] == pytest.approx(1e3 * np.linalg.norm(_OFFSET))
    assert np.linalg.norm(r["e_pos"][-1]) < 1e-6  # [m]
    assert np.linalg.norm(r["e_rot"][-1]) < 1e-6  # [rad]
    assert not r["metrics"]["diverged"]


def test_explicit_pd_diverges_at_moderate_gain(terms):
    """k = 5000 already exceeds the explicit-Euler bound set by the wrist inertia."""
    r = _regulation(terms, 5000.0, "explicit", steps=400)
    with np.errstate(all="ignore"):
        qd = np.linalg.norm(r["qd"], axis=1)
    grew = np.nanmax(qd) > 1e3 * max(np.nanmax(qd[:20]), 1e-3)
    assert r["metrics"]["diverged"] or grew


def test_continuous_saturation_bounds_spring_force(terms):
    q0 = peer.home_q()
    steps = 400
    tgt = peer.regulation_targets(q0, _OFFSET, steps, terms)
    g = peer.paper_gains(f_cut=100.0)
    r = peer.peer_rollout(q0, **tgt, **g, impedance="spd", joint_damping=True,
                          saturation="continuous", terms=terms)
    assert np.all(r["spring_force_norm"] <= g["f_cut"] * (1 + 1e-12))
    assert r["spring_force_norm"][0] == pytest.approx(g["f_cut"])  # saturated at the start
    assert not r["metrics"]["diverged"]


def test_rollout_validates_inputs(terms):
    q0 = peer.home_q()
    tgt = peer.regulation_targets(q0, _OFFSET, 3, terms)
    g = peer.paper_gains()
    with pytest.raises(ValueError, match="saturation"):
        peer.peer_rollout(q0, **tgt, **g, saturation="hard", terms=terms)
    with pytest.raises(ValueError, match="K"):
        peer.peer_rollout(q0, **tgt, **{**g, "K": np.ones(5)}, terms=terms)
    with pytest.raises(ValueError, match="R_des"):
        peer.peer_rollout(q0, **{**tgt, "R_des": tgt["R_des"][:2]}, **g, terms=terms)
