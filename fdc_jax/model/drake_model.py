"""A `Robot`'s kinematic chain as a Drake `MultibodyPlant` (for the Drake peer); Drake is optional.

Drake's MJCF parser skips sites (the end effector of models/*.xml) and reads only part of MuJoCo's
MJCF, so the chain is rebuilt here from the compiled MuJoCo model, body by body in MuJoCo's
(parents-first) order (`fdc_jax.model.hinge_chain`), as `fdc_jax.model.pinocchio_model` does for
Pinocchio:

.. math::
    {}^{B(p)}X_b = {}^{B(p)}X_p \\, X(\\mathrm{pos}_b, \\mathrm{quat}_b), \\qquad
    {}^{B(p)}X_F = {}^{B(p)}X_b \\, X(\\mathrm{jnt\\_pos}, I)

with B(p) the Drake body that carries MuJoCo body p (the world, or the body of the last hinge
above it). A hinge of body b becomes a Drake body whose frame is the joint frame and a
`RevoluteJoint` about the hinge axis between the frame F on B(p) above and that body, with
MuJoCo's range as its position limits when the joint is limited; a body without a joint is
carried by B(p). The end-effector site becomes a `FixedOffsetFrame` of the same name.
Kinematics only: each body gets a unit placeholder inertia (the IK needs none).
"""

from __future__ import annotations

import numpy as np

from fdc_jax.model.hinge_chain import chain_bodies, compiled, rotation
from fdc_jax.model.robot import Robot


def _drake():
    try:
        import pydrake  # noqa: F401
    except ImportError:
        raise ImportError("the Drake peer needs Drake: pip install -e .[drake]") from None


def _transform(quat_wxyz, pos):
    from pydrake.math import RigidTransform, RotationMatrix
    return RigidTransform(RotationMatrix(rotation(quat_wxyz)), np.asarray(pos, dtype=np.float64))


def to_drake(robot: Robot):
    """The kinematic chain of `robot` (from its model file) as a finalized Drake `MultibodyPlant`.

    Args:
      robot: the arm; its model file is recompiled with MuJoCo C.

    Returns:
      (plant, frame): the continuous-time `MultibodyPlant` (positions = velocities = robot.nv,
      in MuJoCo's joint order) and its end-effector `Frame` (named robot.site).

    Raises:
      ImportError: without Drake (the optional `drake` extra).
      ValueError: for a joint that is not a hinge, a non-zero joint reference, or a joint order
        Drake does not keep.
    """
    _drake()
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import FixedOffsetFrame, RevoluteJoint, SpatialInertia, UnitInertia
    mj = compiled(robot)
    plant = MultibodyPlant(0.0)
    inertia = SpatialInertia(1.0, np.zeros(3), UnitInertia(1.0, 1.0, 1.0))  # placeholder: kinematics only
    carrier = {0: (plant.world_body(), RigidTransform())}  # MuJoCo body -> (Drake body, its frame in it)
    joints = []
    for c in chain_bodies(mj):
        body, placement = carrier[c.parent]
        placement = placement @ _transform(c.quat, c.pos)
        if c.joint is not None:
            child = plant.AddRigidBody(f"body_{c.joint}", inertia)
            F = plant.AddFrame(FixedOffsetFrame(f"{c.joint}_parent", body.body_frame(),
                                                placement @ RigidTransform(c.anchor)))
            joints.append(plant.AddJoint(RevoluteJoint(c.joint, F, child.body_frame(), c.axis, c.range[0],
                                                       c.range[1], 0.0)))
            body, placement = child, RigidTransform(-c.anchor)
        carrier[c.body] = (body, placement)
    body, placement = carrier[robot.site_body]
    site = robot.site_id
    frame = plant.AddFrame(FixedOffsetFrame(robot.site, body.body_frame(),
                                            placement @ _transform(mj.site_quat[site], mj.site_pos[site])))
    plant.Finalize()
    if plant.num_positions() != robot.nv or plant.num_velocities() != robot.nv:
        raise ValueError(f"the Drake chain has {plant.num_positions()} joints, the robot {robot.nv}")
    if [jt.position_start() for jt in joints] != list(range(robot.nv)):
        raise ValueError("Drake orders the chain's joints differently from MuJoCo")
    return plant, frame
