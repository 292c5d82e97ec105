"""Acceleration governor: eq. (3) imposed on the nominal robot itself.

In FDC the nominal robot is simulated (eq. 5): its acceleration is the controller's to choose,
not a physical fact. The reshaping of section III (eqs. 16-18), and the constraint saturation of
`fdc_jax.control.constraint`, shape the impedance so that eq. (12) asks for less; the governor
takes whatever eq. (12) asks for and clamps it into the set of accelerations that keep eq. (3)
after the step of eq. (5):

.. math::
    \\ell_i = \\mathrm{clip}\\Big(\\frac{-m\\,\\dot q_{max,i} - \\dot q_i}{\\Delta t}, -m\\ddot q_{max,i},
              m\\ddot q_{max,i}\\Big), \\qquad
    u_i = \\mathrm{clip}\\Big(\\frac{m\\,\\dot q_{max,i} - \\dot q_i}{\\Delta t}, -m\\ddot q_{max,i},
              m\\ddot q_{max,i}\\Big),

with the margin m in (0, 1] (`ControllerConfig.margin`). `acceleration_box` returns [l, u]; always
l <= u. The ways into it (`govern`):

- "clip": each joint on its own, qddot_i <- clip(qddot_i, l_i, u_i), the nearest point of the box;
- "scale": qddot <- clip(s qddot, l, u) with s = min(1, min_i m qddot_max_i / |qddot_i|): the
  whole acceleration shortened until the fastest-accelerating joint meets its limit, so the
  direction of the joint (and, to first order, task-space) acceleration is kept; the clip then only
  acts at a velocity limit, where shortening the whole vector would freeze every joint;
- "smooth": the clip's smooth counterpart for gradients (`smooth_clip`), as "smooth" is the
  spring-force saturation's: where the clip bites, its output no longer depends on the
  acceleration asked for, so a derivative through it cannot see that asking less would help.
- "jerk": the clip into a smaller box that also bounds the change of the acceleration from one
  step to the next, |qddot_t - qddot_{t-1}| <= j dt with j_i = m qddot_max,i / T_j
  (`ControllerConfig.jerk_time` T_j), and slows down early enough that the velocity limit is met
  with the acceleration ramped to 0 (`jerk_box`). The clip's acceleration jumps from the asked
  value to (m qdot_max - qdot) / dt in one step when a joint reaches its velocity limit; NRIC's
  loop answers such a jump with a transient of the real robot's acceleration, which the jerk
  bound smooths at the price of acting earlier and longer. It is there for arms with a jerk limit
  of their own; how it compares with the clip on the Indy7's held-out crossings: docs/studies.md,
  question 1.

What it guarantees (nominal plant, eq. 5): if |qdot_0| <= m qdot_max (a start at rest), then at
every step |qddot_t| <= m qddot_max and |qdot_{t+1}| <= m qdot_max, exactly up to rounding in
qdot + dt qddot, for any gains, path, arm or limits: |qdot_t| <= m qdot_max gives l <= 0 <= u, the
governed qddot lies in [l, u], and u, l were built for qdot_{t+1} = qdot_t + dt qddot_t. By
induction this is eq. (3) for the whole rollout. It also makes divergence of the nominal robot
impossible: its joint velocities stay bounded. From a state outside the velocity limits it
decelerates at the acceleration limit until it is back inside.

What it costs: where it acts, the nominal robot no longer moves as eq. (12) says, so the pose error
grows until the path slows down or leaves the singular neighbourhood; where eq. (12) stays inside
the box (far from singularities, at moderate speed) it changes nothing, bit for bit. The
torque tau_c of eq. (9) is computed from the governed acceleration, so NRIC drives the real robot
along the governed nominal motion.

"jerk" guarantees the same, and in addition |qddot_t - qddot_{t-1}| <= j dt at every step of a
rollout that starts at rest (`jerk_box`): its box is never empty there. From a state outside its
viable set (a start at speed) it falls back to the clip's box, so eq. (3) is kept first and the
jerk bound where it can be.

Where it cannot guarantee eq. (3): on the real plant under NRIC (eq. 6), whose qdot and qddot follow
the nominal ones through a PID loop with its own inertia, friction and payload; a margin m < 1
leaves room for that tracking transient but is not a proof (docs/studies.md, question 1, measures it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax.control.config import Governor
from fdc_jax.model import so3


def acceleration_box(qd: jax.Array, qd_max: jax.Array, qdd_max: jax.Array, dt: float,
                     margin: float) -> tuple[jax.Array, jax.Array]:
    """The accelerations [l, u] that keep eq. (3) (times `margin`) through one step of eq. (5).

    Args:
      qd: (nv,) joint velocities now [rad/s].
      qd_max, qdd_max: (nv,) limits of eq. (3) [rad/s], [rad/s^2].
      dt: control period [s]; margin: m in (0, 1].

    Returns:
      (l, u), each (nv,), l <= u; l <= 0 <= u whenever |qd| <= margin x qd_max.
    """
    a = margin * qdd_max
    v = margin * qd_max
    lo = jnp.clip((-v - qd) / dt, -a, a)
    hi = jnp.clip((v - qd) / dt, -a, a)
    return lo, hi


def acceleration_scale(qdd: jax.Array, qdd_max: jax.Array, margin: float) -> jax.Array:
    """s = min(1, min_i margin qdd_max_i / |qdd_i|): the shortening that keeps every |s qdd_i| inside."""
    room = margin * qdd_max
    excess = jnp.max(jnp.abs(qdd) / room)
    return 1.0 / jnp.maximum(excess, 1.0)


def smooth_clip(x: jax.Array, lo: jax.Array, hi: jax.Array, width: jax.Array) -> jax.Array:
    """A smooth, increasing clip of x into [lo, hi] with corner width w.

    Below the middle of the box it is lo + w softplus((x - lo) / w) - w softplus((x - hi) / w),
    above it the same function written from hi (hi + w softplus((lo - x) / w) - w softplus((hi -
    x) / w)), so that neither side loses digits to cancellation. Inside [lo, hi] for lo <= hi
    (softplus has slope below 1; a final clip removes rounding), so the governor's guarantee holds
    with it too; within w log 2 of `jnp.clip` at the box's edges, and equal to it far from them.
    Its slope, in (0, 1), is what a gradient through a governed rollout sees.
    """
    sp = jax.nn.softplus
    below = lo + width * (sp((x - lo) / width) - sp((x - hi) / width))  # no cancellation below the middle
    above = hi + width * (sp((lo - x) / width) - sp((hi - x) / width))  # the same function, written from hi
    return jnp.clip(jnp.where(x <= 0.5 * (lo + hi), below, above), lo, hi)  # the clip only removes rounding


def stopping_rate(room: jax.Array, j: jax.Array, dt: float) -> jax.Array:
    """The largest x with dt x + max(x, 0)^2 / (2 j) <= room: room / dt where room < 0.

    A rate x (an acceleration under a jerk bound j, or a velocity under a braking deceleration j)
    taken for one step of dt, then ramped to 0 at j, uses at most dt x + x^2 / (2 j) of the room
    (the continuous ramp; the discrete one uses less). For room c >= 0 it is
    sqrt(j^2 dt^2 + 2 j c) - j dt, written as 2 j c / (sqrt(.) + j dt), free of cancellation.
    """
    jdt = j * dt
    c = jnp.maximum(room, 0.0)
    return jnp.where(room >= 0, 2.0 * j * c / (jnp.sqrt(jdt * jdt + 2.0 * j * c) + jdt), room / dt)


def jerk_box(qd: jax.Array, qdd_prev: jax.Array, qd_max: jax.Array, qdd_max: jax.Array, dt: float,
             margin: float, jerk_time: float) -> tuple[jax.Array, jax.Array]:
    """The accelerations [L, U] of governor "jerk": `acceleration_box`, a jerk bound, and viability.

    Per joint, with v = m qdot_max, a = m qddot_max, j = a / jerk_time and the acceleration p of
    the step before:

    - [p - j dt, p + j dt]: the jerk bound;
    - qdot + dt x + max(x, 0)^2 / (2 j) <= v for the upper end (and its mirror for the lower):
      after this step, ramping the acceleration x back to 0 at the jerk bound adds at most
      x^2 / (2 j) to the velocity (the continuous ramp; the discrete one adds less), so the velocity
      limit can still be met without a jump. For room c = v - qdot >= 0 the largest such x is
      sqrt(j^2 dt^2 + 2 j c) - j dt (written as 2 j c / (sqrt(.) + j dt), free of cancellation).

    Never empty along a rollout from rest: if the state is viable (qdot + max(p, 0)^2 / (2 j) <= v,
    which the step before ensured), the viable upper end is >= sqrt(j^2 dt^2 + max(p, 0)^2) - j dt
    >= p - j dt, so it meets the jerk interval, and it is >= 0 >= the viable lower end. Where the
    intersection is empty anyway (a state outside the viable set) it returns `acceleration_box`.

    Args:
      qd: (nv,) joint velocities now [rad/s]; qdd_prev: (nv,) the governed acceleration of the step
        before [rad/s^2] (0 at rest).
      qd_max, qdd_max: (nv,) limits of eq. (3); dt: control period [s]; margin: m in (0, 1].
      jerk_time: T_j [s], so j = m qddot_max / T_j.

    Returns:
      (L, U), each (nv,), inside `acceleration_box`.
    """
    lo, hi = acceleration_box(qd, qd_max, qdd_max, dt, margin)
    j = margin * qdd_max / jerk_time
    jdt = j * dt
    v = margin * qd_max
    up = jnp.minimum(jnp.minimum(hi, qdd_prev + jdt), stopping_rate(v - qd, j, dt))
    dn = jnp.maximum(jnp.maximum(lo, qdd_prev - jdt), -stopping_rate(v + qd, j, dt))
    empty = dn > up
    return jnp.where(empty, lo, dn), jnp.where(empty, hi, up)


def govern(qdd: jax.Array, qd: jax.Array, qd_max: jax.Array, qdd_max: jax.Array, dt: float, margin: float,
           kind: str, sharpness: float = 8.0, qdd_prev: jax.Array | None = None,
           jerk_time: float | None = None, narrow=None, finish=None) -> jax.Array:
    """The governed acceleration (module docstring): eq. (3) holds after the step of eq. (5).

    Args:
      qdd: (nv,) acceleration asked for by the impedance (eq. 12) [rad/s^2].
      qd: (nv,) joint velocities now [rad/s].
      qd_max, qdd_max: (nv,) limits of eq. (3).
      dt: control period [s]; margin: m in (0, 1].
      kind: "clip" (per joint), "scale" (shortened along its direction, then clipped at a
        velocity limit), "smooth" (`smooth_clip` with w = margin qdd_max / (2 sharpness)) or
        "jerk" (the clip into `jerk_box`); "none" returns `qdd` unchanged.
      sharpness: n of "smooth" (`ControllerConfig.sharpness`, as for the smooth saturations).
      qdd_prev, jerk_time: for "jerk", the governed acceleration of the step before and T_j [s].
      narrow: None, or (lo, hi) -> (lo', hi') inside [lo, hi]: a smaller box the acceleration is
        governed into (`fdc_jax.control.governor_limits.narrow_to_range`, our addition).
      finish: None, or (qddot, lo, hi) -> qddot': a last step inside the box
        (`fdc_jax.control.governor_limits.torque_finish`, our addition).

    Returns:
      (nv,) the acceleration the nominal plant integrates.
    """
    if kind == Governor.NONE:
        return qdd
    if kind == Governor.JERK:
        if qdd_prev is None or jerk_time is None:
            raise ValueError("governor 'jerk' needs the acceleration of the step before and jerk_time")
        lo, hi = jerk_box(qd, qdd_prev, qd_max, qdd_max, dt, margin, jerk_time)
        if narrow is not None:
            lo, hi = narrow(lo, hi)
        out = jnp.clip(qdd, lo, hi)
        return out if finish is None else finish(out, lo, hi)
    lo, hi = acceleration_box(qd, qd_max, qdd_max, dt, margin)
    if narrow is not None:
        lo, hi = narrow(lo, hi)
    if kind == Governor.SMOOTH:
        out = smooth_clip(qdd, lo, hi, margin * qdd_max / (2.0 * sharpness))
        return out if finish is None else finish(out, lo, hi)
    if kind == Governor.SCALE:
        qdd = acceleration_scale(qdd, qdd_max, margin) * qdd
    elif kind != Governor.CLIP:
        raise ValueError(f"unknown governor '{kind}': expected one of none, clip, scale, smooth, jerk")
    out = jnp.clip(qdd, lo, hi)
    return out if finish is None else finish(out, lo, hi)


def governed_share(asked: jax.Array, governed: jax.Array) -> jax.Array:
    """How much of the asked acceleration the governor took away: ||asked - governed|| / ||asked||.

    0 where the governor did not act (bit for bit for "clip" and "scale"; "smooth" is never
    exactly 0, so `fdc_jax.sim.metrics` counts a step as governed above `GOVERNED_SHARE`). For
    "clip" and "scale" inside the velocity limits it lies in [0, 1] (the box holds 0, so each
    governed component lies between 0 and the asked one); above 1 only when the state is outside
    them and the governor brakes, or for "jerk" where the asked acceleration turns faster than the
    jerk bound lets it follow. A zero asked acceleration gives 0 (finite gradient too).

    Args:
      asked: (nv,) the acceleration eq. (12) asked for; governed: (nv,) what `govern` returned.

    Returns:
      () the share, dimensionless.
    """
    tiny = jnp.finfo(asked.dtype).tiny
    return so3.safe_norm(asked - governed) / jnp.maximum(so3.safe_norm(asked), jnp.sqrt(tiny))
