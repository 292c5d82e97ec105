"""A mismatched "real plant" for any arm, derived from its nominal model by documented rules.

The NRIC studies (paper section III-A, Fig. 2(b)) need a real plant P that differs from the
nominal model P_n the way a real arm differs from its description. models/indy7_real.xml is
written by hand for the Indy7; for any other arm without a real model file, `derive_real_plant`
applies these rules (ours, not the paper's) to the nominal model (the same MJCF/URDF, through
`mujoco.MjSpec` and `fdc_jax.model.published`). Every mismatch is sized by the arm's own inertia,
friction or mass, and none adds what the model already has:

1. inertia: every link's mass x `MASS_SCALE` (1.10) and inertia tensor x `INERTIA_SCALE` (1.30),
   its centre of mass moved `COM_SHIFT` (5 mm) along the link's z axis: the size of the
   differences between CAD inertials and identified ones;
2. rotor inertia: where the model has armature, `ARMATURE_SCALE` (1.2) x it; where it has none,
   `ARMATURE_FRACTION` (0.5) x the joint's own inertia at home, M_ii(home) of the nominal model
   (a geared joint's reflected rotor inertia, of the order of the link inertia it drives);
3. viscous friction: where the model has joint damping, `FRICTION_SCALE` (1.5) x it; where it has
   none, `VISCOUS_RATE` (1.0 1/s) x M_ii(home) [N m s/rad];
4. Coulomb friction: where the model has frictionloss, `FRICTION_SCALE` x it; where it has none,
   `COULOMB_ACCEL` (3.0 rad/s^2) x M_ii(home) [N m]; fdc_jax applies it as a smooth tanh
   (`fdc_jax.model.terms.passive_torque`);
5. payload: a body "payload" of `PAYLOAD_FRACTION` (5 %) of the moving links' mass (a 0.05 m solid
   sphere) `PAYLOAD_OFFSET` (0.04 m) beyond the end effector along its z axis, unless the model
   already has one; `fdc_jax.model.robot.with_payload` changes it per study.

In rules 3-4, M_ii(home) is the real plant's joint-space inertia at the home posture, rotor inertia
(rule 2) included, so the friction follows the arm's own joints (about 1-5 kg m^2 on a cobot's base
joints, 0.2-0.5 on its wrist, 1e-3 on a light 7-DOF wrist). The result says which rules were
applied (`RealPlant.rules`).

NRIC's gain Ka of eq. (6) must suit the real plant: the inner loop is stable for Ka dt / M_ii < 2
per joint, so eq. (25)'s Ka = 600 N m s/rad at 2 kHz needs M_ii > 0.15 kg m^2, and its bandwidth
is Ka / M_ii. Derived gains (`fdc_jax.control.sizing`) size Ka to the joint inertia of this plant
(or of the user's real model): rules 2 and 5 can make a light wrist's inertia many times the
model's, and Ka sized to the model would leave that joint a loop of a few rad/s.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from fdc_jax.model.ik import home_posture
from fdc_jax.model.mujoco_reference import mujoco_terms
from fdc_jax.model.published import compile_arm
from fdc_jax.model.robot import Robot, model_spec, robot_from_mj_model

MASS_SCALE = 1.10
INERTIA_SCALE = 1.30
COM_SHIFT = 0.005  # [m] along each link's z axis
VISCOUS_RATE = 1.0  # [1/s] damping = rate x M_ii(home)
COULOMB_ACCEL = 3.0  # [rad/s^2] Coulomb level = accel x M_ii(home)
ARMATURE_SCALE = 1.2  # where the model has armature
ARMATURE_FRACTION = 0.5  # where it has none: armature = fraction x M_ii(home)
FRICTION_SCALE = 1.5  # where the model has damping / frictionloss
PAYLOAD_FRACTION = 0.05  # payload mass / the moving links' mass
PAYLOAD_KG = 1.0  # [kg] the payload body of models/indy7_real.xml (a derived plant's: PAYLOAD_FRACTION)
PAYLOAD_RADIUS = 0.05  # [m] solid sphere
PAYLOAD_OFFSET = 0.04  # [m] beyond the end effector along its z axis


class RealPlant(NamedTuple):
    """A derived real plant and the rules that made it."""

    robot: Robot
    rules: tuple[str, ...]  # one line per rule applied, with the values


def _home_inertia(nominal: Robot) -> np.ndarray:
    q = home_posture(nominal)
    return np.diag(mujoco_terms(nominal.mj_model(), q, np.zeros_like(q), nominal.site).M[0]).copy()


def _fmt(x) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in np.asarray(x, float)) + "]"


def derive_real_plant(nominal: Robot, dtype=None) -> RealPlant:
    """The real plant of `nominal` by the rules of this module.

    Args:
      nominal: the nominal arm.
      dtype: float dtype of the plant's model (default: JAX's default float).

    Returns:
      `RealPlant` (robot, rules): `rules` lists what was applied, one line per rule with the values.
    """
    spec = model_spec(nominal.path, nominal.site)
    Mii = _home_inertia(nominal)
    rules = []

    moved = 0
    for body in spec.bodies[1:]:
        if body.mass <= 0:
            continue
        body.mass = body.mass * MASS_SCALE
        if np.all(np.isfinite(body.fullinertia)) and np.any(body.fullinertia != 0):
            body.fullinertia = np.asarray(body.fullinertia) * INERTIA_SCALE
        else:
            body.inertia = np.asarray(body.inertia) * INERTIA_SCALE
        body.ipos = np.asarray(body.ipos) + np.array([0.0, 0.0, COM_SHIFT])
        moved += 1
    rules.append(f"inertia: {moved} links, mass x{MASS_SCALE}, inertia tensor x{INERTIA_SCALE}, "
                 f"COM +{COM_SHIFT * 1e3:g} mm along the link z axis")

    m0 = nominal.mj_model()
    joints = [spec.joint(mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_JOINT, j)) for j in range(m0.njnt)]
    damping = np.array([j.damping[0] if np.ndim(j.damping) else j.damping for j in joints], float)
    friction = np.array([j.frictionloss for j in joints], float)
    armature = np.array([j.armature for j in joints], float)
    new_a = np.where(armature > 0, ARMATURE_SCALE * armature, ARMATURE_FRACTION * Mii)
    Mii = Mii + new_a - armature  # the real joints' inertia at home, rotor inertia included
    new_d = np.where(damping > 0, FRICTION_SCALE * damping, VISCOUS_RATE * Mii)
    new_f = np.where(friction > 0, FRICTION_SCALE * friction, COULOMB_ACCEL * Mii)
    for j, b, f, a in zip(joints, new_d, new_f, new_a):
        if np.ndim(j.damping):
            dmp = np.array(j.damping, float)
            dmp[0] = b
            j.damping = dmp
        else:
            j.damping = b
        j.frictionloss, j.armature = f, a
    rules.append(f"rotor inertia: armature x{ARMATURE_SCALE:g} where the model has it, else {ARMATURE_FRACTION:g} x "
                 f"M_ii(home): {_fmt(new_a)} kg m^2")
    rules.append(f"viscous friction: damping x{FRICTION_SCALE:g} where the model has it, else {VISCOUS_RATE:g} 1/s "
                 f"x M_ii(home): {_fmt(new_d)} N m s/rad")
    rules.append(f"Coulomb friction: frictionloss x{FRICTION_SCALE:g} where the model has it, else "
                 f"{COULOMB_ACCEL:g} rad/s^2 x M_ii(home): {_fmt(new_f)} N m")

    if spec.body("payload") is None:
        site = spec.site(nominal.site)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.asarray(site.quat, float))
        pos = np.asarray(site.pos, float) + R.reshape(3, 3) @ np.array([0.0, 0.0, PAYLOAD_OFFSET])
        moving = sum(float(m0.body_mass[b]) for b in range(m0.nbody) if any(nominal.carries[b]))
        kg = PAYLOAD_FRACTION * moving
        pb = site.parent.add_body(name="payload", pos=pos)
        pb.mass = kg
        pb.inertia = [0.4 * kg * PAYLOAD_RADIUS**2] * 3
        pb.explicitinertial = True
        rules.append(f"payload: {kg:.3g} kg ({PAYLOAD_FRACTION:g} x the moving links' {moving:.3g} kg), a sphere of "
                     f"{PAYLOAD_RADIUS:g} m, {PAYLOAD_OFFSET:g} m beyond the end effector '{nominal.site}'")
    else:
        rules.append("payload: the model's own body 'payload' kept")
    m = compile_arm(spec, nominal.site, f"model {nominal.path} (derived real plant)").model
    robot = robot_from_mj_model(m, f"{nominal.path}#derived-real", nominal.site, dtype=dtype, nv=nominal.nv)
    return RealPlant(robot, tuple(rules))


def real_plant_for(nominal: Robot, real_model=None, dtype=None) -> tuple[Robot, dict]:
    """The real plant of a study or command, and where it came from.

    `real_model` given: that file (same end effector and joint count as `nominal`). Else the
    hand-written models/indy7_real.xml for models/indy7.xml, and for any other arm the plant
    `derive_real_plant` makes from the nominal model (the rules applied are listed).

    Args:
      nominal: the nominal arm.
      real_model: real-plant model file, or None.
      dtype: float dtype of the plant's model (default: JAX's default float).

    Returns:
      (robot, `{"source": ..., "rules": [...]}`).

    Raises:
      ValueError: if `real_model` does not load as `load_robot` requires.
    """
    from fdc_jax.model.robot import NOMINAL_MODEL, REAL_MODEL, load_robot
    if real_model is not None:
        robot = load_robot(real_model, site=nominal.site, dtype=dtype, nv=nominal.nv)
        return robot, {"source": robot.path}
    if nominal.path == str(NOMINAL_MODEL.resolve()):
        return load_robot(REAL_MODEL, dtype=dtype), {"source": str(REAL_MODEL)}
    derived = derive_real_plant(nominal, dtype=dtype)
    return derived.robot, {"source": "derived from the nominal model", "rules": list(derived.rules)}
