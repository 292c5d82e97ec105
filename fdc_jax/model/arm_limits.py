"""The joint ranges and torque limits a model file states (MuJoCo's own fields), per joint.

- position range: ``jnt_range`` where ``jnt_limited``, else unbounded (-inf, inf);
- torque limit tau_max_i > 0 [N m], symmetric (the smaller magnitude of an asymmetric range):
  the smallest of the joint's ``actuatorfrcrange`` (``jnt_actfrcrange`` where
  ``jnt_actfrclimited``) and the sum over the actuators on that joint of what each can give:
  ``|gear| x forcerange`` where ``forcelimited``, else ``|gear x gain| x ctrlrange`` for a motor
  (fixed gain, no bias) with ``ctrllimited``; an actuator with neither (a position servo without a
  force range) bounds nothing, so tau_max_i = inf.

`fdc_jax.control.limits` turns these into the optional fields of `Limits`; a limits file may
override them.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np


class ArmLimits(NamedTuple):
    """What a model states about its joints beyond eq. (3) (NumPy float64; inf where it says nothing)."""

    q_min: np.ndarray  # (nv,) [rad], -inf where unlimited
    q_max: np.ndarray  # (nv,) [rad], inf where unlimited
    tau_max: np.ndarray  # (nv,) [N m], inf where unlimited


def _magnitude(lo, hi) -> float:
    return float(min(abs(lo), abs(hi)))


def actuator_torque_limits(m: mujoco.MjModel) -> np.ndarray:
    """(njnt,) the torque each joint's limits and actuators allow [N m] (module docstring); inf where none."""
    tau = np.full(m.njnt, np.inf)
    total = np.zeros(m.njnt)
    bounded = np.ones(m.njnt, bool)
    driven = np.zeros(m.njnt, bool)
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) not in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)):
            continue
        j = int(m.actuator_trnid[a, 0])
        gear = abs(float(m.actuator_gear[a, 0]))
        driven[j] = True
        motor = int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED) and \
            int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
        if m.actuator_forcelimited[a]:
            total[j] += gear * _magnitude(*m.actuator_forcerange[a])
        elif motor and m.actuator_ctrllimited[a]:
            total[j] += gear * abs(float(m.actuator_gainprm[a, 0])) * _magnitude(*m.actuator_ctrlrange[a])
        else:
            bounded[j] = False
    tau = np.where(driven & bounded, total, tau)
    for j in range(m.njnt):
        if m.jnt_actfrclimited[j]:
            tau[j] = min(tau[j], _magnitude(*m.jnt_actfrcrange[j]))
    return tau


def arm_limits(m: mujoco.MjModel) -> ArmLimits:
    """The joint ranges and torque limits of a compiled hinge-chain model (one joint per dof).

    Args:
      m: the MuJoCo model (`fdc_jax.model.robot.Robot.mj_model()`).

    Returns:
      `ArmLimits`, each (nv,), in joint order.
    """
    limited = np.asarray(m.jnt_limited, bool)
    rng = np.asarray(m.jnt_range, float)
    q_min = np.where(limited, rng[:, 0], -np.inf)
    q_max = np.where(limited, rng[:, 1], np.inf)
    return ArmLimits(q_min=q_min, q_max=q_max, tau_max=actuator_torque_limits(m))


def urdf_velocity_limits(path, names) -> np.ndarray | None:
    """(len(names),) [rad/s] the ``<limit velocity>`` a URDF states for each of the joints `names`, or None
    unless the file is a URDF stating a positive one for every joint. MuJoCo's import keeps the ranges and
    the efforts but drops the velocities; a URDF states no accelerations, so these alone are not eq. (3)."""
    return _urdf_limit(path, names, "velocity")


DRAKE_ACCELERATION = "{http://drake.mit.edu}acceleration"  # Drake's URDF extension <limit drake:acceleration>


def urdf_acceleration_limits(path, names) -> np.ndarray | None:
    """(len(names),) [rad/s^2] the ``<limit drake:acceleration>`` a URDF written for Drake states for each
    of the joints `names` (Drake's own iiwa and Panda files do), or None as `urdf_velocity_limits`."""
    return _urdf_limit(path, names, DRAKE_ACCELERATION)


def _urdf_limit(path, names, attribute: str) -> np.ndarray | None:
    import xml.etree.ElementTree as ET
    if not str(path).lower().endswith(".urdf"):
        return None
    try:
        limits = {j.get("name"): j.find("limit") for j in ET.parse(path).getroot().findall("joint")}  # not
        # the joints that ros2_control and transmission blocks name
        v = [float(limits[n].get(attribute)) for n in names]
    except (ET.ParseError, OSError, KeyError, AttributeError, TypeError, ValueError):  # absent or not a number
        return None
    return np.array(v) if all(np.isfinite(v)) and min(v) > 0 else None
