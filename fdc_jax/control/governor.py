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
l <= u. Two ways into it (`govern`):

- "clip": each joint on its own, qddot_i <- clip(qddot_i, l_i, u_i), the nearest point of the box;
- "scale": qddot <- clip(s qddot, l, u) with s = min(1, min_i m qddot_max_i / |qddot_i|): the
  whole acceleration shortened until the fastest-accelerating joint meets its limit, so the
  direction of the joint (and, to first order, task-space) acceleration is kept; the clip then only
  acts at a velocity limit, where shortening the whole vector would freeze every joint;
- "smooth": the clip's smooth counterpart for gradients (`smooth_clip`), as "smooth" is the
  spring-force saturation's: where the clip bites, its output no longer depends on the
  acceleration asked for, so a derivative through it cannot see that asking less would help.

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

Where it cannot guarantee eq. (3): on the real plant under NRIC (eq. 6), whose qdot and qddot follow
the nominal ones through a PID loop with its own inertia, friction and payload; a margin m < 1
leaves room for that tracking transient but is not a proof (the studies measure it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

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


def govern(qdd: jax.Array, qd: jax.Array, qd_max: jax.Array, qdd_max: jax.Array, dt: float, margin: float,
           kind: str, sharpness: float = 8.0) -> jax.Array:
    """The governed acceleration (module docstring): eq. (3) holds after the step of eq. (5).

    Args:
      qdd: (nv,) acceleration asked for by the impedance (eq. 12) [rad/s^2].
      qd: (nv,) joint velocities now [rad/s].
      qd_max, qdd_max: (nv,) limits of eq. (3).
      dt: control period [s]; margin: m in (0, 1].
      kind: "clip" (per joint), "scale" (shortened along its direction, then clipped at a
        velocity limit) or "smooth" (`smooth_clip` with w = margin qdd_max / (2 sharpness));
        "none" returns `qdd` unchanged.
      sharpness: n of "smooth" (`ControllerConfig.sharpness`, as for the smooth saturations).

    Returns:
      (nv,) the acceleration the nominal plant integrates.
    """
    if kind == "none":
        return qdd
    lo, hi = acceleration_box(qd, qd_max, qdd_max, dt, margin)
    if kind == "smooth":
        return smooth_clip(qdd, lo, hi, margin * qdd_max / (2.0 * sharpness))
    if kind == "scale":
        qdd = acceleration_scale(qdd, qdd_max, margin) * qdd
    elif kind != "clip":
        raise ValueError(f"unknown governor '{kind}': expected one of none, clip, scale, smooth")
    return jnp.clip(qdd, lo, hi)


def governed_share(asked: jax.Array, governed: jax.Array) -> jax.Array:
    """How much of the asked acceleration the governor took away: ||asked - governed|| / ||asked||.

    0 where the governor did not act (bit for bit for "clip" and "scale"; "smooth" is never
    exactly 0, so `fdc_jax.sim.metrics` counts a step as governed above `GOVERNED_SHARE`). For
    "clip" and "scale" inside the velocity limits it lies in [0, 1] (the box holds 0, so each
    governed component lies between 0 and the asked one); above 1 only when the state is outside
    them and the governor brakes. A zero asked acceleration gives 0 (finite gradient too).

    Args:
      asked: (nv,) the acceleration eq. (12) asked for; governed: (nv,) what `govern` returned.

    Returns:
      () the share, dimensionless.
    """
    tiny = jnp.finfo(asked.dtype).tiny
    return so3.safe_norm(asked - governed) / jnp.maximum(so3.safe_norm(asked), jnp.sqrt(tiny))
