"""Constraint-aware spring-force saturation: the largest spring scale that keeps eq. (3) (ours, not the paper's).

The spring of the stable PD enters eq. (12) linearly. With the spring force scaled by s (f_s = s K e
and the implicit -dt s K pdot of eq. (10), as in the continuous saturation), the joint damping of
eq. (16) taken implicitly, and everything else at the current state,

.. math::
    \\bar M \\ddot q(s) = J^T D(\\dot e - \\Delta t \\dot J \\dot q) - C \\dot q - b \\dot q
                         + s\\, J^T K (e - \\Delta t \\dot p),
    \\qquad \\bar M = M + \\Delta t J^T D J + \\Delta t\\, b I,

and M_bar does not depend on s, so qddot(s) = q_0 + s q_1 is affine in s
(`fdc_jax.control.impedance.stable_pd_affine`): q_0 is the damping part (task damping on the
target's speed, Coriolis, joint damping) and q_1 = M_bar^-1 J^T K (e - dt pdot) the spring part.
The nominal plant of eq. (5) steps qdot_{t+1} = qdot_t + dt qddot_t, so each of the 2 nv limits
of eq. (3) taken with a margin m in (0, 1],

.. math::
    |q_{0,i} + s\\, q_{1,i}| \\le m\\, \\ddot q_{max,i}, \\qquad
    |\\dot q_i + \\Delta t q_{0,i} + s\\, \\Delta t q_{1,i}| \\le m\\, \\dot q_{max,i},

is an interval of s (`scale_interval`). Their intersection with [0, s_cap] (s_cap = 1, or
min(1, f_cut / ||Ke||) when a constant cap is also set) is [lo, hi]; the saturation takes s = hi,
the largest spring force the limits allow. When the intersection is empty, it takes the s of
[0, s_cap] that minimises the worst normalised violation max_j |c_j + s d_j| / L_j
(`least_violation_scale`) and reports that the guarantee does not hold at that step.

When it guarantees eq. (3), on the nominal plant: if |qdot_0| <= m qdot_max (a rest start) and the
interval is non-empty at every step, every judged sample satisfies |qddot_t| <= m qddot_max and
|qdot_{t+1}| <= m qdot_max exactly (up to rounding in q_0 + s q_1, far below any margin), because
the qddot the plant integrates is the q_0 + s q_1 the bound was computed for. By induction this is
eq. (3) for the whole rollout.

Where it cannot:
- The spring is the only thing scaled. s = 0 leaves q_0, so the interval is empty whenever q_0
  alone breaks a limit (its lower end lo > 0 needs the spring to pull back; lo > hi cannot be met):
  * the joint damping term: -b qdot taken implicitly decelerates a joint of inertia M_ii by
    b qdot / (M_ii + dt b); for the Indy7's last joint alone (M_66 ~ 6e-4 kg m^2, b = 50) that is
    ~2000 qdot rad/s^2 against qddot_max = 35 rad/s^2 (in the arm dt J^T D J adds to M_ii and
    lowers it, but b rises fast as |J| falls, eq. 17);
  * the target's own speed: D edot with edot = v_des - J qdot asks, in one step, for the joint rate
    that tracks v_des, M_bar-regularised J^-1 v_des; near a singularity that rate exceeds
    qdot_max and only scaling D (not the spring) could bring it back;
  * Coriolis and Jdot qdot terms of a fast arm.
- The one-step lag of the velocity bound: the step at t bounds qdot_{t+1}; qdot_t was fixed at
  t - 1. A state already outside (after an infeasible step, or a start outside) returns to the
  limit at most dt m qddot_max per step, so it can stay outside for several steps.
- The real plant under NRIC (eq. 6): it follows the nominal trajectory through a PID loop with its
  own inertia, friction and payload, and its qdot, qddot are not those of the nominal plant; the
  bound holds for the reference it tracks, not for it. A margin m < 1 leaves room for the
  tracking transient but is not a proof.
- The smooth variant (`smooth=True`) replaces the min over the upper bounds by a p-norm soft-min,
  which is below every bound, then clips it to [lo, hi]: it keeps the same guarantee (it is only
  more conservative), and its gradient is non-zero through every bound, not just the active one.

What the spring scale cannot do, the acceleration governor of `fdc_jax.control.governor` does:
it clamps the whole acceleration of eq. (12) (damping part included) into the box that keeps
eq. (3), so its guarantee holds at every step; with it on, this saturation only decides how much
of the spring the clamped acceleration carries.

The selective schedule `fdc_jax.control.reshaping.f_cut_schedule` is a cap that follows |J| as
eq. (17) does: high far from singularities (accuracy), low near them (energy). It bounds the
spring energy (eq. 19) but gives no guarantee on eq. (3) by itself; with the constraint
saturation it is the upper end s_cap = min(1, f_cut(|J|) / ||Ke||) of the interval.

Where the interval is empty the guarantee lapses for that step: q_0 (task and joint damping near
a singularity) can break a limit on its own, and no spring scale cancels it on every joint at
once. `studies/constraint_saturation.py` measures how often that happens; docs/studies.md has
what it found.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class SpringScale(NamedTuple):
    """The spring scale chosen at one step and what it guarantees."""

    s: jax.Array  # () spring scale in [0, s_cap]
    guaranteed: jax.Array  # () bool: lo <= hi, eq. (3) (with margin) holds after this step
    lo: jax.Array  # () lower end of the feasible interval (>= 0)
    hi: jax.Array  # () upper end (<= s_cap); lo > hi: empty
    worst: jax.Array  # () max_j |c_j + s d_j| / L_j at the chosen s (<= 1 when guaranteed)


def joint_limit_rows(q0, q1, qdot, qd_max, qdd_max, dt, margin):
    """(c, d, L), each (2 nv,): the limits as |c_j + s d_j| <= L_j (accelerations, then velocities)."""
    c = jnp.concatenate([q0, qdot + dt * q0])
    d = jnp.concatenate([q1, dt * q1])
    L = margin * jnp.concatenate([qdd_max, qd_max])
    return c, d, L


def scale_interval(c, d, L):
    """Per row j, the interval [lo_j, hi_j] of s with |c_j + s d_j| <= L_j (lo_j > hi_j: empty).

    d_j = 0 gives (-inf, inf) when |c_j| <= L_j, else an empty interval.
    """
    nz = d != 0
    dd = jnp.where(nz, d, 1.0)
    a, b = (-L - c) / dd, (L - c) / dd
    lo = jnp.where(nz, jnp.minimum(a, b), jnp.where(jnp.abs(c) <= L, -jnp.inf, jnp.inf))
    hi = jnp.where(nz, jnp.maximum(a, b), jnp.where(jnp.abs(c) <= L, jnp.inf, -jnp.inf))
    return lo, hi


def worst_violation(s, c, d, L):
    """max_j |c_j + s d_j| / L_j: <= 1 exactly when s keeps every row."""
    return jnp.max(jnp.abs(c + s * d) / L)


def least_violation_scale(c, d, L, s_cap):
    """argmin over s in [0, s_cap] of f(s) = max_j |c_j + s d_j| / L_j, exactly (ties: the largest s).

    f is the upper envelope of the lines +-(a_j s + b_j), a_j = |d_j| / L_j >= 0, convex and
    piecewise linear. By LP duality its unconstrained minimum is reached where an increasing line
    a_j s + b_j meets a decreasing one -(a_k s + b_k), at the pair whose crossing is highest
    (m^2 pairs for m rows): s_u = -(b_j + b_k) / (a_j + a_k). By convexity the minimiser on
    [0, s_cap] is s_u clipped, of value f*; the largest minimiser is where the first increasing
    line reaches f*: min(s_cap, min_j (f* - b_j) / a_j). Without any d_j != 0, f is flat: s_cap.
    """
    a = jnp.abs(d) / L
    b = jnp.where(d < 0, -c, c) / L
    rising = a > 0
    den = a[:, None] + a[None, :]
    pair = rising[:, None] & rising[None, :]
    den = jnp.where(pair, den, 1.0)
    height = jnp.where(pair, (a[None, :] * b[:, None] - a[:, None] * b[None, :]) / den, -jnp.inf)
    best = jnp.argmax(height.reshape(-1))
    j, k = best // a.shape[0], best % a.shape[0]
    s_c = jnp.clip(-(b[j] + b[k]) / den[j, k], 0.0, s_cap)
    f_star = worst_violation(s_c, c, d, L)
    reach = jnp.min(jnp.where(rising, (f_star - b) / jnp.where(rising, a, 1.0), jnp.inf))
    s = jnp.maximum(s_c, jnp.minimum(s_cap, reach))
    return jnp.where(jnp.any(rising), s, s_cap)


def constraint_spring_scale(c, d, L, s_cap, smooth: bool = False, sharpness: float = 8.0) -> SpringScale:
    """The largest s in [0, s_cap] keeping |c + s d| <= L (rows of `joint_limit_rows`).

    Hard: s = hi = min(s_cap, min_j hi_j) when lo <= hi. Smooth: s = (s_cap^-n + sum_j
    (d_j^+ / u_j)^n)^(-1/n) with n = `sharpness`, u_j = L_j - sign(d_j) c_j the room row j leaves
    in the spring's direction and s_cap^-n the cap, a soft-min below every upper bound, clipped to
    [lo, hi]. Empty interval: `least_violation_scale`, guaranteed False.
    Gradients: the hard s follows the active bound (non-zero, kinked where the active row changes);
    the smooth s depends on every row; both are flat once clipped to lo or in the fallback's
    flat pieces.
    """
    lo_j, hi_j = scale_interval(c, d, L)
    lo = jnp.maximum(0.0, jnp.max(lo_j))
    hi = jnp.minimum(s_cap, jnp.min(hi_j))
    ok = lo <= hi
    if smooth:
        room = L - jnp.sign(d) * c  # > 0 unless s = 0 already breaks the row in the spring's direction
        ratio = jnp.abs(d) / jnp.maximum(room, 1e-12 * L)  # finite, so no NaN reaches a gradient
        n = sharpness
        tiny = jnp.finfo(ratio.dtype).tiny
        # (s_cap^-n + sum ratio^n)^(-1/n), in logs: the ratios span many decades
        logs = jnp.concatenate([-jnp.log(jnp.maximum(s_cap, tiny))[None], jnp.log(jnp.maximum(ratio, tiny))])
        s_in = jnp.exp(-jax.nn.logsumexp(n * logs) / n)
        s_in = jnp.clip(s_in, lo, jnp.maximum(hi, lo))
    else:
        s_in = hi
    s_out = least_violation_scale(c, d, L, s_cap)
    s = jnp.where(ok, s_in, s_out)
    return SpringScale(s=s, guaranteed=ok, lo=lo, hi=hi, worst=worst_violation(s, c, d, L))
