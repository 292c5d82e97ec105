"""Robot terms of eq. (1), M(q) qddot + C(q, qdot) qdot + g(q) = tau, over MJX state.

Two backends share one interface, `robot_terms(robot, q, qdot, backend=...)`:

- ``"mjx"``: the MJX stage functions (kinematics -> com_pos -> crb -> com_vel -> rne, plus jac and
  jac_dot). MJX's engine, batched well on GPU.
- ``"chain"``: the same quantities written for a serial hinge chain in plain jnp (forward kinematics,
  composite Jacobians for M, one recursive Newton-Euler pass for C qdot and Jdot qdot, closed-form
  g). It reads the same `mjx.Model` fields, so vmapping over masses, inertias or damping works the
  same. XLA compiles it in seconds and it batches well on CPU, where MJX's generic tree scans do not
  (see benchmarks/RESULTS.md).

``"auto"`` picks ``"chain"`` on CPU and ``"mjx"`` elsewhere.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from fdc_jax._mjx import mjx
from mujoco.mjx._src import support as _mjx_support
from fdc_jax.robot import Robot

BACKENDS = ("auto", "chain", "mjx")


class RobotTerms(NamedTuple):
    """Kinematic and dynamic terms at (q, qdot); nv = 6 for the Indy7."""

    p: jax.Array  # (3,) end-effector (site) position, world frame [m]
    R: jax.Array  # (3, 3) end-effector orientation, world frame
    J: jax.Array  # (6, nv) geometric Jacobian, linear rows first, world frame
    Jdot_qdot: jax.Array  # (6,) Jdot(q, qdot) qdot: site acceleration at qddot = 0
    M: jax.Array  # (nv, nv) joint-space inertia, armature included
    coriolis: jax.Array  # (nv,) C(q, qdot) qdot
    gravity: jax.Array  # (nv,) g(q)
    det_J: jax.Array  # () det J, the paper's |J| (eq. 17)


def resolve_backend(backend: str) -> str:
    """Map ``"auto"`` to the backend that is fast on the default JAX platform."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend '{backend}': expected one of {', '.join(BACKENDS)}")
    if backend == "auto":
        return "chain" if jax.default_backend() == "cpu" else "mjx"
    return backend


def robot_terms(robot: Robot, q: jax.Array, qdot: jax.Array, backend: str = "auto") -> RobotTerms:
    """All terms of eq. (1) plus pose, Jacobian, Jdot qdot and det J at (q, qdot). Pure; vmappable."""
    backend = resolve_backend(backend)
    if backend == "chain":
        return _chain_terms(robot, q, qdot)
    return _mjx_terms(robot, q, qdot)


# --------------------------------------------------------------------------------------------
# MJX backend
# --------------------------------------------------------------------------------------------

def _mjx_terms(robot: Robot, q: jax.Array, qdot: jax.Array) -> RobotTerms:
    m = robot.model
    d = mjx.make_data(m)  # float64 fields under x64 whatever the model: cast to the state's dtype
    d = jax.tree_util.tree_map(
        lambda x: x.astype(q.dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, d)
    d = d.replace(qpos=q, qvel=qdot)
    d = mjx.kinematics(m, d)
    d = mjx.com_pos(m, d)
    d = mjx.crb(m, d)
    M = mjx.full_m(m, d)
    d = mjx.com_vel(m, d)
    bias = mjx.rne(m, d).qfrc_bias
    gravity = mjx.rne(m, d.replace(qvel=jnp.zeros_like(qdot), cvel=jnp.zeros_like(d.cvel))).qfrc_bias
    p = d.site_xpos[robot.site_id]
    jacp, jacr = mjx.jac(m, d, p, robot.site_body)
    djacp, djacr = _mjx_support.jac_dot(m, d, p, robot.site_body)
    J = jnp.concatenate([jacp.T, jacr.T], axis=0)
    Jdot_qdot = jnp.concatenate([djacp.T @ qdot, djacr.T @ qdot])
    terms = RobotTerms(p=p, R=d.site_xmat[robot.site_id].reshape(3, 3), J=J, Jdot_qdot=Jdot_qdot,
                       M=M, coriolis=bias - gravity, gravity=gravity, det_J=jnp.linalg.det(J))
    # Some MJX stages start from default-dtype zeros (float64 under x64): return the state's dtype.
    return jax.tree_util.tree_map(lambda x: x.astype(q.dtype), terms)


# --------------------------------------------------------------------------------------------
# Serial-chain backend
# --------------------------------------------------------------------------------------------

def quat_to_mat(qt: jax.Array) -> jax.Array:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = qt[0], qt[1], qt[2], qt[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def axis_angle_to_mat(axis: jax.Array, angle: jax.Array) -> jax.Array:
    """Rodrigues' formula, R = I + sin(t) [a]x + (1 - cos(t)) [a]x^2, for a unit axis a."""
    K = jnp.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]],
                  dtype=axis.dtype)
    return jnp.eye(3, dtype=axis.dtype) + jnp.sin(angle) * K + (1 - jnp.cos(angle)) * (K @ K)


