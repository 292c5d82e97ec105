"""The peers on any nv >= 6: the pseudo-inverse and the null-space posture pull against NumPy, the
6-joint gains unchanged, and every peer tracking a line on the 7-joint Panda (nominal plant)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control import baselines as B
from fdc_jax.control.baselines.common import null_space_velocity, pseudo_inverse_solve
from fdc_jax.control.limits import load_limits
from fdc_jax.control.targets import Trajectory
from fdc_jax.model.ik import home_posture
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim.rollout import simulate_baseline_jit

_TOL_PINV = 1e-10  # relative, J^+ u vs numpy.linalg.pinv
_TOL_NULL = 1e-9  # |J qd_N| / |qd_N|
PANDA = MODELS_DIR / "panda.xml"
JAX_PEERS = ("hinf", "dls", "dls_adaptive", "jt")


@pytest.fixture(scope="module")
def panda():
    return load_robot(PANDA)


def test_pseudo_inverse_is_the_plain_solve_at_six_joints_and_pinv_above():
    rng = np.random.default_rng(1)
    J6, u = rng.normal(size=(6, 6)), rng.normal(size=6)
    np.testing.assert_array_equal(np.asarray(pseudo_inverse_solve(jnp.asarray(J6), jnp.asarray(u))),
                                  np.asarray(jnp.linalg.solve(jnp.asarray(J6), jnp.asarray(u))))
    J7 = rng.normal(size=(6, 7))
    ref = np.linalg.pinv(J7) @ u
    np.testing.assert_allclose(np.asarray(pseudo_inverse_solve(jnp.asarray(J7), jnp.asarray(u))), ref,
                               rtol=0, atol=_TOL_PINV * np.abs(ref).max())


def test_null_space_velocity_moves_no_task_coordinate(panda):
    q = jnp.asarray(home_posture(panda)) + 0.1
    q_rest = jnp.asarray(home_posture(panda))
    J = np.asarray(robot_terms(panda, q, jnp.zeros(7)).J)
    qd = np.asarray(null_space_velocity(jnp.asarray(J), q, q_rest, 2.0))
    ref = (np.eye(7) - np.linalg.pinv(J) @ J) @ (-2.0 * np.asarray(q - q_rest))
    np.testing.assert_allclose(qd, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert np.linalg.norm(J @ qd) < _TOL_NULL * np.linalg.norm(qd)
    assert np.linalg.norm(qd) > 1e-3  # the pull is not trivially zero here


def test_six_joint_defaults_unchanged_and_sized_to_the_arm(nominal, panda):
    for name in JAX_PEERS:
        for plant in B.PLANTS:
            a, b = B.default_gains(name, plant=plant), B.default_gains(name, plant=plant, robot=nominal)
            for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
                np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
            g = B.default_gains(name, plant=plant, robot=panda)
            assert g.Ka.shape == (7,) if hasattr(g, "Ka") else g.K.shape == (7,)
    np.testing.assert_array_equal(np.asarray(B.default_gains("dls").Ka), [400, 400, 400, 400, 600, 600])
    with pytest.raises(ValueError, match="'Ka'.*shape"):
        B.make_dls_gains(Ka=np.ones(6), nv=7)


def _panda_line(panda, steps=600, dt=5e-4) -> Trajectory:
    """A 4 cm quintic line from the Panda's home pose, constant orientation."""
    q0 = home_posture(panda)
    t = robot_terms(panda, jnp.asarray(q0), jnp.zeros(7))
    tau = np.arange(steps) / (steps - 1)
    dur = (steps - 1) * dt
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / dur
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / dur**2
    d, z = np.array([0.03, -0.02, 0.02]), np.zeros((steps, 3))
    return jax.tree_util.tree_map(jnp.asarray, Trajectory(
        t=np.arange(steps) * dt, p=np.asarray(t.p) + s[:, None] * d, R=np.tile(np.asarray(t.R), (steps, 1, 1)),
        v=ds[:, None] * d, w=z, a=dds[:, None] * d, dw=z, q0=q0))


@pytest.mark.slow
@pytest.mark.parametrize("name", JAX_PEERS)
def test_every_peer_tracks_a_line_on_the_panda(panda, name):
    limits = load_limits(MODELS_DIR / "panda_limits.json", nv=7)
    traj = _panda_line(panda)
    met, log = simulate_baseline_jit(name, panda, B.default_gains(name, plant="nominal", robot=panda), traj, limits)
    bound = 10.0 if name == "jt" else 1.0  # [mm]; J^T lags (the 6-joint tests allow it 10 mm too)
    assert not bool(met.diverged)
    assert float(met.pos_err_max_mm) < bound, float(met.pos_err_max_mm)
    if name == "dls":  # the pull keeps the self-motion nearer q0 than none
        _, free = simulate_baseline_jit(name, panda, B.default_gains(name, plant="nominal", robot=panda), traj,
                                        limits, config=B.default_config(name, null_gain=0.0))
        pulled, drifted = (float(jnp.linalg.norm(x.q[-1] - traj.q0)) for x in (log, free))
        assert pulled < drifted, (pulled, drifted)
