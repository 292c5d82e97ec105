"""The real plant through NRIC, eqs. (6), (9) and (1), against MuJoCo C: a 400-step twin rollout.

The library's FDC rollout (JD+CFS with NRIC, started held, the real Indy7 with friction, armature
and a 2.5 kg payload) logs its nominal plant (q_n, qdot_n, qddot_n). The twin takes that nominal
motion as its only input and rebuilds everything downstream without the library: tau_c of eq. (9)
from MuJoCo C's mj_fullM and qfrc_bias on the nominal model, the held integral from MuJoCo C's
gravities, eq. (6) and its integral in NumPy, and the real plant advanced by `mujoco.mj_step`
(integrator Euler, implicit in damping). The library's smooth Coulomb friction
-f_c tanh(qdot / v), linearised at the next velocity, is given to MuJoCo as a per-step joint
damping (its slope) plus the applied torque that remains; MuJoCo's own frictionloss constraint is
switched off. q_r, qdot_r and tau_r must agree at every step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.model.robot import with_payload
from fdc_jax.sim.rollout import simulate_jit
from test_robot import fresh_mj_model
from testlib import wrist_line

T = 400  # steps (0.2 s)
PAYLOAD = (2.5, np.array([0.01, -0.02, 0.06]), np.array([0.004, 0.005, 0.003]))  # [kg], [m], [kg m^2]
# Both sides solve the same equations in float64; the difference is rounding, grown by the loop's
# gains over 400 steps.
_TOL_Q = 1e-9  # [rad]
_TOL_QD = 1e-7  # [rad/s]
_TOL_TAU = 1e-6  # relative to the largest |tau_r|


def _nominal_tau_c(m, q, qd, qdd):
    """Eq. (9), tau_c = M_n qddot_n + C_n qdot_n + g_n, from MuJoCo C."""
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q, qd
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M @ qdd + d.qfrc_bias


def _gravity(m, q):
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    return d.qfrc_bias.copy()


def _twin(nominal_m, real_m, gains, q0, q_n, qd_n, qdd_n, v):
    """The real plant under tau_c + eq. (6), stepped by mj_step; (q_r, qdot_r, tau_r), each (T, nv)."""
    Ka, Kp, Ki = (np.asarray(x) for x in (gains.Ka, gains.Kp, gains.Ki))
    damping, friction = real_m.dof_damping.copy(), real_m.dof_frictionloss.copy()
    real_m.dof_frictionloss[:] = 0.0
    real_m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    assert real_m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    dt = real_m.opt.timestep
    integral = (_gravity(real_m, q0) - _gravity(nominal_m, q0)) / (Ka * Ki)  # held at rest at q0
    d = mujoco.MjData(real_m)
    d.qpos[:], d.qvel[:] = q0, 0.0
    out = []
    for t in range(len(q_n)):
        qr, qdr = d.qpos.copy(), d.qvel.copy()
        e, edot = q_n[t] - qr, qd_n[t] - qdr
        tau = _nominal_tau_c(nominal_m, q_n[t], qd_n[t], qdd_n[t]) + Ka * (edot + Kp * e + Ki * integral)
        slope = friction / v * (1.0 - np.tanh(qdr / v) ** 2)
        real_m.dof_damping[:] = damping + slope  # MuJoCo's Euler: (M + dt D) qacc, D qdot taken implicitly
        d.qfrc_applied[:] = tau - friction * np.tanh(qdr / v) + slope * qdr
        mujoco.mj_step(real_m, d)
        integral = integral + dt * e
        out.append((qr, qdr, tau))
    return tuple(np.stack(x) for x in zip(*out))


def test_real_plant_and_nric_match_mujoco_c_over_400_steps(nominal, real):
    robot = with_payload(real, *(jnp.asarray(x) for x in PAYLOAD))
    traj = jax.tree_util.tree_map(jnp.asarray, wrist_line(T=T, q5_end_deg=-60.0))
    gains, config = paper(), mode("JD+CFS", nric=True, start="held")
    _, log = jax.device_get(simulate_jit(nominal, gains, traj, config, paper_limits(), real=robot))
    real_m = fresh_mj_model(real.path)
    bid = mujoco.mj_name2id(real_m, mujoco.mjtObj.mjOBJ_BODY, "payload")
    real_m.body_sameframe[bid] = 0  # MuJoCo C skips body_ipos of a body whose inertial frame was its own
    real_m.body_mass[bid], real_m.body_ipos[bid], real_m.body_inertia[bid] = PAYLOAD
    assert real_m.dof_frictionloss.max() > 0 and real_m.dof_damping.max() > 0 and real_m.dof_armature.max() > 0
    q_r, qd_r, tau_r = _twin(nominal.mj_model(), real_m, gains, np.asarray(traj.q0), log.q_n, log.qd_n, log.qdd_n,
                             real.friction_velocity)
    np.testing.assert_allclose(log.q, q_r, rtol=0, atol=_TOL_Q)
    np.testing.assert_allclose(log.qd, qd_r, rtol=0, atol=_TOL_QD)
    np.testing.assert_allclose(log.tau, tau_r, rtol=0, atol=_TOL_TAU * np.abs(tau_r).max())
    # The check can fail: the real plant moved, the loop worked against friction and the payload.
    assert np.abs(q_r[-1] - q_r[0]).max() > 0.1 and np.abs(log.q_n - q_r).max() > 1e-5
    assert np.all(np.abs(qd_r[1:]).max(axis=0) > 0)
