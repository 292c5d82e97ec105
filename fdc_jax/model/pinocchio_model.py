"""A `Robot`'s kinematic chain as a Pinocchio model (for the Pink peer); Pinocchio is optional.

Pinocchio's MJCF reader does not place models/*.xml's bodies the way MuJoCo does (see
`fdc_jax.sim.pinocchio_peer`), so the chain is rebuilt here from the compiled MuJoCo model, body by
body in MuJoCo's (parents-first) order:

.. math::
    {}^{j(p)}T_b = {}^{j(p)}T_p \\, T(\\mathrm{pos}_b, \\mathrm{quat}_b), \\qquad
    {}^{j(p)}T_{j} = {}^{j(p)}T_b \\, T(\\mathrm{jnt\\_pos}, I)

with j(p) the Pinocchio joint that carries MuJoCo body p; a hinge of body b becomes a revolute
joint about its axis (`JointModelRevoluteUnaligned`) at that placement, with MuJoCo's range as its
position limits when the joint is limited (else unbounded). The end-effector site becomes an
operational frame of the same name. Kinematics only: no inertias are copied (Pink needs none).
"""

from __future__ import annotations

import mujoco
import numpy as np

from fdc_jax.model.robot import Robot


def _pinocchio():
    try:
        import pinocchio
    except ImportError:
        raise ImportError("the Pink peer needs Pinocchio: pip install -e .[peers]") from None
    return pinocchio


def _se3(pin, quat_wxyz, pos):
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, dtype=np.float64))
    return pin.SE3(R.reshape(3, 3), np.asarray(pos, dtype=np.float64))


def to_pinocchio(robot: Robot):
    """The kinematic chain of `robot` (from its MJCF file) as a `pinocchio.Model`.

    Args:
      robot: the arm; its model file is recompiled with MuJoCo C.

    Returns:
      (model, frame_name): the `pinocchio.Model` (nq = nv = robot.nv, joints in MuJoCo's order)
      and the name of the end-effector frame.

    Raises:
      ImportError: without Pinocchio (the optional `peers` extra).
      ValueError: for a joint that is not a hinge, or a non-zero joint reference.
    """
    pin = _pinocchio()
    mj = mujoco.MjModel.from_xml_path(str(robot.path))
    model = pin.Model()
    carrier = {0: (0, pin.SE3.Identity())}  # MuJoCo body -> (Pinocchio joint, body frame in it)
    for b in range(1, mj.nbody):
        joint, placement = carrier[int(mj.body_parentid[b])]
        placement = placement * _se3(pin, mj.body_quat[b], mj.body_pos[b])
        joints = [j for j in range(mj.njnt) if mj.jnt_bodyid[j] == b]
        if len(joints) > 1:
            raise ValueError(f"body {b} has {len(joints)} joints; a serial hinge chain has at most one per body")
        if joints:
            j = joints[0]
            if mj.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ValueError(f"joint {j} is not a hinge (type {int(mj.jnt_type[j])})")
            if mj.qpos0[mj.jnt_qposadr[j]] != 0.0:
                raise ValueError(f"joint {j} has a non-zero reference (qpos0 = {mj.qpos0[mj.jnt_qposadr[j]]})")
            lo, hi = (mj.jnt_range[j] if mj.jnt_limited[j] else (-np.inf, np.inf))
            big = np.full(1, np.finfo(float).max)
            name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            joint = model.addJoint(joint, pin.JointModelRevoluteUnaligned(np.asarray(mj.jnt_axis[j], float)),
                                   placement * pin.SE3(np.eye(3), np.asarray(mj.jnt_pos[j], float)), name,
                                   big, big, np.array([max(lo, -big[0])]), np.array([min(hi, big[0])]))
            placement = pin.SE3(np.eye(3), -np.asarray(mj.jnt_pos[j], float))
        carrier[b] = (joint, placement)
    joint, placement = carrier[robot.site_body]
    site = robot.site_id
    model.addFrame(pin.Frame(robot.site, joint, placement * _se3(pin, mj.site_quat[site], mj.site_pos[site]),
                             pin.FrameType.OP_FRAME))
    if model.nq != robot.nv:
        raise ValueError(f"the Pinocchio chain has {model.nq} joints, the robot {robot.nv}")
    return model, robot.site
