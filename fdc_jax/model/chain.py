"""The serial-chain backend of `robot_terms`: a hinge chain in plain jnp.

Forward kinematics, composite Jacobians for M, one recursive Newton-Euler pass for C qdot and
Jdot qdot, closed-form g. It reads the same `mjx.Model` fields as MJX, so vmapping over masses,
inertias or damping works the same. XLA compiles it in seconds and it batches well on CPU, where
MJX's generic tree scans do not (benchmarks/RESULTS.md).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from fdc_jax.model import so3
from fdc_jax.model.robot import Robot, RobotTerms, singularity_measure
from fdc_jax.model.linalg import full_precision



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
        R = xmat[par] @ so3.quat_to_mat(m.body_quat[b])
        x = xpos[par] + xmat[par] @ m.body_pos[b]
        j = jnt_of_body.get(b)
        if j is not None:
            anchor = x + R @ m.jnt_pos[j]
            axes[j] = R @ m.jnt_axis[j]
            R = R @ so3.axis_angle(m.jnt_axis[j], q[j] - m.qpos0[j])
            x = anchor - R @ m.jnt_pos[j]
            anchors[j] = anchor
        xpos.append(x)
        xmat.append(R)
    return _Frames(xpos, xmat, jnp.stack(anchors), jnp.stack(axes))


def body_positions(robot: Robot, q: jax.Array) -> jax.Array:
    """World positions (nbody, 3) of every body frame origin at q (body 0 is the world), for drawing."""
    return jnp.stack(_forward_kinematics(robot, q).xpos)


@full_precision
def site_pose(robot: Robot, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """End-effector position (3,) and rotation (3, 3) by the serial-chain forward kinematics."""
    fr = _forward_kinematics(robot, q)
    return _site(robot, fr)


def _site(robot: Robot, fr: _Frames):
    m, sb = robot.model, robot.site_body
    p = fr.xpos[sb] + fr.xmat[sb] @ m.site_pos[robot.site_id]
    R = fr.xmat[sb] @ so3.quat_to_mat(m.site_quat[robot.site_id])
    return p, R


def chain_terms(robot: Robot, q: jax.Array, qdot: jax.Array) -> RobotTerms:
    """All terms of eq. (1) at (q, qdot) for a serial hinge chain. Pure; vmappable."""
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
    Rin = jnp.stack([fr.xmat[b] @ so3.quat_to_mat(m.body_iquat[b]) for b in range(nb)])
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
                      gravity=gravity, det_J=singularity_measure(J))


