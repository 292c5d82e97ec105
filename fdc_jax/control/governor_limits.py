"""The governor's joint-range and torque box (our addition, not the paper's; off by default).

`ControllerConfig.governor_range_torque` narrows the governor's box of eq. (3)
(`fdc_jax.control.governor.acceleration_box`, or the "jerk" box) so that the nominal robot of
eq. (5) also stays inside the arm's joint ranges and torque limits (`Limits.q_min`, `q_max`,
`tau_max`, from the model or a limits file). Priorities, highest first: eq. (3), the range, the
torque; the range box is clipped into eq. (3)'s, so it is never empty, and the torque step stays
inside it.

**Range: braking before the ends.** With a = m qddot_max (margin m) the deceleration the box
always allows, a joint can stop before q_max if it moves no faster than the braking speed of the
room left. Eq. (5) is explicit Euler, q_{t+1} = q_t + dt qdot_t, so the rate chosen now moves the
joint after the next step; with the room c = q_max - (q_t + dt qdot_t) the next velocity is bounded by

.. math::
    \\dot q_{t+1} \\le V(c) = \\max\\{x : dt\\,x + \\max(x, 0)^2 / (2a) \\le c\\}
                 = \\frac{2 a c}{\\sqrt{a^2 dt^2 + 2 a c} + a\\,dt}\\quad (c \\ge 0), \\qquad c / dt\\quad (c < 0),

the discrete form of the |v| <= sqrt(2 a d) braking bound of QP inverse kinematics
(`fdc_jax.control.governor.stopping_rate`), and its mirror at q_min. As accelerations:
u_r = (V(c_max) - qdot) / dt, l_r = (-V(c_min) - qdot) / dt, clipped into the box of eq. (3).

Guarantee (nominal plant): from rest inside the range (and m qdot_max >= m qddot_max dt, true of
any real limits), q_min <= q_t <= q_max at every step, with eq. (3) kept as before. Braking at a
from a state that met the bound meets it again one step later (dt (v - a dt) + (v - a dt)^2 / (2a)
<= v^2 / (2a)), and that braking is inside the box of eq. (3), so the range box never has to be
clipped; the bound gives q_{t+2} <= q_max. From outside the range it brakes at a and returns.

**Torque: the segment toward free fall.** The nominal torque is tau = M qddot + h, h = c + g
(eq. 9), affine in qddot. With y the governed acceleration (inside the box B of eq. (3) and the
range) and y_0 = clip(-M^{-1} h, B) the point of B nearest the free-fall acceleration (zero torque
when it lies in B), the output is

.. math::
    y_0 + s^* (y - y_0), \\qquad s^* = \\max\\{s \\in [0, 1] : |M (y_0 + s (y - y_0)) + h| \\le m\\,\\tau_{max}\\},

in closed form per joint (tau is affine in s), the smallest over joints. It lies in B (a convex
box holding y and y_0), so eq. (3) and the range are kept as before, and it changes y only as much
as the torque needs, along one direction (the torque polytope itself, not a box approximation of
it). Guarantee: |tau_i| <= m tau_max_i at every step where y_0 keeps the bound, which holds
whenever the free-fall acceleration -M^{-1} h lies in B (tau(y_0) = 0). Where it does not (gravity
beyond the torque limit, or a box too narrow to reach free fall), s* = 0 and the output is y_0:
the least torque-seeking point of B it can find (the torque limit has the lowest priority). On the
real plant under NRIC (eq. 6) none of this is guaranteed, as for eq. (3).

Gradients: both boxes are smooth in (q, qdot) where the clips do not bind (infinite ends are
handled with a double `where`, so they give finite gradients).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax.control.governor import stopping_rate
from fdc_jax.control.limits import Limits
from fdc_jax.model.linalg import spd_solve


def _stopping_speed(room: jax.Array, a: jax.Array, dt: float) -> jax.Array:
    """V(room) of the module docstring; inf where room is inf (an end that is not there)."""
    finite = jnp.isfinite(room)
    return jnp.where(finite, stopping_rate(jnp.where(finite, room, 0.0), a, dt), jnp.inf)


def range_box(lo: jax.Array, hi: jax.Array, q: jax.Array, qd: jax.Array, q_min: jax.Array, q_max: jax.Array,
              a: jax.Array, dt: float) -> tuple[jax.Array, jax.Array]:
    """[lo, hi] narrowed so that the next velocity keeps the braking bound of the joint range.

    Args:
      lo, hi: (nv,) the box of eq. (3) [rad/s^2].
      q, qd: (nv,) nominal joint angles and velocities now [rad, rad/s].
      q_min, q_max: (nv,) joint range [rad] (+-inf: none).
      a: (nv,) braking deceleration, m qddot_max [rad/s^2]; dt: control period [s].

    Returns:
      (lo', hi'), each (nv,), lo <= lo' <= hi' <= hi.
    """
    q_next = q + dt * qd  # eq. (5): where the joint is after this step, whatever the acceleration
    v_up = _stopping_speed(q_max - q_next, a, dt)
    v_dn = -_stopping_speed(q_next - q_min, a, dt)
    return jnp.clip((v_dn - qd) / dt, lo, hi), jnp.clip((v_up - qd) / dt, lo, hi)


def torque_scale(y: jax.Array, lo: jax.Array, hi: jax.Array, M: jax.Array, bias: jax.Array,
                 tau_max: jax.Array) -> jax.Array:
    """y moved toward y_0 = clip(-M^{-1} bias, lo, hi) until |M qddot + bias| <= tau_max (module docstring).

    Args:
      y: (nv,) the governed acceleration [rad/s^2], inside the box from lo to hi.
      lo, hi: (nv,) the box it was governed into.
      M: (nv, nv) nominal joint-space inertia; bias: (nv,) c + g [N m].
      tau_max: (nv,) the torque bound, margin included [N m] (inf: none).

    Returns:
      (nv,) y_0 + s* (y - y_0), inside [lo, hi].
    """
    y0 = jnp.clip(-spd_solve(M, bias), lo, hi)
    t0 = M @ y0 + bias
    t1 = M @ y + bias
    dt_ = t1 - t0
    over = jnp.abs(t1) > tau_max
    edge = jnp.where(t1 > 0, tau_max, -tau_max)
    safe = jnp.where(over & (dt_ != 0), dt_, 1.0)
    s_i = jnp.where(over, jnp.clip((edge - t0) / safe, 0.0, 1.0), 1.0)
    s = jnp.where(jnp.all(jnp.abs(t0) <= tau_max), jnp.min(s_i), 0.0)
    return jnp.where(s >= 1.0, y, y0 + s * (y - y0))  # y itself, bit for bit, where the torque allows it


def narrow_to_range(lo: jax.Array, hi: jax.Array, q: jax.Array, qd: jax.Array, limits: Limits,
                     dt: float, margin: float) -> tuple[jax.Array, jax.Array]:
    """The box of eq. (3) narrowed by `range_box` where `limits` has a range: `govern`'s `narrow`."""
    if limits.q_min is not None:
        lo, hi = range_box(lo, hi, q, qd, limits.q_min, limits.q_max, margin * limits.qdd_max, dt)
    return lo, hi


def torque_finish(y: jax.Array, lo: jax.Array, hi: jax.Array, M: jax.Array, bias: jax.Array, limits: Limits,
                  margin: float) -> jax.Array:
    """`torque_scale` with margin x `limits.tau_max` where `limits` has torque limits: `govern`'s `finish`."""
    if limits.tau_max is None:
        return y
    return torque_scale(y, lo, hi, M, bias, margin * limits.tau_max)


def check_range_torque_limits(limits: Limits | None) -> None:
    """Raise (one line) unless `limits` has a joint range or torque limits for the governor to keep."""
    if limits is None or (limits.q_min is None and limits.tau_max is None):
        raise ValueError("governor_range_torque needs joint ranges or torque limits in the Limits "
                         "(q_min_deg / q_max_deg / tau_max in the limits file, or the model's)")
