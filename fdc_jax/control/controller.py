"""One shape for every controller: `Controller(init, step, dt)`, and the `StepLog` each step reports.

Like optax's `GradientTransformation(init, update)`, a controller is a pair of pure functions built
by a factory (`fdc.fdc(...)`, `baselines.hinf(...)`, `baselines.dls(...)`, `baselines.jt(...)`):

    state = controller.init(q0)
    state, log = controller.step(state, target)

and one `fdc_jax.sim.rollout.simulate(controller, trajectory, limits)` rolls any of them out. The
factories close over their robots, gains and configuration: build the controller inside the
function you `jit`, `vmap` or `grad`, so that the gains are traced there (a controller built
outside and passed in as a static argument would retrace for every gain value).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax

from fdc_jax.control.targets import TargetSample


class StepLog(NamedTuple):
    """What one step reports. "Judged" is the robot whose motion is scored: real if any, else nominal."""

    q: jax.Array  # (nv,) judged joint angles at the start of the step
    qd: jax.Array  # (nv,) judged joint velocities
    qdd: jax.Array  # (nv,) judged joint accelerations over the step
    q_n: jax.Array  # (nv,) nominal (reference) joint angles
    qd_n: jax.Array  # (nv,)
    qdd_n: jax.Array  # (nv,)
    e_pos: jax.Array  # (3,) judged position error p_des - p [m]
    e_rot: jax.Array  # (3,) judged orientation error log(R_des R^T) [rad]
    det_J: jax.Array  # () det J of the judged robot (w = sqrt(det(J J^T)) for nv > 6)
    tau: jax.Array  # (nv,) torque applied to the judged robot [N m]
    b: jax.Array  # () selective joint damping [N m s/rad] (0 for controllers without it)
    sat: jax.Array  # () spring scale that was applied (1 = unsaturated or no saturation)
    gov: jax.Array  # () share of the asked acceleration the governor took away (`governed_share`; 0 without one)


class Controller(NamedTuple):
    """A controller as two pure functions and its control period."""

    init: Callable[[jax.Array], Any]  # q0 (nv,) -> state: the robot(s) at rest at q0
    step: Callable[[Any, TargetSample], tuple[Any, StepLog]]  # (state, target) -> (state, log)
    dt: float  # [s] control period (static)
