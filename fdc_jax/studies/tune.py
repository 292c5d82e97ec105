"""Gradient tuning of the impedance reshaping (b0, a, f_cut; optionally K and D) with optax.

The parameters are logarithms, theta = (log f_cut, log b0, log a[, log k_scale, log r]), so every
gain stays positive. The objective over a batch of training trajectories is

.. math::

    L(\\theta; \\lambda, \\rho) = f(\\theta) + \\sum_i \\lambda_i g_i(\\theta) + \\frac{\\rho}{2} \\sum_i g_i(\\theta)^2,
    \\quad f = \\overline{e_{pos}^{rms} / e_{pos}^{ref} + e_{rot}^{rms} / e_{rot}^{ref}},
    \\quad g = (\\overline{(r_{qd} - 1)^+}, \\overline{(r_{qdd} - 1)^+}) \\ge 0,

means over the batch members that did not diverge (diverged members are masked out and counted).
r_qd, r_qdd are the peak ratios max_{t,i} |qdot_i| / qdot_max,i (and for qddot) against the training
limits (1 - margin) x eq. (3): the very measure the held-out judgement uses, tightened by the
margin (the controller itself, its governor and constraint saturations, keeps eq. (3): it is the
controller the gains are judged and deployed with). A peak is
differentiable almost everywhere (its gradient flows through the step and joint where it occurs);
the time integral of the exceedance (`Metrics.qd_violation`) is not used: it is small near the
limit, where the peak already decides whether a path is inside.

- ``constraint = "penalty"``: lambda_i = mu fixed (the config's `penalty` [1/s]), rho = 0.
- ``constraint = "augmented_lagrangian"`` (PHR): for g <= 0 with g >= 0 by construction the PHR
  term (max(0, lambda + rho g)^2 - lambda^2) / (2 rho) equals lambda g + rho g^2 / 2. After each
  epoch lambda_i <- lambda_i + rho mean_epoch(g_i), and rho <- min(growth rho, rho_max) when the
  epoch's total violation fell by less than 4x. lambda starts at 0, rho at `penalty`.

With study.nric and `train.payload_kg` = [lo, hi], every training path drives the real plant
with its own payload mass, drawn once (`fdc_jax.studies.designs.path_payloads`) and carried with
the path through the minibatches; `holdout.payload_kg` does the same for the judgement.

Gradients flow through checkpointed rollouts (one rematerialised segment of `chunk` steps at a
time) and, by default (``gradient_saturation = "smooth"``), through a smooth surrogate of the
spring-force saturation. ``gradient_saturation = "exact"`` trains through the study's own
saturation instead: "continuous", s = min(1, f_cut / ||K e||), is differentiable almost everywhere
(d s / d f_cut = 1 / ||K e|| where it bites, 0 where it does not), so the optimiser sees the
controller it is judged on; the smooth form (n = 8) is 8 % softer at the knee ||K e|| = f_cut.
On the real plant (study.nric) the peak excesses are rough in the gains; how well each form's
derivative predicts the judged objective there is measured by `studies/gradient_check.py`
(docs/studies.md).
The step size is adam's `learning_rate`, constant, or with ``schedule = "cosine"`` decayed to 0
over the run's steps, so that minibatch noise does not leave the last iterate wherever its
last few steps threw it. With ``line_search = k > 0`` each step is a backtracking line search
along adam's update u: the step's minibatch is rolled out (forward only, one vmapped call) at
theta + 2^-j u, j = 0..k-1, and the step takes the fraction with the lowest L if that is below L at
theta with no more members diverged, else it leaves theta where it is (the optimiser's moments
still take in the gradient). A step then never raises the objective on the paths it was computed
on, whatever the gradient's sign or size; on the real plant, where the peak excess is rough in the
gains and minibatch gradients often point uphill, that is what an accepted step needs. It costs k
forward rollouts of the minibatch per step. A step chosen on the paths its gradient came from
lowers L there almost always, and says little about paths it never saw: each step refits its own
minibatch. ``line_search_paths = "next"`` judges theta itself and its k trials on the next step's
minibatch (the last step: the first's), paths the gradient did not see, so a step is taken only
where it lowers L on other paths too (paired on the same paths: low noise). It costs k + 1 forward
rollouts per step. ``line_search_keep_inside`` also refuses a trial with more paths outside the
training limits than theta has on the paths that judge it, whatever its L: the bar of docs/studies.md counts
paths inside first, and J's mean excess lets a tracking gain outweigh a path that left them.
``tail_fraction = alpha > 0`` adds a tail term on the peak ratios, w (CVaR_alpha(r) - target)+:
r_k = max(r_qd,k, r_qdd,k) of each member (against the training limits), CVaR_alpha the mean of
its worst ceil(alpha n) members, target `tail_target`, w the fixed weight `penalty`. The excess
terms g see a path only once it has left the limits, so every pick that keeps its training paths
inside scores the same there, however close to the limits their tail runs, and held-out paths can
run past that tail (`studies/peak_tails.py`, docs/studies.md). The tail term sees how close they come,
from below: it is the mean of the tail, smoother in the gains than its maximum, and for alpha =
1 / n it is the worst member. It is differentiable almost everywhere (through the members that
make the tail).
``descent = "common"`` treats the tail as a second objective instead of a penalty: L is the
tracking term and the excesses alone, and each step follows `common_direction`, the mean of the
unit gradients of L and of CVaR_alpha (one backward pass with both cotangents), with plain
(cosine-scheduled) steps rather than adam's. A line search then takes a trial only if it lowers L
and does not raise the tail CVaR on the paths that judge it (with "next": paths the gradient did
not see). With the tail as a penalty against a fixed target, a start whose tail sits above the
target on a minibatch is pushed back along the tail's gradient alone, at the cost of its
tracking; the common direction moves only where neither gets worse, which is what the
bar asks of a pick against its start (lower error at no fewer paths inside).
The result is judged on held-out trajectories the optimiser never sees, with the study's own
saturation ("continuous" for JD+CFS; "smooth" is
replaced by "continuous"), the limits of eq. (3) without margin, and the hard metrics (peak
ratios <= 1, time outside the limits). The tuned gains are the last iterate.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np
import optax

from fdc_jax.control.config import ControllerConfig
from fdc_jax.control.fdc import fdc
from fdc_jax.control.gains import Gains
from fdc_jax.control.limits import Limits
from fdc_jax.sim.metrics import Metrics, cvar, peak_ratio
from fdc_jax.model.real_plant import real_plant_for
from fdc_jax.model.robot import Robot, with_payload
from fdc_jax.sim.rollout import simulate
from fdc_jax.studies.config import DESCENTS, TuneConfig
from fdc_jax.studies.designs import load_trajectories, path_payloads, stack_trajectories, study_robot
from fdc_jax.control.targets import Trajectory
from fdc_jax.studies.tune_objective import Multipliers, combine_terms, common_direction


_TRACED = ("nominal", "real", "base", "limits", "control_limits")  # TuneProblem's array fields


def _register(cls):
    """Register a TuneProblem class as a pytree: the models, gains and limits are its leaves (traced
    arguments of the jitted step, never compiled-in constants), every other field static."""
    meta = [f.name for f in dataclasses.fields(cls) if f.name not in _TRACED]
    return jax.tree_util.register_dataclass(cls, data_fields=list(_TRACED), meta_fields=meta)


@_register
@dataclasses.dataclass(frozen=True)
class TuneProblem:
    """Models, base gains and static settings of one tuning problem; the parameters are traced.

    A pytree: the models, base gains and limits are leaves, the settings static, so every problem of
    the same arm, settings and shapes shares one compiled step (`fdc_jax.studies.tune_step.make_step`). A subclass (a problem in
    closed form, say) is registered on definition, with the fields of this class: it may not add any.
    """

    nominal: Robot
    real: Robot | None
    base: Gains
    control: ControllerConfig  # with the smooth saturation, for gradients
    limits: Limits  # training limits ((1 - margin) x eq. (3)): the measure of the peak ratios
    params: tuple[str, ...]
    chunk: int = 100  # [steps] checkpointed segment
    checkpoint: bool = True
    base_ratio: float = 30.0  # D = r dt K of the base gains (for damping_ratio)
    aggregate: str = "mean"  # how members' constraints combine: "mean", "max", "per_path" (`combine_terms`)
    temperature: float = 20.0  # of the smooth maximum
    tracking: str = "ratio"  # "ratio": e / ref; "log": log(e / ref) (`member_terms`)
    line_search: int = 0  # k trial fractions 1, 1/2, ... of adam's update per step (`make_step`); 0: none
    line_search_paths: str = "batch"  # the trials judged on the step's batch, or "next": on the `check` batch
    line_search_keep_inside: bool = False  # a trial may not have more members outside the limits than theta
    control_limits: Limits | None = None  # what the governor and constraint saturations keep (None: `limits`)
    tail_fraction: float = 0.0  # alpha of the tail term on the peak ratios (`combine_terms`); 0: none
    tail_target: float = 1.0  # the CVaR of the peak ratios it may reach without cost
    tail_weight: float = 0.0  # [1/s] w of the tail term
    descent: str = "joint"  # "common": steps down the tracking term and the tail together (`common_direction`)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        _register(cls)

    def __post_init__(self):
        if self.descent not in DESCENTS:
            raise ValueError(f'descent must be "joint" or "common", got {self.descent!r}')
        if self.descent == "common" and not self.tail_fraction > 0:
            raise ValueError('descent "common" needs tail_fraction > 0 (the tail is its second objective)')

    @property
    def checks_on_next(self) -> bool:
        """Whether the line search judges its trials on the next step's paths (`make_step`'s check)."""
        return bool(self.line_search) and self.line_search_paths == "next"

    def theta0(self) -> dict[str, jax.Array]:
        """log of the base values (k_scale starts at 1)."""
        b = self.base
        start = {"f_cut": b.f_cut, "b0": b.b0, "a": b.a, "k_scale": 1.0, "damping_ratio": self.base_ratio}
        for k in self.params:
            if not float(start[k]) > 0:
                raise ValueError(f"base.{k} must be > 0 to tune log {k}, got {float(start[k])}")
        dtype = b.K.dtype
        return {k: jnp.log(jnp.asarray(start[k], dtype)) for k in self.params}

    def gains(self, theta: Mapping[str, jax.Array]) -> Gains:
        """Gains at log-parameters theta; k_scale keeps D / (dt K), damping_ratio sets D = r dt K."""
        b = self.base
        K, D = b.K, b.D
        if "k_scale" in theta:
            s = jnp.exp(theta["k_scale"])
            K, D = s * K, s * D
        if "damping_ratio" in theta:
            D = jnp.exp(theta["damping_ratio"]) * self.control.dt * K
        fields = {k: jnp.exp(theta[k]) for k in ("f_cut", "b0", "a") if k in theta}
        return b.replace(K=K, D=D, **fields)

    def member_metrics(self, theta, traj: Trajectory, control: ControllerConfig | None = None,
                       limits: Limits | None = None, checkpoint: bool | None = None,
                       payload: jax.Array | None = None) -> Metrics:
        """Metrics of one trajectory at theta (checkpointed in segments of `chunk` steps); `payload`
        () [kg] sets the real plant's payload mass for this path (`with_payload`)."""
        ck = self.checkpoint if checkpoint is None else checkpoint
        real = self.real
        if payload is not None:
            if real is None:
                raise ValueError("a payload per path needs the real plant (study.nric = true)")
            real = with_payload(real, payload)
        # The controller keeps the limits it is deployed with; tune.margin tightens only the measure.
        ctrl = fdc(self.nominal, real, self.gains(theta), control or self.control,
                   self.control_limits if self.control_limits is not None else self.limits)
        return simulate(ctrl, traj, limits if limits is not None else self.limits,
                        decimation=self.chunk if ck else 1, checkpoint=ck)[0]

    def metrics(self, theta, trajs: Trajectory, payload: jax.Array | None = None, **kw) -> Metrics:
        """Metrics of each stacked trajectory (leading axis) at theta; payload (n,) [kg] or None."""
        return _per_path(lambda tr, kg: self.member_metrics(theta, tr, payload=kg, **kw), trajs, payload)

    def member_terms(self, theta, traj: Trajectory, refs: jax.Array, payload: jax.Array | None = None):
        """(f_k, g_k1, g_k2, r_k) of one trajectory, (4,), and whether it counts (did not diverge);
        r_k = max(r_qd, r_qdd), the peak ratio of the tail term."""
        m = self.member_metrics(theta, traj, payload=payload)
        pos, rot = m.pos_err_rms_mm / refs[0], m.rot_err_rms_deg / refs[1]
        if self.tracking == "log":  # scale-free: a path's error doubling costs log 2, however small it is
            pos, rot = jnp.log(jnp.maximum(pos, 1e-9)), jnp.log(jnp.maximum(rot, 1e-9))
        terms = jnp.stack([pos + rot, jax.nn.relu(m.qd_ratio_max - 1.0), jax.nn.relu(m.qdd_ratio_max - 1.0),
                           peak_ratio(m.qd_ratio_max, m.qdd_ratio_max)])
        return terms, ~m.diverged & jnp.all(jnp.isfinite(terms))

    def objective(self, theta, trajs: Trajectory, mult: Multipliers, refs: jax.Array,
                  payload: jax.Array | None = None):
        """(L, StepAux) of the module docstring; refs = (pos_ref_mm, rot_ref_deg); payload (n,) [kg]."""
        terms, ok = _per_path(lambda tr, kg: self.member_terms(theta, tr, refs, kg), trajs, payload)
        return combine_terms(terms, ok, mult, self.aggregate, self.temperature, self.tail)[:2]

    @property
    def tail(self) -> tuple[float, float, float]:
        """(alpha, target, weight) of the tail term (`combine_terms`); descent "common" keeps the tail out of
        L (weight 0: it is the second objective, reported in StepAux.tail)."""
        return self.tail_fraction, self.tail_target, 0.0 if self.descent == "common" else self.tail_weight

    def value_and_grad(self, theta, trajs: Trajectory, mult: Multipliers, refs: jax.Array,
                       payload: jax.Array | None = None):
        """((L, StepAux), dL/dtheta) with the diverged members masked out of the gradient too.

        One forward pass per member, then one backward pass with the cotangent
        w_k (1, lambda + rho g_bar): dL/dtheta = sum_k w_k (df_k + (lambda + rho g_bar) . dg_k), the
        exact gradient of L. Per-member gradients are masked after the backward pass, so a member
        whose rollout blew up (whose gradient may be NaN) cannot poison the others.
        With descent "common" the second value is `common_direction` of dL/dtheta and of
        dCVaR/dtheta instead (the backward pass vmapped over the two cotangents), the pytree that
        the optimiser steps along (and that run_tune's history logs as the gradient).
        """
        n = trajs.t.shape[0]
        theta_b = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), theta)
        (terms, vjp, ok) = jax.vjp(
            lambda th: _per_path(lambda tr, kg, t: self.member_terms(t, tr, refs, kg), trajs, payload, th),
            theta_b, has_aux=True)
        loss, aux, cot = combine_terms(terms, ok, mult, self.aggregate, self.temperature, self.tail)
        mask = lambda g: jnp.sum(jnp.where(ok.reshape((n,) + (1,) * (g.ndim - 1)), g, 0.0), axis=0)
        if self.descent != "common":
            (g_b,) = vjp(cot)
            return (loss, aux), jax.tree_util.tree_map(mask, g_b)
        # the tail's own cotangent: d CVaR / d r_k on the members that count (the others rank last, at 0)
        r = jnp.where(ok, terms[:, 3], 0.0)
        cot_tail = jnp.zeros_like(cot).at[:, 3].set(jnp.where(ok, jax.grad(lambda x: cvar(x, self.tail_fraction))(r), 0.0))
        # one backward pass for both: the recomputed forward does not depend on the cotangent
        (g_b,) = jax.vmap(vjp)(jnp.stack([cot, cot_tail]))
        g = jax.tree_util.tree_map(jax.vmap(mask), g_b)
        g_f, g_tail = (jax.tree_util.tree_map(lambda x: x[i], g) for i in (0, 1))
        return (loss, aux), common_direction(g_f, g_tail)


