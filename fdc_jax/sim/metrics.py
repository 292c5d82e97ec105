"""Tracking and constraint metrics of a rollout, accumulated step by step inside the scan.

Accumulating inside the scan (rather than from the logs) makes every metric independent of the
log decimation and keeps memory flat for 20,000-step rollouts. The hard measures (peaks, time
outside the limits) judge a result; the smooth ones (squared exceedances, RMS error) are what
gradient tuning differentiates.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.limits import Limits
from fdc_jax.model import so3

BLOWUP_QD = 100.0  # [rad/s] a joint faster than this (~40x the Indy7 limit) counts as diverged
BLOWUP_Q = 100.0  # [rad]
GOVERNED_SHARE = 1e-3  # a step counts as governed when the governor took more than this share of the
# asked acceleration away (`fdc_jax.control.governor.governed_share`; "smooth" is never exactly 0)


class MetricAcc(NamedTuple):
    """Running sums and peaks over the valid (not yet diverged) steps."""

    n: jax.Array  # () valid steps
    pos_max: jax.Array  # () [m]
    pos_sum: jax.Array  # () [m]
    pos_sq_sum: jax.Array  # () [m^2]
    rot_max: jax.Array  # () [rad]
    rot_sum: jax.Array  # () [rad]
    rot_sq_sum: jax.Array  # () [rad^2]
    qd_peak: jax.Array  # (nv,) peak |qd_i| / qd_max_i
    qdd_peak: jax.Array  # (nv,) peak |qdd_i| / qdd_max_i
    n_outside: jax.Array  # () steps with any joint outside eq. (3)
    qd_excess: jax.Array  # () sum over steps and joints of relu(|qd|/qd_max - 1)^2
    qdd_excess: jax.Array  # ()
    n_governed: jax.Array  # () steps where the governor acted (share > GOVERNED_SHARE)
    gov_max: jax.Array  # () largest share of the asked acceleration the governor took away
    diverged: jax.Array  # () bool, sticky
    diverged_step: jax.Array  # () first diverged step (-1 if none)
    q_margin: jax.Array  # (nv,) smallest distance to the joint range's nearest end [rad] (inf: no range)
    tau_peak: jax.Array  # (nv,) peak |tau_i| / tau_max_i (0 without torque limits)
    det_min: jax.Array  # () smallest |det J| (w for nv > 6)


class Metrics(NamedTuple):
    """Per-rollout results (scalars unless noted). Units in the names."""

    pos_err_max_mm: jax.Array
    pos_err_mean_mm: jax.Array
    pos_err_rms_mm: jax.Array
    rot_err_max_deg: jax.Array
    rot_err_mean_deg: jax.Array
    rot_err_rms_deg: jax.Array
    qd_ratio: jax.Array  # (nv,) peak |qd_i| / qd_max_i
    qdd_ratio: jax.Array  # (nv,)
    qd_ratio_max: jax.Array
    qdd_ratio_max: jax.Array
    time_outside_s: jax.Array  # time with any joint outside the limits of eq. (3)
    qd_violation: jax.Array  # smooth: time integral of sum_i relu(|qd_i|/qd_max_i - 1)^2 [s]
    qdd_violation: jax.Array  # smooth, same for accelerations [s]
    governed_time_s: jax.Array  # time the acceleration governor acted (0 without one) [s]
    governed_share_max: jax.Array  # largest share of the asked acceleration it took away (0 without one)
    diverged: jax.Array  # bool
    diverged_at_s: jax.Array  # time of divergence, NaN if none
    q_range_margin_deg: jax.Array  # (nv,) smallest distance to the nearest end of the joint's range [deg]
    # (negative: outside; inf: the joint has no range or `Limits.q_min` is None)
    q_range_margin_min_deg: jax.Array  # () its minimum over joints
    tau_ratio: jax.Array  # (nv,) peak |tau_i| / tau_max_i of the judged robot's torque (0 without tau_max)
    tau_ratio_max: jax.Array  # ()
    det_J_abs_min: jax.Array  # () smallest |det J| (w = sqrt(det J J^T) for nv > 6) along the path


SUMMARY_METRICS = ("pos_err_max_mm", "pos_err_mean_mm", "pos_err_rms_mm", "rot_err_max_deg", "rot_err_mean_deg",
                   "rot_err_rms_deg", "qd_ratio_max", "qdd_ratio_max", "time_outside_s", "qd_violation",
                   "qdd_violation", "governed_time_s",
                   "governed_share_max")  # the per-rollout scalars that studies aggregate
JOINT_LIMIT_METRICS = ("q_range_margin_min_deg", "tau_ratio_max",
                       "det_J_abs_min")  # the scalars of the arm's other limits and its singularity measure
SCALAR_KEYS = ("pos_err_max_mm", "pos_err_mean_mm", "rot_err_max_deg", "rot_err_mean_deg",
               "qd_ratio_max", "qdd_ratio_max")  # the keys of the paper-style summaries


def init_acc(nv: int, dtype) -> MetricAcc:
    """Running metrics before the first step: every sum and peak zero, not diverged.

    Args:
      nv: joints of the arm.
      dtype: float dtype of the sums.

    Returns:
      The zero `MetricAcc` (diverged_step -1).
    """
    z = jnp.zeros((), dtype)
    return MetricAcc(n=z, pos_max=z, pos_sum=z, pos_sq_sum=z, rot_max=z, rot_sum=z, rot_sq_sum=z,
                     qd_peak=jnp.zeros(nv, dtype), qdd_peak=jnp.zeros(nv, dtype), n_outside=z,
                     qd_excess=z, qdd_excess=z, n_governed=z, gov_max=z, diverged=jnp.array(False),
                     diverged_step=jnp.array(-1, jnp.int32), q_margin=jnp.full(nv, jnp.inf, dtype),
                     tau_peak=jnp.zeros(nv, dtype), det_min=jnp.full((), jnp.inf, dtype))


def blew_up(state) -> jax.Array:
    """True if any leaf of the controller state is non-finite, or a joint is absurdly fast/far.

    Args:
      state: controller state with q, qd (nv,) (and qr, qdr for a tracking peer) [rad, rad/s].

    Returns:
      () bool: non-finite, or |qd| > BLOWUP_QD [rad/s] or |q| > BLOWUP_Q [rad].
    """
    leaves = jax.tree_util.tree_leaves(state)
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves]))
    big = jnp.any(jnp.abs(state.qd) > BLOWUP_QD) | jnp.any(jnp.abs(state.q) > BLOWUP_Q)
    if hasattr(state, "qdr"):
        big = big | jnp.any(jnp.abs(state.qdr) > BLOWUP_QD) | jnp.any(jnp.abs(state.qr) > BLOWUP_Q)
    return ~finite | big


def accumulate(acc: MetricAcc, log, limits: Limits, valid: jax.Array, step: jax.Array) -> MetricAcc:
    """Add one step's log to the running metrics; `valid` False leaves them unchanged.

    Args:
      acc: the running `MetricAcc`.
      log: the step's `StepLog` (e_pos, e_rot (3,) [m, rad]; q, qd, qdd, tau (nv,); det_J, gov ()).
      limits: the `Limits` of eq. (3), with the joint ranges and torque limits where known.
      valid: () bool, False once the rollout has diverged.
      step: () step index, recorded as diverged_step at the first invalid step.

    Returns:
      The updated `MetricAcc`.
    """
    # safe_norm: a zero error (a rollout that starts on its path) has a zero, not NaN, gradient.
    ep = so3.safe_norm(log.e_pos)
    er = so3.safe_norm(log.e_rot)
    rqd = jnp.abs(log.qd) / limits.qd_max
    rqdd = jnp.abs(log.qdd) / limits.qdd_max
    ok = valid & jnp.isfinite(ep) & jnp.isfinite(er) & jnp.all(jnp.isfinite(rqd)) & jnp.all(jnp.isfinite(rqdd))
    w = ok.astype(ep.dtype)
    ep, er = jnp.where(ok, ep, 0.0), jnp.where(ok, er, 0.0)
    rqd, rqdd = jnp.where(ok, rqd, 0.0), jnp.where(ok, rqdd, 0.0)
    outside = (jnp.any(rqd > 1.0) | jnp.any(rqdd > 1.0)).astype(ep.dtype)
    gov = jnp.where(ok & jnp.isfinite(log.gov), log.gov, 0.0)
    q_margin, tau_peak = acc.q_margin, acc.tau_peak
    if limits.q_min is not None:  # static: Limits without ranges compile as before
        margin = jnp.minimum(log.q - limits.q_min, limits.q_max - log.q)
        q_margin = jnp.where(ok & jnp.isfinite(margin), jnp.minimum(q_margin, margin), q_margin)
    if limits.tau_max is not None:
        rtau = jnp.abs(log.tau) / limits.tau_max
        tau_peak = jnp.where(ok & jnp.isfinite(rtau), jnp.maximum(tau_peak, rtau), tau_peak)
    det = jnp.abs(log.det_J)
    det_min = jnp.where(ok & jnp.isfinite(det), jnp.minimum(acc.det_min, det), acc.det_min)
    newly = ~valid & ~acc.diverged
    return MetricAcc(
        n=acc.n + w, pos_max=jnp.maximum(acc.pos_max, ep), pos_sum=acc.pos_sum + ep,
        pos_sq_sum=acc.pos_sq_sum + ep * ep, rot_max=jnp.maximum(acc.rot_max, er),
        rot_sum=acc.rot_sum + er, rot_sq_sum=acc.rot_sq_sum + er * er,
        qd_peak=jnp.maximum(acc.qd_peak, rqd), qdd_peak=jnp.maximum(acc.qdd_peak, rqdd),
        n_outside=acc.n_outside + w * outside,
        qd_excess=acc.qd_excess + jnp.sum(jax.nn.relu(rqd - 1.0) ** 2),
        qdd_excess=acc.qdd_excess + jnp.sum(jax.nn.relu(rqdd - 1.0) ** 2),
        n_governed=acc.n_governed + (gov > GOVERNED_SHARE).astype(ep.dtype), gov_max=jnp.maximum(acc.gov_max, gov),
        diverged=acc.diverged | ~valid,
        diverged_step=jnp.where(newly, step.astype(jnp.int32), acc.diverged_step),
        q_margin=q_margin, tau_peak=tau_peak, det_min=det_min)


def finalize(acc: MetricAcc, dt: float) -> Metrics:
    """Turn running sums into `Metrics` (means over the valid steps).

    Args:
      acc: the `MetricAcc` after the last step.
      dt: control period [s], for the times.

    Returns:
      The `Metrics` in [mm], [deg], [s] and limit ratios.
    """
    n = jnp.maximum(acc.n, 1.0)
    mm, deg = 1e3, 180.0 / jnp.pi
    return Metrics(
        pos_err_max_mm=acc.pos_max * mm, pos_err_mean_mm=acc.pos_sum / n * mm,
        pos_err_rms_mm=jnp.sqrt(acc.pos_sq_sum / n) * mm,
        rot_err_max_deg=acc.rot_max * deg, rot_err_mean_deg=acc.rot_sum / n * deg,
        rot_err_rms_deg=jnp.sqrt(acc.rot_sq_sum / n) * deg,
        qd_ratio=acc.qd_peak, qdd_ratio=acc.qdd_peak, qd_ratio_max=jnp.max(acc.qd_peak),
        qdd_ratio_max=jnp.max(acc.qdd_peak), time_outside_s=acc.n_outside * dt,
        qd_violation=acc.qd_excess * dt, qdd_violation=acc.qdd_excess * dt,
        governed_time_s=acc.n_governed * dt, governed_share_max=acc.gov_max,
        diverged=acc.diverged,
        diverged_at_s=jnp.where(acc.diverged, acc.diverged_step * dt, jnp.nan),
        q_range_margin_deg=acc.q_margin * deg, q_range_margin_min_deg=jnp.min(acc.q_margin) * deg,
        tau_ratio=acc.tau_peak, tau_ratio_max=jnp.max(acc.tau_peak), det_J_abs_min=acc.det_min)


def to_dict(metrics: Metrics) -> dict:
    """Plain-Python dict of one rollout's metrics (per-joint arrays as lists, non-finite as None).

    Args:
      metrics: one rollout's `Metrics` (unbatched).

    Returns:
      {field: float | bool | list | None}.
    """
    out = {}
    for k, v in metrics._asdict().items():
        v = jax.device_get(v)
        if getattr(v, "ndim", 0):
            out[k] = [float(x) if math.isfinite(float(x)) else None for x in v.tolist()]
        elif k == "diverged":
            out[k] = bool(v)
        else:
            out[k] = float(v) if math.isfinite(float(v)) else None  # JSON has no NaN: "not applicable"
    return out


def within_limits(diverged, qd_ratio_max, qdd_ratio_max, scale=1.0):
    """The feasibility rule of every study: not diverged and every peak ratio <= `scale`.

    Works on scalars, NumPy arrays and pandas Series alike (a motion judged against eq. (3),
    with the limits multiplied by `scale`).

    Args:
      diverged: bool, or an array or Series of them.
      qd_ratio_max: peak |qd_i| / qd_max_i over joints, same shape.
      qdd_ratio_max: peak |qdd_i| / qdd_max_i over joints, same shape.
      scale: factor on the limits.

    Returns:
      bool, or a bool array or Series like the inputs.
    """
    ok = (qd_ratio_max <= scale) & (qdd_ratio_max <= scale)
    return ok & (not diverged) if isinstance(diverged, (bool, np.bool_)) else ok & ~diverged


def peak_ratio(qd_ratio_max, qdd_ratio_max):
    """r = max(r_qd, r_qdd): a motion's worst use of the joint velocity and acceleration limits of
    eq. (3) (1 at a limit), the one number per path that the tail term of the tuners' objective and
    the frontier's peak column rank by. JAX arrays (traced ones too) give a JAX array; NumPy arrays,
    pandas Series and scalars give NumPy's."""
    if isinstance(qd_ratio_max, jax.Array) or isinstance(qdd_ratio_max, jax.Array):
        return jnp.maximum(qd_ratio_max, qdd_ratio_max)
    return np.maximum(qd_ratio_max, qdd_ratio_max)


def tail_count(n: int, alpha: float) -> int:
    """How many of n paths the CVaR_alpha averages: ceil(alpha n), at least 1 and at most n."""
    return min(n, max(1, int(math.ceil(alpha * n))))


def cvar(r, alpha: float):
    """CVaR_alpha of r along its last axis: the mean of its worst (largest) `tail_count(n, alpha)`
    values (alpha = 1 / n: the maximum; 1: the mean). The tail term of the tuners' objective takes
    it of the per-path peak ratios (`peak_ratio`). JAX arrays go through `jax.lax.top_k` (so a
    gradient reaches the worst paths only); anything else through NumPy in float64."""
    if isinstance(r, jax.Array):
        return jnp.mean(jax.lax.top_k(r, tail_count(r.shape[-1], alpha))[0], axis=-1)
    r = np.asarray(r, float)
    return np.sort(r, axis=-1)[..., -tail_count(r.shape[-1], alpha):].mean(axis=-1)
