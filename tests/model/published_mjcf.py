"""Small MJCF arms written like published ones (MuJoCo Menagerie style), for the loading tests.

`arm_xml` writes an n-joint hinge chain with what published files carry and MJX refuses or FDC
does not use: an implicit integrator, collision geoms with a cylinder-box contact pair, position
actuators with force ranges, a camera and a light, a keyframe "home", optionally a two-finger
gripper (slide joints, a tendon, an equality constraint, an actuator on the tendon) and mesh
geoms whose files are missing.
"""

from __future__ import annotations

AXES = ("0 0 1", "0 1 0", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0")
# Link masses [kg] and lengths [m] of a cobot-sized arm with a light wrist (the last links).
MASSES = (4.0, 3.5, 2.5, 1.2, 0.6, 0.3, 0.15)
LENGTHS = (0.15, 0.35, 0.3, 0.12, 0.1, 0.08, 0.06)
FORCE = (80.0, 80.0, 40.0, 20.0, 9.0, 9.0, 5.0)  # [N m] actuator force ranges
RANGE = (2.9, 2.0, 2.8, 2.5, 2.6, 2.0, 3.0)  # [rad] symmetric joint ranges


def _link(i: int, n: int, meshes: bool, gripper: bool, inner: str) -> str:
    mass, length = MASSES[i], LENGTHS[i]
    inertial = "" if (meshes and i == 1) else \
        f'<inertial pos="0 0 {length / 2}" mass="{mass}" diaginertia="{mass * length**2 / 12 + 1e-4} ' \
        f'{mass * length**2 / 12 + 1e-4} {2e-4 * mass}"/>'
    mesh = f'<geom class="visual" mesh="link{i}"/>' if meshes else ""
    col = f'<geom class="collision" type="cylinder" size="0.04 {length / 2}" pos="0 0 {length / 2}" ' \
          f'name="col{i}"/>' if i == n - 1 else \
        f'<geom class="collision" type="capsule" fromto="0 0 0 0 0 {length}" size="0.04"/>'
    pos = "0 0 0.1" if i == 0 else f"0 0 {LENGTHS[i - 1]}"
    return (f'<body name="link{i}" pos="{pos}">{inertial}'
            f'<joint name="joint{i}" axis="{AXES[i]}" range="{-RANGE[i]} {RANGE[i]}" '
            f'damping="{0.5 if i < 3 else 0.1}"/>'
            f'{mesh}{col}{inner}</body>')


def arm_xml(n: int = 7, gripper: bool = False, meshes: bool = False, site: str = "tcp") -> str:
    """An n-joint (n <= 7) published-style MJCF (module docstring)."""
    last = LENGTHS[n - 1]
    tool = f'<site name="{site}" pos="0 0 {last + 0.05}"/>' if site else ""
    if gripper:
        tool += (f'<body name="hand" pos="0 0 {last}">'
                 '<inertial pos="0 0 0.03" mass="0.4" diaginertia="4e-4 4e-4 2e-4"/>'
                 '<geom class="collision" type="box" size="0.03 0.05 0.02"/>'
                 '<body name="left_finger" pos="0 0.02 0.06"><inertial pos="0 0 0.02" mass="0.05" '
                 'diaginertia="1e-5 1e-5 1e-6"/><joint name="finger_left" type="slide" axis="0 1 0" range="0 0.04"/>'
                 '<geom class="collision" type="box" size="0.005 0.005 0.02"/></body>'
                 '<body name="right_finger" pos="0 -0.02 0.06"><inertial pos="0 0 0.02" mass="0.05" '
                 'diaginertia="1e-5 1e-5 1e-6"/><joint name="finger_right" type="slide" axis="0 -1 0" range="0 0.04"/>'
                 '<geom class="collision" type="box" size="0.005 0.005 0.02"/></body></body>')
    inner = tool + '<camera name="wrist" pos="0 0 0.02"/>'
    for i in reversed(range(n)):
        inner = _link(i, n, meshes, gripper, inner)
    assets = "".join(f'<mesh name="link{i}" file="link{i}.stl"/>' for i in range(n)) if meshes else ""
    acts = "".join(f'<position name="act{i}" joint="joint{i}" kp="500" kv="50" forcerange="{-FORCE[i]} {FORCE[i]}"/>'
                   for i in range(n))
    gripper_parts = ""
    if gripper:
        acts += '<general name="grip" tendon="split" forcerange="-20 20" ctrlrange="0 255" gainprm="0.1"/>'
        gripper_parts = ('<tendon><fixed name="split"><joint joint="finger_left" coef="0.5"/>'
                         '<joint joint="finger_right" coef="0.5"/></fixed></tendon>'
                         '<equality><joint joint1="finger_left" joint2="finger_right"/></equality>')
    nq = n + (2 if gripper else 0)
    home = " ".join(["0.3", "-0.5", "0.2", "1.2", "0.1", "0.8", "0.4"][:n] + ["0.01"] * (nq - n))
    ctrl = " ".join(["0"] * (n + (1 if gripper else 0)))
    return f"""<mujoco model="published_arm">
  <compiler angle="radian" meshdir="assets" autolimits="true"/>
  <option integrator="implicit"/>
  <default>
    <default class="visual"><geom type="mesh" contype="0" conaffinity="0" group="2"/></default>
    <default class="collision"><geom group="3"/></default>
  </default>
  <asset>{assets}</asset>
  <worldbody>
    <light name="top" pos="0 0 2"/>
    <geom name="table" type="box" size="0.3 0.3 0.02" pos="0.5 0 0"/>
    {inner}
  </worldbody>
  <contact><pair geom1="col{n - 1}" geom2="table"/><exclude body1="link0" body2="link1"/></contact>
  {gripper_parts}
  <actuator>{acts}</actuator>
  <sensor><jointpos joint="joint0"/></sensor>
  <keyframe><key name="home" qpos="{home}" ctrl="{ctrl}"/></keyframe>
</mujoco>
"""


def write_arm(folder, name: str = "arm.xml", **kwargs):
    """Write `arm_xml(**kwargs)` to folder/name; return the path."""
    path = folder / name
    path.write_text(arm_xml(**kwargs))
    return path