class _Frames(NamedTuple):
    xpos: list  # per body (3,) frame origin
    xmat: list  # per body (3, 3)
    anchor: jax.Array  # (nv, 3) joint anchors
    axis: jax.Array  # (nv, 3) joint axes, world


def _forward_kinematics(robot: Robot, q: jax.Array) -> _Frames:
    """Body frames, joint anchors and axes (MuJoCo's mj_kinematics for a hinge chain)."""
    m = robot.model
    dt = q.dtype
    xpos = [jnp.zeros(3, dt)]
    xmat = [jnp.eye(3, dtype=dt)]
    anchors, axes = [None] * robot.nv, [None] * robot.nv
    jnt_of_body = {b: j for j, b in enumerate(robot.dof_body)}
    for b in range(1, len(robot.body_parent)):
        par = robot.body_parent[b]
        R = xmat[par] @ quat_to_mat(m.body_quat[b])
        x = xpos[par] + xmat[par] @ m.body_pos[b]
        j = jnt_of_body.get(b)
        if j is not None:
            anchor = x + R @ m.jnt_pos[j]
            axes[j] = R @ m.jnt_axis[j]
            R = R @ axis_angle_to_mat(m.jnt_axis[j], q[j] - m.qpos0[j])
            x = anchor - R @ m.jnt_pos[j]
            anchors[j] = anchor
        xpos.append(x)
        xmat.append(R)
    return _Frames(xpos, xmat, jnp.stack(anchors), jnp.stack(axes))


