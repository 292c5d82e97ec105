"""A `Robot`'s kinematic chain as a Pinocchio model (for the Pink peer); Pinocchio is optional.

Pinocchio's MJCF reader does not place models/*.xml's bodies the way MuJoCo does (see
`fdc_jax.sim.pinocchio_peer`), so the chain is rebuilt here from the compiled MuJoCo model, body by
body in MuJoCo's (parents-first) order (`fdc_jax.model.hinge_chain`):

.. math::
    {}^{j(p)}T_b = {}^{j(p)}T_p \\, T(\\mathrm{pos}_b, \\mathrm{quat}_b), \\qquad
    {}^{j(p)}T_{j} = {}^{j(p)}T_b \\, T(\\mathrm{jnt\\_pos}, I)

with j(p) the Pinocchio joint that carries MuJoCo body p; a hinge of body b becomes a revolute
joint about its axis (`JointModelRevoluteUnaligned`) at that placement, with MuJoCo's range as its
position limits when the joint is limited (else unbounded). The end-effector site becomes an
operational frame of the same name. Kinematics only: no inertias are copied (Pink needs none).
"""

from __future__ import annotations

import numpy as np

from fdc_jax.model.hinge_chain import chain_bodies, compiled, rotation
from fdc_jax.model.robot import Robot


def _pinocchio():
    try:
        import pinocchio
    except ImportError:
        raise ImportError("the Pink peer needs Pinocchio: pip install -e .[peers]") from None
    return pinocchio


def _se3(pin, quat_wxyz, pos):
    return pin.SE3(rotation(quat_wxyz), np.asarray(pos, dtype=np.float64))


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
    mj = compiled(robot)
    model = pin.Model()
    carrier = {0: (0, pin.SE3.Identity())}  # MuJoCo body -> (Pinocchio joint, body frame in it)
    for c in chain_bodies(mj):
        joint, placement = carrier[c.parent]
        placement = placement * _se3(pin, c.quat, c.pos)
        if c.joint is not None:
            big = np.full(1, np.finfo(float).max)
            lo, hi = c.range
            joint = model.addJoint(joint, pin.JointModelRevoluteUnaligned(c.axis),
                                   placement * pin.SE3(np.eye(3), c.anchor), c.joint,
                                   big, big, np.array([max(lo, -big[0])]), np.array([min(hi, big[0])]))
            placement = pin.SE3(np.eye(3), -c.anchor)
        carrier[c.body] = (joint, placement)
    joint, placement = carrier[robot.site_body]
    site = robot.site_id
    model.addFrame(pin.Frame(robot.site, joint, placement * _se3(pin, mj.site_quat[site], mj.site_pos[site]),
                             pin.FrameType.OP_FRAME))
    if model.nq != robot.nv:
        raise ValueError(f"the Pinocchio chain has {model.nq} joints, the robot {robot.nv}")
    return model, robot.site
