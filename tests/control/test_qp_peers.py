"""The limits-aware QP peers: the JAX box QP against daqp, its bounds against Pink's limits, one IK
step against Pink's solve_ik, and Pink and the JAX peer on a wrist crossing at 0.5 x eq. (24)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.baselines.box_qp import box_qp, box_qp_residual
from fdc_jax.control.baselines.qp_ik import displacement_bounds, ik_qp, make_qp_gains
from fdc_jax.control.limits import paper_limits
from fdc_jax.control.impedance import pose_error
from fdc_jax.control.targets import TargetSample
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim.trajectories import wrist_fig5

from fdc_jax.control.baselines.pink_ik import PINK_PRIMAL_TOL, PINK_SOLVER, pink_problem
from fdc_jax.sim.qp_peers import simulate_pink, simulate_qp_jit

# Pink, Pinocchio and qpsolvers are imported by the tests, not at collection (see
# tests/model/test_pinocchio_model.py and tests/conftest.py).


@pytest.fixture(scope="module", autouse=True)
def peers_extra():
    """The optional peers extra, or a skip naming it."""
    pytest.importorskip("qpsolvers")
    pytest.importorskip("pink")

_TOL_QP = 1e-9  # box_qp vs daqp (primal tolerance 1e-12) on well-conditioned random problems, relative
_TOL_BOUNDS = 1e-15  # [rad] our bounds vs Pink's limit inequalities
_TOL_STEP = 1e-3  # relative, one IK step vs Pink 0.1 mm, 0.03 deg off: log6/Jlog6 vs our world-frame error, O(|theta|/2)
_TOL_REF = 2e-3  # [rad] q_ref of the JAX peer vs Pink over a 0.5 s wrist crossing, saturated
DT = 5e-4
LIMITS = paper_limits().scaled(0.5)


@pytest.fixture(scope="module")
def gains(nominal):
    return make_qp_gains(LIMITS, nominal)


def test_box_qp_matches_daqp_and_is_a_kkt_point():
    rng = np.random.default_rng(0)
    batch = []
    for _ in range(30):
        n = int(rng.integers(3, 8))
        A = rng.normal(size=(n + 2, n))
        H, c = A.T @ A + 1e-3 * np.eye(n), rng.normal(size=n)
        lb, ub = -rng.uniform(0.05, 1.0, n), rng.uniform(0.05, 1.0, n)
        import qpsolvers
        ref = qpsolvers.solve_qp(H, c, lb=lb, ub=ub, solver=PINK_SOLVER, primal_tol=PINK_PRIMAL_TOL)
        x = np.asarray(box_qp(jnp.asarray(H), jnp.asarray(c), jnp.asarray(lb), jnp.asarray(ub)))
        np.testing.assert_allclose(x, ref, rtol=0, atol=_TOL_QP * max(1.0, np.abs(ref).max()))
        assert float(box_qp_residual(H, c, lb, ub, x)) < 1e-12
        if n == 6:
            batch.append((H, c, lb, ub, x))
    H, c, lb, ub, x = (jnp.asarray(np.stack(v)) for v in zip(*batch))
    np.testing.assert_allclose(np.asarray(jax.vmap(box_qp)(H, c, lb, ub)), np.asarray(x), rtol=0, atol=1e-12)


def test_bounds_are_pinks_limits(nominal, gains):
    """Velocity, acceleration + braking, configuration: our (l, u) equal Pink's G dq <= h, near a range end."""
    q = np.deg2rad([170.0, -30, -100, 10, 160, -20])  # J1 5 deg and J5 15 deg from their ends
    dq_prev = DT * np.array([1.0, -0.5, 0.2, 0.0, 1.2, -0.1])
    configuration, _, _, limits, accel = pink_problem(nominal, gains, q)
    accel.set_last_integration(dq_prev / DT, DT)
    lo, hi = np.full(6, -np.inf), np.full(6, np.inf)
    for limit in limits:
        G, h = limit.compute_qp_inequalities(configuration, DT)
        for row, b in zip(G, h):
            j = int(np.flatnonzero(row)[0])
            hi[j], lo[j] = (min(hi[j], b), lo[j]) if row[j] > 0 else (hi[j], max(lo[j], -b))
    lb, ub = displacement_bounds(gains, jnp.asarray(q), jnp.asarray(dq_prev), DT)
    np.testing.assert_allclose(np.asarray(lb), lo, rtol=0, atol=_TOL_BOUNDS)
    np.testing.assert_allclose(np.asarray(ub), hi, rtol=0, atol=_TOL_BOUNDS)
    braking = DT * np.sqrt(2 * np.asarray(gains.qdd_max[0]) * (np.asarray(gains.q_max[0]) - q[0]))
    assert np.asarray(ub)[0] <= braking + 1e-18