def _per_path(f, trajs: Trajectory, payload: jax.Array | None, *more):
    """vmap of f(traj, payload, *more) over the paths (leading axes), payload None passed as None."""
    if payload is None:
        return jax.vmap(lambda tr, *x: f(tr, None, *x))(trajs, *more)
    return jax.vmap(f)(trajs, payload, *more)


# The saturation gradients flow through: a smooth counterpart of each (hard ones have flat pieces).
_GRADIENT_SATURATION = {"none": "none", "paper": "smooth", "continuous": "smooth", "smooth": "smooth",
                        "constraint": "constraint_smooth", "constraint_smooth": "constraint_smooth"}


def make_problem(cfg: TuneConfig, checkpoint: bool = True) -> TuneProblem:
    """The TuneProblem of a config (models loaded in the study's dtype)."""
    st, ts = cfg.study, cfg.tune
    dtype = np.dtype(st.dtype)
    judged = st.controller().saturation
    control = st.controller(saturation=judged if ts.gradient_saturation == "exact" else _GRADIENT_SATURATION[judged],
                            sharpness=ts.sharpness)
    base = cfg.base.gains(st.dt, control.impedance)
    base = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), base)
    full = cfg.limits.limits()
    cast = lambda lim: jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), lim)  # scaled first, then cast to the dtype
    ratio = cfg.base.damping_ratio if cfg.base.D is None else \
        float(np.mean(np.asarray(base.D) / (st.dt * np.asarray(base.K))))
    nominal = study_robot(st, dtype)
    return TuneProblem(nominal=nominal,
                       real=real_plant_for(nominal, st.real_model, dtype=dtype)[0] if st.nric else None,
                       base=base, control=control, limits=cast(full.scaled(1 - ts.margin)), params=ts.params, chunk=ts.chunk,
                       checkpoint=checkpoint, base_ratio=float(ratio), aggregate=ts.aggregate,
                       temperature=ts.temperature, tracking=ts.tracking, line_search=ts.line_search,
                       line_search_paths=ts.line_search_paths, line_search_keep_inside=ts.line_search_keep_inside,
                       control_limits=cast(full), tail_fraction=ts.tail_fraction, tail_target=ts.tail_target,
                       tail_weight=ts.penalty if ts.tail_fraction > 0 else 0.0, descent=ts.descent)


