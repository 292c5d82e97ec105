"""The governor's joint-range and torque box (our addition, not the paper's; off by default).

`ControllerConfig.governor_range_torque` narrows the governor's box of eq. (3)
(`fdc_jax.control.governor.acceleration_box`, or the "jerk" box) so that the nominal robot of
eq. (5) also stays inside the arm's joint ranges and torque limits (`Limits.q_min`, `q_max`,
`tau_max`, from the model or a limits file). Priorities, highest first: eq. (3), the range, the
torque; each later box is clipped into the one before, so it is never empty.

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

**Torque: a box through M.** The nominal torque is tau = M qddot + c + g (eq. 9). Joint i's torque
is bounded over the box [l, u] of the other joints by their worst case, r_i = sum_{j != i} |M_ij|
max(|l_j|, |u_j|), so

.. math::
    \\frac{-m\\tau_{max,i} - h_i + r_i}{M_{ii}} \\le \\ddot q_i \\le \\frac{m\\tau_{max,i} - h_i - r_i}{M_{ii}},
    \\qquad h = c + g,

a box approximation of the polytope |M qddot + h| <= m tau_max (exact for a diagonal M,
conservative by the off-diagonal worst case otherwise). Guarantee: where each joint's interval is
not empty and meets the range box, every acceleration in the result keeps |tau_i| <= m tau_max_i.
Not guaranteed where it cannot be: gravity (or the off-diagonal worst case) alone beyond the
limit makes the interval empty; then it is taken as its midpoint -h_i / M_ii and clipped into the
range box (the torque limit has the lowest priority). On the real plant under NRIC (eq. 6) none of
this is guaranteed, as for eq. (3).

Gradients: both boxes are smooth in (q, qdot) where the clips do not bind (infinite ends are
handled with a double `where`, so they give finite gradients).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax.control.governor import stopping_rate
from fdc_jax.control.limits import Limits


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


def torque_box(lo: jax.Array, hi: jax.Array, M: jax.Array, bias: jax.Array,
               tau_max: jax.Array) -> tuple[jax.Array, jax.Array]:
    """[lo, hi] narrowed so that |M qddot + bias| <= tau_max for every qddot in it (module docstring).

    Args:
      lo, hi: (nv,) the box so far [rad/s^2].
      M: (nv, nv) nominal joint-space inertia; bias: (nv,) c + g [N m].
      tau_max: (nv,) the torque bound, margin included [N m] (inf: none).

    Returns:
      (lo', hi'), each (nv,), inside [lo, hi].
    """
    absM = jnp.abs(M)
    Mii = jnp.diagonal(M)
    w = jnp.maximum(jnp.abs(lo), jnp.abs(hi))
    r = absM @ w - jnp.diagonal(absM) * w  # the other joints' worst case
    lt = (-tau_max - bias + r) / Mii
    ut = (tau_max - bias - r) / Mii
    empty = lt > ut
    mid = -bias / Mii
    lt, ut = jnp.where(empty, mid, lt), jnp.where(empty, mid, ut)
    return jnp.clip(lt, lo, hi), jnp.clip(ut, lo, hi)


def range_torque_box(lo: jax.Array, hi: jax.Array, q: jax.Array, qd: jax.Array, M: jax.Array,
                     bias: jax.Array, limits: Limits, dt: float, margin: float) -> tuple[jax.Array, jax.Array]:
    """The box of eq. (3), then `range_box` (if `limits` has a range), then `torque_box` (if it has
    torque limits, times `margin`): what `governor.govern(..., narrow=...)` clips into."""
    if limits.q_min is not None:
        lo, hi = range_box(lo, hi, q, qd, limits.q_min, limits.q_max, margin * limits.qdd_max, dt)
    if limits.tau_max is not None:
        lo, hi = torque_box(lo, hi, M, bias, margin * limits.tau_max)
    return lo, hi


def check_range_torque_limits(limits: Limits | None) -> None:
    """Raise (one line) unless `limits` has a joint range or torque limits for the governor to keep."""
    if limits is None or (limits.q_min is None and limits.tau_max is None):
        raise ValueError("governor_range_torque needs joint ranges or torque limits in the Limits "
                         "(q_min_deg / q_max_deg / tau_max in the limits file, or the model's)")