def test_one_step_matches_pink_solve_ik(nominal, gains):
    """One period from rest with the acceleration bound lifted, so that the velocity bound is active
    on some joints and not on others."""
    import pinocchio as pin
    from pink import solve_ik
    gains = gains.replace(qdd_max=1e4 * gains.qdd_max)
    q = np.deg2rad([10.0, -20, -100, 15, -60, 30])
    t = robot_terms(nominal, jnp.asarray(q), jnp.zeros(6))
    p_t = np.asarray(t.p) + np.array([1e-4, -5e-5, 8e-5])
    R_t = np.asarray(jax.scipy.linalg.expm(jnp.asarray(np.cross(np.eye(3), [2e-4, 4e-4, -2e-4])))) @ np.asarray(t.R)
    z = jnp.zeros(3)
    target = TargetSample(p=jnp.asarray(p_t), R=jnp.asarray(R_t), v=z, w=z, a=z, dw=z)
    e, _ = pose_error(target, t, jnp.zeros(6))
    H, c = ik_qp(t.J, e, jnp.asarray(q), jnp.asarray(q), gains)
    lb, ub = displacement_bounds(gains, jnp.asarray(q), jnp.zeros(6), DT)
    ours = np.asarray(box_qp(H, c, lb, ub)) / DT
    configuration, task, tasks, limits, _ = pink_problem(nominal, gains, q)
    task.set_target(pin.SE3(R_t, p_t))
    theirs = solve_ik(configuration, tasks, DT, solver=PINK_SOLVER, damping=float(gains.damping), limits=limits,
                      primal_tol=PINK_PRIMAL_TOL)
    active = np.isclose(np.abs(theirs), np.asarray(gains.qd_max), rtol=1e-9)
    assert 1 <= active.sum() <= 5, (theirs, np.asarray(gains.qd_max))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=_TOL_STEP * np.abs(theirs).max())


def test_pink_and_jax_peer_keep_the_limits_and_agree_on_a_wrist_crossing(nominal, gains):
    traj = wrist_fig5(nominal, duration=0.5)
    m_qp, log_qp = simulate_qp_jit(nominal, gains, traj, LIMITS)
    m_pk, log_pk, ref = simulate_pink(nominal, gains, traj, LIMITS)
    assert ref.failed_step == -1 and not bool(m_pk.diverged) and not bool(m_qp.diverged)
    for m in (m_qp, m_pk):  # margin 0.95 of the judged limits, to the solvers' tolerance
        assert float(m.qd_ratio_max) <= 0.95 + 1e-6 and float(m.qdd_ratio_max) <= 0.95 + 1e-6
        assert float(m.time_outside_s) == 0.0
    np.testing.assert_allclose(np.asarray(log_qp.q_n), ref.q, rtol=0, atol=_TOL_REF)
    assert abs(float(m_qp.pos_err_mean_mm) - float(m_pk.pos_err_mean_mm)) < 0.05 * float(m_pk.pos_err_mean_mm) + 0.1
