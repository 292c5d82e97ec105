"""The QP peers through NRIC on the real plant: the real plant follows the peer's joint reference
(the JAX QP's, Pink's and Drake's) with FDC's NRIC gains for the arm, on the Indy7
(models/indy7_real.xml) and the Panda (its derived real plant), and `fdc-jax simulate --controller
qp|pink|drake --nric` exits 0."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fdc_jax import cli
from fdc_jax.control.config import DT
from fdc_jax.control.limits import load_limits, paper_limits
from fdc_jax.model.real_plant import real_plant_for
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.sim.qp_peers import simulate_drake, simulate_pink, simulate_qp_jit
from fdc_jax.sim.trajectories import SingularSpec, save_npz, singular_line, wrist_fig5
from fdc_jax.studies.peer_gains import fdc_nric_gains, qp_peer_gains

# Largest |q_r - q_ref| over a 0.4 s crossing. Measured 0.23 deg (Indy7, wrist, QP peer) and 0.11 deg
# (Panda, elbow) with FDC's NRIC gains; FDC's own real plant lags its nominal robot by 0.18 / 0.12 deg
# there. With eq. (25)'s fixed gains the Panda's light wrist loop reaches 2.9 x its acceleration limit.
FOLLOW_TOL = np.deg2rad(0.5)  # [rad]
MOVED = np.deg2rad(5.0)  # [rad] the reference moves at least this far: the test is not at rest
DURATION = 0.4  # [s]


def _panda_elbow(robot):
    q_star = np.deg2rad([0, 20, 0, 0, 0, 100, 45.0])
    q_star[3] = -np.arctan(0.0825 / 0.316) - np.arctan(0.0825 / 0.384)  # models/panda.xml's stretched elbow
    spec = SingularSpec("elbow", q_star, np.deg2rad([10, -10, 5, 15, 10, 10, 10.0]), np.zeros(7), 0.05, 0.3, 1)
    return singular_line(robot, spec, DURATION)


@pytest.fixture(scope="module", params=["indy7", "panda"])
def case(request):
    """(name, nominal, real plant, limits, trajectory)."""
    robot = load_robot(MODELS_DIR / f"{request.param}.xml")
    real, _ = real_plant_for(robot)
    if request.param == "indy7":
        return request.param, robot, real, paper_limits(), wrist_fig5(robot, duration=DURATION)
    limits = load_limits(MODELS_DIR / "panda_limits.json", nv=robot.nv)
    return request.param, robot, real, limits, _panda_elbow(robot)


def _check_follows(log, traj):
    q, q_ref = np.asarray(log.q), np.asarray(log.q_n)
    lag = np.abs(q - q_ref).max()
    assert np.abs(q_ref[-1] - q_ref[0]).max() > MOVED
    assert 1e-9 < lag <= FOLLOW_TOL, np.rad2deg(lag)  # > 0: the real plant, not the reference itself
    np.testing.assert_allclose(q[0], np.asarray(traj.q0), rtol=0, atol=1e-12)


def test_qp_peer_real_plant_follows_its_reference(case):
    name, robot, real, limits, traj = case
    gains = qp_peer_gains(limits, robot, real=True)
    for got, want in zip((gains.Ka, gains.Kp, gains.Ki), fdc_nric_gains(limits, robot)):
        np.testing.assert_array_equal(np.asarray(got), want)
    m, log = simulate_qp_jit(robot, gains, traj, limits, real=real)
    assert not bool(m.diverged)
    _check_follows(log, traj)
    m_nom, log_nom = simulate_qp_jit(robot, gains, traj, limits)  # the same reference without a real plant
    np.testing.assert_allclose(np.asarray(log.q_n), np.asarray(log_nom.q), rtol=0, atol=1e-12)
    assert float(m_nom.qdd_ratio_max) <= 0.95 + 1e-6


def test_pink_real_plant_follows_pinks_reference(case):
    pytest.importorskip("qpsolvers")
    pytest.importorskip("pink")
    name, robot, real, limits, traj = case
    gains = qp_peer_gains(limits, robot, real=True)
    m, log, ref = simulate_pink(robot, gains, traj, limits, real=real)
    assert ref.failed_step == -1 and not bool(m.diverged)
    np.testing.assert_array_equal(np.asarray(log.q_n), ref.q)  # the plant is given Pink's reference
    _check_follows(log, traj)


def test_drake_real_plant_follows_drakes_reference_within_the_limits(case):
    pytest.importorskip("pydrake.multibody.inverse_kinematics", reason="the optional drake extra is not installed")
    name, robot, real, limits, traj = case
    gains = qp_peer_gains(limits, robot, real=True)
    m, log, ref = simulate_drake(robot, gains, traj, limits, real=real)
    assert not bool(m.diverged)
    np.testing.assert_array_equal(np.asarray(log.q_n), ref.q)
    _check_follows(log, traj)
    a = np.asarray(gains.qdd_max)  # the reference keeps Drake's bounds (0.95 x the limits) to OSQP's tolerance
    assert np.all(np.abs(ref.qd) <= np.asarray(gains.qd_max) * (1 + 1e-9))
    assert np.all(np.abs(np.diff(np.vstack([np.zeros(robot.nv), ref.qd]), axis=0)) <= a * DT * (1 + 1e-9))


@pytest.mark.slow
@pytest.mark.parametrize("peer", ["qp", "pink", "drake"])
def test_simulate_qp_peers_nric_exits_0(case, tmp_path, peer):
    if peer == "pink":
        pytest.importorskip("pink")
    if peer == "drake":
        pytest.importorskip("pydrake.multibody.inverse_kinematics", reason="the optional drake extra is not installed")
    name, robot, real, limits, traj = case
    path = tmp_path / "path.npz"
    save_npz(traj, path)
    out = tmp_path / "m.json"
    argv = ["simulate", "--model", str(robot.path), "--trajectory", str(path), "--controller", peer, "--nric",
            "--out", str(out)]
    assert cli.main(argv) == 0
    result = json.loads(out.read_text())
    assert result["controller"] == f"{peer} + real plant" and "real_plant" in result
    assert result["diverged"] is False and "FDC's gains" in result["gains"]
