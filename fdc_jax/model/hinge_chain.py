"""A `Robot`'s compiled MuJoCo chain, body by body, for rebuilding it in another library.

Pinocchio's and Drake's MJCF readers do not place models/*.xml's bodies the way MuJoCo does (and
Drake's skips sites), so `fdc_jax.model.pinocchio_model` and `fdc_jax.model.drake_model` rebuild
the chain from what MuJoCo compiled: each body's placement in its parent (pos_b, quat_b) and, for a
body with a hinge, the joint's anchor jnt_pos and axis in the body frame and its range. `chain_bodies`
walks it in MuJoCo's (parents-first) order and checks what both rebuilds assume: at most one joint
per body, hinges only, zero joint references.
"""

from __future__ import annotations

from typing import Iterator, NamedTuple

import mujoco
import numpy as np

from fdc_jax.model.robot import Robot


class ChainBody(NamedTuple):
    """One MuJoCo body of the chain."""

    body: int  # MuJoCo body id (>= 1)
    parent: int  # its parent's id (0: the world)
    quat: np.ndarray  # (4,) w x y z: orientation in the parent
    pos: np.ndarray  # (3,) origin in the parent [m]
    joint: str | None  # the hinge's name, None for a body without a joint
    anchor: np.ndarray | None  # (3,) jnt_pos in the body frame [m]
    axis: np.ndarray | None  # (3,) unit axis in the body frame
    range: tuple[float, float] | None  # (lo, hi) [rad]; (-inf, inf) for an unlimited hinge


def compiled(robot: Robot) -> mujoco.MjModel:
    """The robot's model file compiled by MuJoCo C."""
    return mujoco.MjModel.from_xml_path(str(robot.path))


def chain_bodies(mj: mujoco.MjModel) -> Iterator[ChainBody]:
    """The bodies of `mj` in MuJoCo's order, each with its hinge (if any).

    Args:
      mj: the compiled model.

    Yields:
      `ChainBody` for bodies 1 .. nbody - 1.

    Raises:
      ValueError: for a body with more than one joint, a joint that is not a hinge, or a non-zero
        joint reference.
    """
    for b in range(1, mj.nbody):
        joints = [j for j in range(mj.njnt) if mj.jnt_bodyid[j] == b]
        if len(joints) > 1:
            raise ValueError(f"body {b} has {len(joints)} joints; a serial hinge chain has at most one per body")
        placement = dict(body=b, parent=int(mj.body_parentid[b]), quat=np.asarray(mj.body_quat[b], float),
                         pos=np.asarray(mj.body_pos[b], float))
        if not joints:
            yield ChainBody(**placement, joint=None, anchor=None, axis=None, range=None)
            continue
        j = joints[0]
        if mj.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(f"joint {j} is not a hinge (type {int(mj.jnt_type[j])})")
        if mj.qpos0[mj.jnt_qposadr[j]] != 0.0:
            raise ValueError(f"joint {j} has a non-zero reference (qpos0 = {mj.qpos0[mj.jnt_qposadr[j]]})")
        lo, hi = (float(mj.jnt_range[j, 0]), float(mj.jnt_range[j, 1])) if mj.jnt_limited[j] else (-np.inf, np.inf)
        yield ChainBody(**placement, joint=mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}",
                        anchor=np.asarray(mj.jnt_pos[j], float), axis=np.asarray(mj.jnt_axis[j], float),
                        range=(lo, hi))


def rotation(quat_wxyz) -> np.ndarray:
    """(3, 3) rotation matrix of a w x y z unit quaternion (MuJoCo's convention)."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, dtype=np.float64))
    return R.reshape(3, 3)