def site_pose(robot: Robot, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """End-effector position (3,) and rotation (3, 3) by the serial-chain forward kinematics."""
    fr = _forward_kinematics(robot, q)
    return _site(robot, fr)


def _site(robot: Robot, fr: _Frames):
    m, sb = robot.model, robot.site_body
    p = fr.xpos[sb] + fr.xmat[sb] @ m.site_pos[robot.site_id]
    R = fr.xmat[sb] @ quat_to_mat(m.site_quat[robot.site_id])
    return p, R


def _chain_terms(robot: Robot, q: jax.Array, qdot: jax.Array) -> RobotTerms:
    m = robot.model
    fr = _forward_kinematics(robot, q)
    p, R = _site(robot, fr)
    nb = len(robot.body_parent)
    carries = jnp.asarray(robot.carries, dtype=q.dtype)  # (nbody, nv), static
    A, O = fr.axis, fr.anchor

    # Geometric Jacobian of the site: columns a_j x (p - o_j) and a_j (joint j carries the site).
    mask = carries[robot.site_body]
    J = jnp.concatenate([jnp.cross(A, p - O).T, A.T], axis=0) * mask[None, :]

    # Body COMs and world inertia tensors.
    com = jnp.stack([fr.xpos[b] + fr.xmat[b] @ m.body_ipos[b] for b in range(nb)])  # (nb, 3)
    Rin = jnp.stack([fr.xmat[b] @ quat_to_mat(m.body_iquat[b]) for b in range(nb)])
    I_w = jnp.einsum("bik,bk,bjk->bij", Rin, m.body_inertia, Rin)  # (nb, 3, 3)

    # M = sum_b m_b Jv_b^T Jv_b + Jw_b^T I_b Jw_b, with Jv_b, Jw_b the COM Jacobians of body b.
    Jv = jnp.cross(A[None], com[:, None, :] - O[None]) * carries[:, :, None]  # (nb, nv, 3)
    Jw = A[None] * carries[:, :, None]
    M = (jnp.einsum("b,bix,bjx->ij", m.body_mass, Jv, Jv)
         + jnp.einsum("bix,bxy,bjy->ij", Jw, I_w, Jw) + jnp.diag(m.dof_armature))

    # g(q): tau_j = a_j . sum_{b carried by j} (c_b - o_j) x m_b (-gravity).
    fg = -m.body_mass[:, None] * m.opt.gravity[None, :]  # (nb, 3)
    sub_f = carries.T @ fg  # (nv, 3) total weight carried by each joint
    sub_n = carries.T @ jnp.cross(com, fg)  # (nv, 3) its moment about the origin
    gravity = jnp.sum(A * (sub_n - jnp.cross(O, sub_f)), axis=1)

    # One Newton-Euler pass at qddot = 0 without gravity: body rates, then C qdot and Jdot qdot.
    jnt_of_body = {b: j for j, b in enumerate(robot.dof_body)}
    zero = jnp.zeros(3, q.dtype)
    w, dw, acc = [zero], [zero], [zero]  # angular velocity, angular and origin acceleration
    for b in range(1, nb):
        par = robot.body_parent[b]
        j = jnt_of_body.get(b)
        if j is None:
            r = fr.xpos[b] - fr.xpos[par]
            w.append(w[par])
            dw.append(dw[par])
            acc.append(acc[par] + jnp.cross(dw[par], r) + jnp.cross(w[par], jnp.cross(w[par], r)))
            continue
        r = O[j] - fr.xpos[par]
        a_anchor = acc[par] + jnp.cross(dw[par], r) + jnp.cross(w[par], jnp.cross(w[par], r))
        wj = A[j] * qdot[j]
        wb = w[par] + wj
        dwb = dw[par] + jnp.cross(w[par], wj)
        r = fr.xpos[b] - O[j]
        w.append(wb)
        dw.append(dwb)
        acc.append(a_anchor + jnp.cross(dwb, r) + jnp.cross(wb, jnp.cross(wb, r)))
    w, dw, acc = jnp.stack(w), jnp.stack(dw), jnp.stack(acc)
    xpos = jnp.stack(fr.xpos)
    rc = com - xpos
    a_com = acc + jnp.cross(dw, rc) + jnp.cross(w, jnp.cross(w, rc))
    f = m.body_mass[:, None] * a_com
    Iw = jnp.einsum("bij,bj->bi", I_w, w)
    n = jnp.einsum("bij,bj->bi", I_w, dw) + jnp.cross(w, Iw) + jnp.cross(com, f)
    coriolis = jnp.sum(A * (carries.T @ n - jnp.cross(O, carries.T @ f)), axis=1)

    sb = robot.site_body
    rs = p - fr.xpos[sb]
    a_site = acc[sb] + jnp.cross(dw[sb], rs) + jnp.cross(w[sb], jnp.cross(w[sb], rs))
    Jdot_qdot = jnp.concatenate([a_site, dw[sb]])
    return RobotTerms(p=p, R=R, J=J, Jdot_qdot=Jdot_qdot, M=M, coriolis=coriolis,
                      gravity=gravity, det_J=jnp.linalg.det(J))


# --------------------------------------------------------------------------------------------
# Passive forces and forward dynamics
# --------------------------------------------------------------------------------------------

FRICTION_VELOCITY = 0.01  # [rad/s] width of the smooth Coulomb friction, tanh(qdot / v)


def passive_torque(robot: Robot, qdot: jax.Array) -> jax.Array:
    """Joint viscous damping and smooth Coulomb friction, -b qdot - f_c tanh(qdot / v) [N m]."""
    m = robot.model
    return -m.dof_damping * qdot - m.dof_frictionloss * jnp.tanh(qdot / FRICTION_VELOCITY)


def spd_solve(A: jax.Array, b: jax.Array) -> jax.Array:
    """Solve A x = b for a symmetric positive-definite A (Cholesky)."""
    return jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(A), b)


def forward_dynamics(terms: RobotTerms, tau: jax.Array) -> jax.Array:
    """qddot = M^-1 (tau - C qdot - g), eq. (1) solved for the acceleration."""
    return spd_solve(terms.M, tau - terms.coriolis - terms.gravity)
