"""Task-space pose trajectories at the control period: the paper's test paths, random families, files.

Every builder returns a `Trajectory` sampled at ``dt`` (default 0.5 ms, the 2 kHz of section IV)
with analytic velocities and accelerations. Two constructions are used:

- closed form in task space (regulation, non-singular path): p(t) and R(t) = exp(phi(t) n) R0,
  products of rotations about fixed world axes, so w and dw follow from phi', phi'';
- straight task-space lines through exactly singular poses (the singular paths, `singular_line`):
  p = P* + sigma L u_v, R = exp(sigma L u_w) R*, where (P*, R*) is the tcp pose at a singular
  posture q* and the twist u leans partly (tan = 0.5) into the direction J(q*) cannot produce. No
  joint motion follows such a line exactly through sigma = 0, which is what makes the paper's
  singular cases hard; `singular_crossing` keeps the milder alternative, the forward kinematics of
  a joint path through q*, which an exact-IK controller can follow.

Singular postures have q4 = 0, where the three conditions of the Indy7's det J are exact:
wrist q5 = 0 (axes 4 and 6 parallel), elbow q3 = 0 (arm stretched), shoulder
a2 sin q2 + a3 sin(q2 + q3) = 0 (wrist point above the base axis). The timing law is the
minimum-jerk quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, rest to rest; sigma runs -1 -> +1
(one pass) or -1 -> +1 -> -1 (two passes, C2 at the turn).

Built-in trajectories (nominal model, default arguments; joint angles in degrees; q* the singular
posture met at sigma = 0, d the joint step that sets the reachable part of the line and its length):

============  ==============================  ===================================  ========  ============
name          q* (singular posture)           d (reachable direction)              duration  crossings
============  ==============================  ===================================  ========  ============
regulation    -, home start                   constant target home + 5 cm on x,y,z  0.5 s    -
nonsingular   -, home start                   figure-eight 8 x 15 x 4 cm, tilt      6 s       min |det J|
                                              8 deg about x, 5 about y                        0.042
wrist_fig5    (0,-10,-110,0,0,0)              (10,5,-5,10,30,-10)                  4 s       1 (2.0 s)
wrist         as wrist_fig5                   as wrist_fig5, out and back          6 s       2 (1.5, 4.5 s)
elbow         (0,-50,0,0,-90,0)               (10,-10,0,0,-10,10); the lost side   6 s       2 (1.5, 4.5 s)
                                              leaves the workspace
shoulder      (0,37.87,-90,0,-90,0)           (20,-15,0,10,-10,10)                 6 s       2 (1.5, 4.5 s)
============  ==============================  ===================================  ========  ============

Files (`load_npz`, `save_npz`): ``t`` (T,) [s], ``p`` (T, 3) [m], ``quat`` (T, 4) [w, x, y, z];
optional ``v``, ``w`` (T, 3) [m/s, rad/s, world frame], ``a``, ``dw`` (T, 3), ``q0`` (nv,) [rad].
"""

from fdc_jax.sim.trajectories.along import PathIK, det_j_along
from fdc_jax.sim.trajectories.arm_paths import (ArmPath, arm_families, kind_lines, random_paths,
                                                   timed_spec)
from fdc_jax.sim.trajectories.files import (load_npz, mat_to_quat, rotation_vectors, save_npz, start_offset,
                                            starts_off_path)
from fdc_jax.sim.trajectories.joint_paths import from_joint_path, joint_path_kinematics
from fdc_jax.sim.trajectories.paper_paths import nonsingular, regulation
from fdc_jax.sim.trajectories.random_family import (KINDS, random_nonsingular, random_singular,
                                                    random_singular_specs, stack)
from fdc_jax.sim.trajectories.singular import (ELBOW_SPEC, LINE_SCALE, LOST_BLEND, SHOULDER_SPEC, WRIST_SPEC,
                                               SingularSpec, shoulder_q2, singular_crossing, singular_line,
                                               singular_paths, wrist_fig5)
from fdc_jax.sim.trajectories.timing import min_jerk, sweep
