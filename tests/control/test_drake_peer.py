"""The Drake peer's wiring: one DoDifferentialInverseKinematics period against an independent
inverse-Jacobian solve with the bounds lifted, and with them Drake keeps the velocity and
acceleration bounds and the commanded direction."""

from __future__ import annotations

import numpy as np
import pytest

import jax
import jax.numpy as jnp

from fdc_jax.control.config import DT
from fdc_jax.control.impedance import pose_error
from fdc_jax.control.limits import paper_limits
from fdc_jax.control.targets import TargetSample
from fdc_jax.model.terms import robot_terms
from fdc_jax.studies.peer_gains import qp_peer_gains

from fdc_jax.control.baselines.drake_ik import drake_problem  # imports Drake only when called

_TOL_STEP = 1e-3  # relative: Drake's log-of-rotation pose difference vs our world-frame error, O(|theta|/2)
_TOL_BOUND = 1e-9  # relative, Drake's solution vs its bounds (OSQP at DRAKE_OSQP_OPTIONS)


@pytest.fixture(scope="module", autouse=True)
def drake_extra():
    pytest.importorskip("pydrake.multibody.inverse_kinematics", reason="the optional drake extra is not installed")


def _step(nominal, gains, q, v_current, target):
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.inverse_kinematics import DoDifferentialInverseKinematics
    plant, frame, context, params = drake_problem(nominal, gains, q, DT)
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v_current)
    X = RigidTransform(RotationMatrix(np.asarray(target.R)), np.asarray(target.p))
    result = DoDifferentialInverseKinematics(plant, context, X, frame, params)
    return np.asarray(result.joint_velocities).ravel()


def _target(nominal, q, dp, dtheta):
    t = robot_terms(nominal, jnp.asarray(q), jnp.zeros(nominal.nv))
    R = np.asarray(jax.scipy.linalg.expm(jnp.asarray(np.cross(np.eye(3), dtheta)))) @ np.asarray(t.R)
    z = jnp.zeros(3)
    return t, TargetSample(p=jnp.asarray(np.asarray(t.p) + dp), R=jnp.asarray(R), v=z, w=z, a=z, dw=z)


def test_unbounded_step_is_the_inverse_jacobian_of_the_pose_difference(nominal):
    gains = qp_peer_gains(paper_limits(), nominal)
    gains = gains.replace(qd_max=1e6 * gains.qd_max, qdd_max=1e9 * gains.qdd_max)
    q = np.deg2rad([10.0, -20, -100, 15, -60, 30])
    t, target = _target(nominal, q, np.array([1e-5, -5e-6, 8e-6]), np.array([2e-5, 4e-5, -2e-5]))
    e, _ = pose_error(target, t, jnp.zeros(6))
    want = np.linalg.solve(np.asarray(t.J), np.asarray(e) / DT)  # alpha = 1: J v = V
    got = _step(nominal, gains, q, np.zeros(6), target)
    np.testing.assert_allclose(got, want, rtol=0, atol=_TOL_STEP * np.abs(want).max())


def test_bounded_step_keeps_the_bounds_and_the_direction(nominal):
    gains = qp_peer_gains(paper_limits().scaled(0.5), nominal)
    q = np.deg2rad([10.0, -20, -100, 15, -60, 30])
    t, target = _target(nominal, q, np.array([2e-3, -1e-3, 1e-3]), np.zeros(3))
    e, _ = pose_error(target, t, jnp.zeros(6))
    u = np.linalg.solve(np.asarray(t.J), np.asarray(e) / DT)  # the dead-beat joint velocity
    v_current = 0.5 * np.min(np.asarray(gains.qd_max) / np.abs(u)) * u  # already moving along it
    v = _step(nominal, gains, q, v_current, target)
    qd_max, box = np.asarray(gains.qd_max), DT * np.asarray(gains.qdd_max)
    assert np.all(np.abs(v) <= qd_max * (1 + _TOL_BOUND))
    assert np.all(np.abs(v - v_current) <= box * (1 + _TOL_BOUND))
    assert np.any(np.isclose(np.abs(v - v_current), box, rtol=1e-6))  # the acceleration bound is active
    twist, V = np.asarray(t.J) @ v, np.asarray(e) / DT
    alpha = twist @ V / (V @ V)
    assert 0 < alpha < 1  # the speed is scaled ...
    np.testing.assert_allclose(twist, alpha * V, rtol=0, atol=_TOL_STEP * np.abs(alpha * V).max())  # ... not the direction
