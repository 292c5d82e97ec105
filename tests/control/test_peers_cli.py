"""`fdc-jax simulate --controller X` on the 7-joint Panda for every peer X, nominal plant and (for
the QP peers) through NRIC on the derived real plant: exit 0, strict JSON, no divergence but for
the inverse-Jacobian hinf."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fdc_jax import cli
from fdc_jax.control import baselines as B
from fdc_jax.control.baselines.drake_ik import drake_available
from fdc_jax.control.baselines.pink_ik import pink_available
from fdc_jax.control.baselines.qp_ik import joint_ranges
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.sim.trajectories import SingularSpec, save_npz, singular_line

PANDA = MODELS_DIR / "panda.xml"
PEERS = (*B.BASELINES, *B.QP_PEERS)


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    """0.3 s of a line through the Panda's stretched elbow (q4 = -26.757 deg, q5 = 0), starting
    inside the joint ranges (from outside them Pink's QP has no solution)."""
    robot = load_robot(PANDA)
    q_star = np.deg2rad([0, 20, 0, 0, 0, 100, 45.0])
    q_star[3] = -np.arctan(0.0825 / 0.316) - np.arctan(0.0825 / 0.384)  # models/panda.xml's stretch
    spec = SingularSpec("elbow", q_star,
                        np.deg2rad([10, -10, 5, 15, 10, 10, 10.0]), np.zeros(7), 0.05, 0.2, 1)
    path = tmp_path_factory.mktemp("panda") / "elbow.npz"
    traj = singular_line(robot, spec, 0.3)
    lo, hi = joint_ranges(robot)
    assert np.all(np.asarray(traj.q0) > lo) and np.all(np.asarray(traj.q0) < hi)
    save_npz(traj, path)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("name", PEERS)
@pytest.mark.parametrize("nric", [False, True])
def test_simulate_every_peer_on_the_panda(crossing, tmp_path, name, nric):
    if name == "pink" and pink_available() is not None:
        pytest.skip(pink_available())
    if name == "drake" and drake_available() is not None:
        pytest.skip(drake_available())
    if nric and name not in B.QP_PEERS:
        pytest.skip("the JAX peers' real-plant runs are covered by test_baselines (Indy7)")
    out = tmp_path / "m.json"
    argv = ["simulate", "--model", str(PANDA), "--trajectory", str(crossing), "--controller", name, "--out", str(out)]
    assert cli.main(argv + (["--nric"] if nric else [])) == 0
    result = json.loads(out.read_text())
    assert result["nv"] == 7 and result["controller"].startswith(name)
    assert isinstance(result["diverged"], bool)
    if name != "hinf":  # J^-1 (J^+ here) blows up at the singularity: reported as diverged, still exit 0
        assert result["diverged"] is False
