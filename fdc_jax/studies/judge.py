"""Gain sets judged on paths: their metrics, and the objective J that every tuner minimises.

A gain set is a row of log-parameters theta = log(f_cut [N], b0 [N m s/rad], a [m^3]) (and,
with a fourth column, log k_scale: K and D of the base gains times exp(theta_3)); the gains that
are not tuned come from a base `Gains`. `Judge` rolls every gain set out on every path in one
jitted vmap(vmap(simulate)), the paths split over the devices. `objective` turns the metrics of
(gain sets, paths) into

.. math::

    J = \\frac{1}{n}\\sum_k e_k + \\mu \\frac{1}{n}\\sum_k g_k
        \\;[+\\; \\mu\\,(\\mathrm{CVaR}_\\alpha(r) - r^*)^+],
    \\quad e_k = \\frac{\\mathrm{pos}_k}{\\mathrm{pos}_{ref}} + \\frac{\\mathrm{rot}_k}{\\mathrm{rot}_{ref}},
    \\quad g_k = (r_{\\dot q,k} - 1)^+ + (r_{\\ddot q,k} - 1)^+,

the peak ratios r taken against (1 - margin) x the limits of eq. (3) and a diverged path counting
10 in every term. J and its feasibility rule are the library's (ours), not the paper's: the paper
states the limits (eq. 3) and leaves their tuning open.
"""

from __future__ import annotations

import contextlib
import faulthandler

import numpy as np

PARAMS = ("f_cut", "b0", "a")  # the log-parameters of a gain set, in column order; a 4th column is k_scale
DIVERGED_COST = 10.0  # what a diverged path counts in each term of J
_WATCHDOG_S: list[float | None] = [None]  # `set_watchdog`


def split_paths(p):
    """(trajectories, payloads [kg] or None) of a path set: a bare trajectory batch, or a
    (trajectories, payloads) pair. A Trajectory is itself a NamedTuple, so it is told by its .t."""
    return (p, None) if hasattr(p, "t") else p


def set_watchdog(seconds: float | None) -> None:
    """The longest one vmapped judgement may run (None: no limit); see `watched`."""
    _WATCHDOG_S[0] = seconds