def _trajectories(spec, given, st, dtype, limits=None):
    """Names, stacked trajectories and the real plant's payload per path ((n,) [kg] or None) of a spec
    (`given` {name: Trajectory} replaces its paths; the payloads are drawn for them all the same); another
    arm's builtin and random paths are timed by `limits` (the study's `Limits`)."""
    trajs = given if given is not None else load_trajectories(spec, st.dt, st.duration, study_robot(st), limits)
    kg = path_payloads(spec.payload_kg, len(trajs), spec.random_seed)
    return (list(trajs), jax.tree_util.tree_map(jnp.asarray, stack_trajectories(trajs, st.dt, dtype)),
            None if kg is None else jnp.asarray(kg, dtype))


WARMUP_FRACTION = 0.1  # of the run's steps, over which "warmup_cosine" raises the step size from 0


def _optimizer(cfg: TuneConfig, n_steps: int = 1) -> optax.GradientTransformation:
    """adam on the log-parameters, its step size by tune.schedule over the run's n_steps; the same
    object for the same settings (`_optimizer_of`), so that runs of one process share their step.

    "constant": tune.learning_rate throughout. "cosine": decays from it to 0, so the last iterate
    settles. "warmup_cosine": rises linearly from 0 over the first WARMUP_FRACTION of the steps,
    then decays the same way. adam's first steps are about the step size whatever the gradient's
    scale, so a run started from a good point (a sweep's best) moves away from it at full size
    under "cosine"; the warm-up keeps its first steps small.

    With tune.clip_norm c the gradient's global norm is clipped to c first. adam is blind to the
    gradient's scale but not to its scale over time: one step on which a path leaves the limits
    can give the penalty a gradient 1000x the others, and adam's second moment (beta2 = 0.999)
    then keeps that step's direction for the rest of a short run. Clipped, it counts as a few
    ordinary steps.
    """
    ts = cfg.tune
    return _optimizer_of(ts, max(n_steps, 1) if ts.schedule != "constant" else 1)


@functools.lru_cache(maxsize=64)
def _optimizer_of(ts, n: int) -> optax.GradientTransformation:
    """`_optimizer` of tune settings `ts` over n steps (n = 1 for a constant step size)."""
    # descent "common": plain steps along `common_direction`, whose signs and length carry the two
    # objectives' agreement; adam would rescale each coordinate and could lose the common descent
    method = optax.sgd if ts.descent == "common" else optax.adam
    if ts.schedule == "cosine":
        opt = method(optax.cosine_decay_schedule(ts.learning_rate, n))
    elif ts.schedule == "warmup_cosine":
        warm = max(1, round(WARMUP_FRACTION * n))
        opt = method(optax.warmup_cosine_decay_schedule(0.0, ts.learning_rate, warm, max(n, warm + 1)))
    else:
        opt = method(ts.learning_rate)
    return opt if ts.clip_norm is None else optax.chain(optax.clip_by_global_norm(ts.clip_norm), opt)