@contextlib.contextmanager
def watched():
    """Run the body under the watchdog: past its seconds the process prints every thread's
    traceback to stderr ("Timeout") and exits with status 1, so that a stalled XLA execution ends
    instead of holding a study for hours; a resumable study then continues from its stages."""
    if not _WATCHDOG_S[0]:
        yield
        return
    faulthandler.dump_traceback_later(_WATCHDOG_S[0], exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def gains_at(base, theta):
    """The gains at log-parameters theta (PARAMS, then optionally log k_scale) over `base`."""
    import jax.numpy as jnp
    g = base.replace(f_cut=jnp.exp(theta[0]), b0=jnp.exp(theta[1]), a=jnp.exp(theta[2]))
    if theta.shape[0] > len(PARAMS):
        s = jnp.exp(theta[3])
        g = g.replace(K=base.K * s, D=base.D * s)
    return g


class Judge:
    """Metrics of many gain sets on many paths, one jitted vmap(vmap(simulate)) per shape.

    Args:
      nominal: the nominal arm (`Robot`).
      config: the static controller (`fdc_jax.control.config.mode`).
      limits: eq. (3) limits, kept by the controller and judging the motion.
      real: the real plant driven through NRIC (eq. 6), or None.
      base: the gains that are not tuned (default: the paper's, eq. 23, for the arm's nv).

    A path set given as (trajectories, payloads) drives the real plant with `payloads[k]` [kg] on
    path k (`with_payload`); a bare trajectory batch keeps the real plant's own payload. Calling it
    with thetas (N, 3 or 4) returns `Metrics` with leaves (N, paths); `row_steps` counts the
    rollout steps judged so far (the budget's unit).
    """

    def __init__(self, nominal, config, limits, real=None, base=None):
        import jax
        from fdc_jax.control.fdc import fdc
        from fdc_jax.control.gains import paper
        from fdc_jax.model.robot import with_payload
        from fdc_jax.sim.rollout import simulate
        from fdc_jax.common.devices import vmap_sharded
        base = paper(nv=nominal.nv) if base is None else base

        def one(theta, traj, kg):
            plant = real if kg is None else with_payload(real, kg)
            ctrl = fdc(nominal, plant, gains_at(base, theta), config, limits)
            return simulate(ctrl, traj, limits, decimation=traj.t.shape[0])[0]

        # the paths split over the devices (one per core on a CPU), every gain set on each path
        swap = lambda m: jax.tree_util.tree_map(lambda x: np.swapaxes(x, 0, 1), m)  # on the host
        bare = vmap_sharded(lambda tr, thetas: jax.vmap(lambda th: one(th, tr, None))(thetas), (True, False))
        loaded = vmap_sharded(lambda tr, kg, thetas: jax.vmap(lambda th: one(th, tr, kg))(thetas),
                              (True, True, False))
        self._f = lambda thetas, trajs, kg: swap(bare(trajs, thetas) if kg is None else loaded(trajs, kg, thetas))
        self.row_steps = 0

    def __call__(self, thetas, paths):
        import jax
        trajs, kg = split_paths(paths)
        with watched():
            m = jax.device_get(self._f(np.asarray(thetas), trajs, kg))
        self.row_steps += int(np.asarray(thetas).shape[0] * trajs.t.shape[0] * trajs.t.shape[1])
        return m


Evaluator = Judge  # the name studies/compare_tuners.py has always used


def path_terms(m, refs, tracking="ratio", margin=0.0):
    """Each path's terms of J from metrics (N, n): tracking e_k, excess g_k over (1 - margin) x the
    limits, both DIVERGED_COST where path k diverged or a term is not finite, and that mask (N, n).
    J without its tail is the mean over the paths of e_k + mu g_k."""
    pos, rot = np.asarray(m.pos_err_rms_mm) / refs[0], np.asarray(m.rot_err_rms_deg) / refs[1]
    if tracking == "log":  # as fdc_jax.studies.tune (tune.tracking = "log")
        pos, rot = np.log(np.maximum(pos, 1e-9)), np.log(np.maximum(rot, 1e-9))
    e = pos + rot
    r_qd, r_qdd = np.asarray(m.qd_ratio_max) / (1 - margin), np.asarray(m.qdd_ratio_max) / (1 - margin)
    g = np.maximum(r_qd - 1, 0) + np.maximum(r_qdd - 1, 0)
    bad = np.asarray(m.diverged) | ~np.isfinite(e) | ~np.isfinite(g)
    return np.where(bad, DIVERGED_COST, e), np.where(bad, DIVERGED_COST, g), bad


def objective(m, refs, mu, tracking="ratio", margin=0.0, tail_fraction=0.0, tail_target=1.0):
    """J per gain set (N,) from metrics (N, n): mean tracking + mu x mean per-path excess, the
    excess over (1 - margin) x the limits (as tune.margin), and each set's worst excess. With
    tail_fraction alpha > 0, J += mu (CVaR_alpha(r) - tail_target)+, r_k = max(r_qd,k, r_qdd,k)
    (10 where path k diverged), CVaR_alpha the mean of the worst ceil(alpha n) paths (as the
    gradient tuner's tune.tail_fraction)."""
    from fdc_jax.sim.metrics import cvar
    e, g, bad = path_terms(m, refs, tracking, margin)
    J = e.mean(axis=1) + mu * g.mean(axis=1)
    if tail_fraction > 0:
        r = np.where(bad, DIVERGED_COST, peak_ratios(m, margin))
        J = J + mu * np.maximum(cvar(r, tail_fraction) - tail_target, 0.0)
    return J, g.max(axis=1)


def peak_ratios(m, margin=0.0) -> np.ndarray:
    """Each path's peak ratio r = max(r_qd, r_qdd) against (1 - margin) x the limits, 10 where it diverged."""
    from fdc_jax.sim.metrics import peak_ratio
    r = peak_ratio(np.asarray(m.qd_ratio_max), np.asarray(m.qdd_ratio_max)) / (1 - margin)
    return np.where(np.asarray(m.diverged) | ~np.isfinite(r), DIVERGED_COST, r)


def feasible(m) -> np.ndarray:
    """Per gain set (N,) from metrics (N, n): every path inside the limits and none diverged
    (`fdc_jax.sim.metrics.within_limits`, the library's one feasibility rule)."""
    from fdc_jax.sim.metrics import within_limits
    ok = within_limits(np.asarray(m.diverged), np.asarray(m.qd_ratio_max), np.asarray(m.qdd_ratio_max))
    return np.asarray(ok).all(axis=1)


def tracking_refs(m) -> tuple[float, float]:
    """(pos_ref [mm], rot_ref [deg]): the mean RMS errors of one gain set's metrics (1, n), the
    normalisation of J's tracking term (nanmean: a diverged path's NaN is left out)."""
    return float(np.nanmean(m.pos_err_rms_mm)), float(np.nanmean(m.rot_err_rms_deg))


def resolve_tail(cfg: dict, m_ref) -> dict:
    """cfg with tail_target = "reference" replaced by the reference gains' own CVaR of the peak
    ratios on the training paths (m_ref: their metrics, (1, n)): no pick pays for a tail no closer
    to the limits than theirs. Other configs come back as they are."""
    from fdc_jax.sim.metrics import cvar
    if cfg.get("tail_target") != "reference":
        return cfg
    r = peak_ratios(m_ref, cfg.get("train_margin", 0.0))
    return {**cfg, "tail_target": float(cvar(r, cfg["tail_fraction"])[0])}


def study_J(m, refs, cfg):
    """`objective` with the config's mu, tracking, train_margin and tail: the J every tuner minimises."""
    return objective(m, refs, cfg["mu"], cfg.get("tracking", "ratio"), cfg.get("train_margin", 0.0),
                     cfg.get("tail_fraction", 0.0), cfg.get("tail_target", 1.0))


def gains_judge(nominal, config, limits, real=None, gains=None):
    """One gain set on a batch of paths: f(gains, trajs, payloads) -> `Metrics` with leaves
    (paths,), the paths split over the devices; the gains are traced. payloads (paths,) [kg] set
    the real plant's payload per path (`with_payload`); they need a real plant (config.nric).

    With `gains` given, f(trajs, payloads) compiles them in as constants instead, one program per
    gain set: studies/holdout.py's committed rows were made so, and XLA folds constants, so the
    traced form agrees with them to about 1e-14 only, not bit for bit."""
    from fdc_jax.model.robot import with_payload
    from fdc_jax.sim.rollout import simulate
    from fdc_jax.common.devices import vmap_sharded

    def one(traj, kg, g):
        plant = with_payload(real, kg) if real is not None else None
        return simulate(nominal, g, traj, config, limits, real=plant, decimation=traj.t.shape[0])[0]

    if gains is not None:
        return vmap_sharded(lambda traj, kg: one(traj, kg, gains), (True, True))
    f = vmap_sharded(one, (True, True, False))
    return lambda g, trajs, payloads: f(trajs, payloads, g)
