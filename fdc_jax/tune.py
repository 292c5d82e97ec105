"""Gradient tuning of the impedance reshaping (b0, a, f_cut; optionally K and D) with optax.

The parameters are logarithms, theta = (log f_cut, log b0, log a[, log k_scale, log r]), so every
gain stays positive. The objective over a batch of training trajectories is

.. math::

    L(\\theta; \\lambda, \\rho) = f(\\theta) + \\sum_i \\lambda_i g_i(\\theta) + \\frac{\\rho}{2} \\sum_i g_i(\\theta)^2,
    \\quad f = \\overline{e_{pos}^{rms} / e_{pos}^{ref} + e_{rot}^{rms} / e_{rot}^{ref}},
    \\quad g = (\\overline{(r_{qd} - 1)^+}, \\overline{(r_{qdd} - 1)^+}) \\ge 0,

means over the batch members that did not diverge (diverged members are masked out and counted).
r_qd, r_qdd are the peak ratios max_{t,i} |qdot_i| / qdot_max,i (and for qddot) against the training
limits (1 - margin) x eq. (3): the very measure the held-out judgement uses. A peak is
differentiable almost everywhere (its gradient flows through the step and joint where it occurs);
the time integrals of the exceedance (`Metrics.qd_violation`) were tried first and pushed too
weakly near the limit, so tuned gains left the limits on held-out paths.

- ``constraint = "penalty"``: lambda_i = mu fixed (the config's `penalty` [1/s]), rho = 0.
- ``constraint = "augmented_lagrangian"`` (PHR): for g <= 0 with g >= 0 by construction the PHR
  term (max(0, lambda + rho g)^2 - lambda^2) / (2 rho) equals lambda g + rho g^2 / 2. After each
  epoch lambda_i <- lambda_i + rho mean_epoch(g_i), and rho <- min(growth rho, rho_max) when the
  epoch's total violation fell by less than 4x. lambda starts at 0, rho at `penalty`.

Gradients flow through the "smooth" spring-force saturation and checkpointed rollouts (one
rematerialised segment of `chunk` steps at a time). The result is judged on held-out trajectories
the optimiser never sees, with the study's own saturation ("continuous" for JD+CFS; "smooth" is
replaced by "continuous"), the limits of eq. (3) without margin, and the hard metrics (peak
ratios <= 1, time outside the limits). The tuned gains are the last iterate.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import math
import time
from pathlib import Path
from typing import Mapping, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from fdc_jax.gains import DT, ControllerConfig, Gains, Limits, make_gains
from fdc_jax.metrics import Metrics
from fdc_jax.robot import NOMINAL_MODEL, REAL_MODEL, Robot, load_robot
from fdc_jax.rollout import simulate
from fdc_jax.study_config import TuneConfig, as_config, config_hash
from fdc_jax.sweep import device_label, library_version, load_trajectories, stack_trajectories
from fdc_jax.targets import Trajectory

GAIN_FIELDS = ("K", "D", "b0", "a", "f_cut", "Ka", "Kp", "Ki")
_VECTOR_FIELDS = ("K", "D", "Ka", "Kp", "Ki")


# ------------------------------------------------------------------------------------------------
# Gains files
# ------------------------------------------------------------------------------------------------

def gains_to_json(gains: Gains, path: str | Path | None = None) -> str:
    """The gains as JSON (vectors as lists of floats, b0, a, f_cut as floats); written to `path` if given."""
    obj = {}
    for k in GAIN_FIELDS:
        v = np.asarray(jax.device_get(getattr(gains, k)), dtype=np.float64)
        obj[k] = v.tolist() if k in _VECTOR_FIELDS else float(v)
    text = json.dumps(obj, indent=2) + "\n"
    if path is not None:
        Path(path).write_text(text)
    return text


def gains_from_json(source: str | Path, dt: float = DT, impedance: str = "spd") -> Gains:
    """Gains from a JSON text or file written by `gains_to_json`, validated by `make_gains`."""
    text = str(source)
    if not text.lstrip().startswith("{"):
        path = Path(source)
        if not path.is_file():
            raise ValueError(f"gains file not found: {path}")
        text = path.read_text()
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"gains JSON is not valid: {exc}") from None
    if not isinstance(obj, dict):
        raise ValueError("gains JSON must be an object with the fields " + ", ".join(GAIN_FIELDS))
    unknown = set(obj) - set(GAIN_FIELDS)
    missing = set(GAIN_FIELDS) - set(obj)
    if unknown or missing:
        raise ValueError(f"gains JSON: unknown fields {sorted(unknown)}, missing fields {sorted(missing)}")
    return make_gains(obj["K"], obj["D"], b0=obj["b0"], a=obj["a"], f_cut=obj["f_cut"], Ka=obj["Ka"],
                      Kp=obj["Kp"], Ki=obj["Ki"], dt=dt, impedance=impedance)


# ------------------------------------------------------------------------------------------------
# The objective
# ------------------------------------------------------------------------------------------------

class Multipliers(NamedTuple):
    """Constraint weights of the objective (traced, so updating them does not recompile)."""

    lam: jax.Array  # (2,) on the peak excesses (r_qd - 1)+, (r_qdd - 1)+
    rho: jax.Array  # () [1/s^2] quadratic weight (0 for a fixed penalty)


class StepAux(NamedTuple):
    """What one evaluation of the objective reports."""

    tracking: jax.Array  # () f, normalised tracking error
    violation: jax.Array  # (2,) g, the batch-mean peak excesses
    n_diverged: jax.Array  # () members masked out


@dataclasses.dataclass(frozen=True)
class TuneProblem:
    """Models, base gains and static settings of one tuning problem; the parameters are traced."""

    nominal: Robot
    real: Robot | None
    base: Gains
    control: ControllerConfig  # with the smooth saturation, for gradients
    limits: Limits  # training limits ((1 - margin) x eq. (3))
    params: tuple[str, ...]
    chunk: int = 100  # [steps] checkpointed segment
    checkpoint: bool = True
    base_ratio: float = 30.0  # D = r dt K of the base gains (for damping_ratio)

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
                       limits: Limits | None = None, checkpoint: bool | None = None) -> Metrics:
        """Metrics of one trajectory at theta (checkpointed in segments of `chunk` steps)."""
        ck = self.checkpoint if checkpoint is None else checkpoint
        return simulate(self.nominal, self.gains(theta), traj, control or self.control,
                        limits if limits is not None else self.limits, real=self.real,
                        decimation=self.chunk if ck else 1, checkpoint=ck)[0]

    def metrics(self, theta, trajs: Trajectory, **kw) -> Metrics:
        """Metrics of each stacked trajectory (leading axis) at theta."""
        return jax.vmap(lambda tr: self.member_metrics(theta, tr, **kw))(trajs)

    def member_terms(self, theta, traj: Trajectory, refs: jax.Array):
        """(f_k, g_k1, g_k2) of one trajectory, (3,), and whether it counts (did not diverge)."""
        m = self.member_metrics(theta, traj)
        terms = jnp.stack([m.pos_err_rms_mm / refs[0] + m.rot_err_rms_deg / refs[1],
                           jax.nn.relu(m.qd_ratio_max - 1.0), jax.nn.relu(m.qdd_ratio_max - 1.0)])
        return terms, ~m.diverged & jnp.all(jnp.isfinite(terms))

    def objective(self, theta, trajs: Trajectory, mult: Multipliers, refs: jax.Array):
        """(L, StepAux) of the module docstring; refs = (pos_ref_mm, rot_ref_deg)."""
        terms, ok = jax.vmap(lambda tr: self.member_terms(theta, tr, refs))(trajs)
        return _combine(terms, ok, mult)[:2]

    def value_and_grad(self, theta, trajs: Trajectory, mult: Multipliers, refs: jax.Array):
        """((L, StepAux), dL/dtheta) with the diverged members masked out of the gradient too.

        One forward pass per member, then one backward pass with the cotangent
        w_k (1, lambda + rho g_bar): dL/dtheta = sum_k w_k (df_k + (lambda + rho g_bar) . dg_k), the
        exact gradient of L. Per-member gradients are masked after the backward pass, so a member
        whose rollout blew up (whose gradient may be NaN) cannot poison the others.
        """
        n = trajs.t.shape[0]
        theta_b = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), theta)
        (terms, vjp, ok) = jax.vjp(
            lambda th: jax.vmap(lambda t, tr: self.member_terms(t, tr, refs))(th, trajs), theta_b, has_aux=True)
        loss, aux, cot = _combine(terms, ok, mult)
        (g_b,) = vjp(cot)
        grads = jax.tree_util.tree_map(
            lambda g: jnp.sum(jnp.where(ok.reshape((n,) + (1,) * (g.ndim - 1)), g, 0.0), axis=0), g_b)
        return (loss, aux), grads


def _combine(terms: jax.Array, ok: jax.Array, mult: Multipliers):
    """L, StepAux and the per-member cotangent dL/dterms (n, 3) from member terms (n, 3)."""
    w = ok / jnp.maximum(jnp.sum(ok), 1)
    safe = jnp.where(ok[:, None], terms, 0.0)
    mean = jnp.sum(w[:, None] * safe, axis=0)  # (f_bar, g_bar_1, g_bar_2)
    f, g = mean[0], mean[1:]
    loss = f + jnp.sum(mult.lam * g) + 0.5 * mult.rho * jnp.sum(g * g)
    cot = w[:, None] * jnp.concatenate([jnp.ones(1, terms.dtype), mult.lam + mult.rho * g])[None, :]
    return loss, StepAux(f, g, jnp.sum(~ok)), jnp.where(ok[:, None], cot, 0.0)


def initial_multipliers(cfg: TuneConfig) -> Multipliers:
    """lambda = 0, rho = penalty for the augmented Lagrangian; lambda = penalty, rho = 0 for a fixed penalty."""
    ts, dtype = cfg.tune, np.dtype(cfg.study.dtype)
    if ts.constraint == "augmented_lagrangian":
        return Multipliers(jnp.zeros(2, dtype), jnp.asarray(ts.penalty, dtype))
    return Multipliers(jnp.full(2, ts.penalty, dtype), jnp.asarray(0.0, dtype))


def make_step(problem: TuneProblem, optimizer: optax.GradientTransformation):
    """The jitted update (theta, opt_state, mult, trajs, refs) -> (theta, opt_state, loss, aux, grads, ok).

    loss, aux and grads are those at the incoming theta. A step whose loss or gradient is not
    finite leaves theta and the optimiser state unchanged (ok = False).
    """
    def step(theta, opt_state, mult, trajs, refs):
        (loss, aux), grads = problem.value_and_grad(theta, trajs, mult, refs)
        leaves = jax.tree_util.tree_leaves(grads)
        ok = jnp.isfinite(loss) & jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves]))
        updates, new_state = optimizer.update(grads, opt_state, theta)
        new_theta = optax.apply_updates(theta, updates)
        keep = lambda a, b: jax.tree_util.tree_map(lambda x, y: jnp.where(ok, x, y), a, b)
        return keep(new_theta, theta), keep(new_state, opt_state), loss, aux, grads, ok

    return jax.jit(step)


# ------------------------------------------------------------------------------------------------
# Set-up from a config
# ------------------------------------------------------------------------------------------------

def make_problem(cfg: TuneConfig, checkpoint: bool = True) -> TuneProblem:
    """The TuneProblem of a config (models loaded in the study's dtype)."""
    st, ts = cfg.study, cfg.tune
    dtype = np.dtype(st.dtype)
    control = st.controller(saturation="smooth", sharpness=ts.sharpness) \
        if st.controller().saturation != "none" else st.controller()
    base = cfg.base.gains(st.dt, control.impedance)
    base = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), base)
    lim = cfg.limits.limits()
    lim = Limits(qd_max=jnp.asarray(lim.qd_max * (1 - ts.margin), dtype),
                 qdd_max=jnp.asarray(lim.qdd_max * (1 - ts.margin), dtype))
    ratio = cfg.base.damping_ratio if cfg.base.D is None else \
        float(np.mean(np.asarray(base.D) / (st.dt * np.asarray(base.K))))
    return TuneProblem(nominal=load_robot(st.nominal_model or NOMINAL_MODEL, dtype=dtype, nv=6),
                       real=load_robot(st.real_model or REAL_MODEL, dtype=dtype, nv=6) if st.nric else None,
                       base=base, control=control, limits=lim, params=ts.params, chunk=ts.chunk,
                       checkpoint=checkpoint, base_ratio=float(ratio))


def _trajectories(spec, given, st, dtype):
    trajs = given if given is not None else load_trajectories(spec, st.dt, st.duration)
    return list(trajs), jax.tree_util.tree_map(jnp.asarray, stack_trajectories(trajs, st.dt, dtype))


def _batches(n: int, m: int, rng: np.random.Generator) -> list[np.ndarray]:
    """One epoch: a permutation of n split into batches of m, the last topped up from the start."""
    perm = rng.permutation(n)
    k = -(-n // m)
    idx = np.concatenate([perm, perm[: k * m - n]]) if k * m > n else perm
    return [idx[i * m:(i + 1) * m] for i in range(k)]


def _optimizer(cfg: TuneConfig) -> optax.GradientTransformation:
    return optax.adam(cfg.tune.learning_rate)


def _memory(compiled) -> dict:
    mem = compiled.memory_analysis()
    return {} if mem is None else {k: int(getattr(mem, k)) for k in dir(mem) if k.endswith("_in_bytes")}


def gradient_step_cost(config, *, checkpoint: bool = True, repeats: int = 3,
                       train: Mapping[str, Trajectory] | None = None) -> dict:
    """Compile and time one gradient step of a tuning config on its first training batch.

    Returns compile_s, step_s (median of `repeats`), the batch shape, and XLA's compiled memory
    analysis (`*_in_bytes`, where the backend provides it; temp_size is the activation memory).
    """
    cfg = as_config(config, "tune")
    with jax.enable_x64(cfg.study.dtype == "float64"):
        problem = make_problem(cfg, checkpoint=checkpoint)
        _, trajs = _trajectories(cfg.train, train, cfg.study, np.dtype(cfg.study.dtype))
        m = min(cfg.tune.batch_size, trajs.t.shape[0])
        batch = jax.tree_util.tree_map(lambda x: x[:m], trajs)
        opt = _optimizer(cfg)
        theta = problem.theta0()
        state = opt.init(theta)
        mult = initial_multipliers(cfg)
        refs = jnp.ones(2, trajs.t.dtype)
        step = make_step(problem, opt)
        t0 = time.perf_counter()
        compiled = step.lower(theta, state, mult, batch, refs).compile()
        compile_s = time.perf_counter() - t0
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(theta, state, mult, batch, refs))
            times.append(time.perf_counter() - t0)
    return {"compile_s": compile_s, "step_s": float(np.median(times)), "batch": int(m),
            "steps_per_trajectory": int(trajs.t.shape[1]), "checkpoint": checkpoint,
            "chunk": cfg.tune.chunk if checkpoint else 1, "device": device_label(),
            "dtype": cfg.study.dtype, **_memory(compiled)}


# ------------------------------------------------------------------------------------------------
# The run
# ------------------------------------------------------------------------------------------------

def run_tune(config, out_dir, *, progress: bool = True, train: Mapping[str, Trajectory] | None = None,
             holdout: Mapping[str, Trajectory] | None = None) -> Path:
    """Tune a TuneConfig (or TOML path, or dict) into `out_dir`; return the tuned gains.json path.

    Writes gains.json (`gains_to_json`), history.csv (one row per gradient step), history.png,
    holdout.csv (base and tuned gains on every held-out trajectory, hard metrics) and summary.json.
    `train` / `holdout` (name -> Trajectory) replace the config's trajectories.
    """
    cfg = as_config(config, "tune")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / ".write-test").write_bytes(b"ok")
        (out / ".write-test").unlink()
    except OSError as exc:
        raise OSError(f"output directory {out} is not writable: {exc.strerror or exc}") from None
    free = shutil.disk_usage(out).free
    if free < 1 << 20:
        raise OSError(f"output directory {out} has only {free / 2**20:.2f} MiB free; tuning writes a few MiB")
    with jax.enable_x64(cfg.study.dtype == "float64"):
        return _run_tune(cfg, out, progress, train, holdout)


def _run_tune(cfg: TuneConfig, out: Path, progress, train, holdout) -> Path:
    import pandas as pd
    if progress:
        from tqdm.auto import tqdm  # a notebook widget where available
    else:
        from tqdm import tqdm  # disabled: no widget warning in kernels without ipywidgets
    st, ts = cfg.study, cfg.tune
    dtype = np.dtype(st.dtype)
    problem = make_problem(cfg)
    train_names, train_trajs = _trajectories(cfg.train, train, st, dtype)
    hold_names, hold_trajs = _trajectories(cfg.holdout, holdout, st, dtype)
    n_train = len(train_names)
    m = min(ts.batch_size, n_train)
    theta = problem.theta0()
    opt = _optimizer(cfg)
    opt_state = opt.init(theta)
    step = make_step(problem, opt)

    # Normalisation of the tracking terms: given, or the base gains' mean on the training set.
    refs = [ts.pos_ref_mm, ts.rot_ref_deg]
    if None in refs:
        base_m = jax.jit(problem.metrics)(theta, train_trajs)
        ok = ~np.asarray(base_m.diverged)
        measured = [float(np.mean(np.asarray(x)[ok])) if ok.any() else 1.0
                    for x in (base_m.pos_err_rms_mm, base_m.rot_err_rms_deg)]
        refs = [r if r is not None else max(v, 1e-6) for r, v in zip(refs, measured)]
    refs_a = jnp.asarray(refs, dtype)
    al = ts.constraint == "augmented_lagrangian"
    mult = initial_multipliers(cfg)

    t0 = time.perf_counter()
    first = jax.tree_util.tree_map(lambda x: x[:m], train_trajs)
    compiled = step.lower(theta, opt_state, mult, first, refs_a).compile()
    cost = {"compile_s": time.perf_counter() - t0, **_memory(compiled)}

    rng = np.random.default_rng(st.seed)
    history, prev_g, n_steps, step_times = [], None, 0, []
    bar = tqdm(total=ts.epochs * -(-n_train // m), unit="step", desc=f"tune {st.name}", disable=not progress,
               dynamic_ncols=True)
    with bar:
        for epoch in range(ts.epochs):
            gs = []
            for idx in _batches(n_train, m, rng):
                batch = jax.tree_util.tree_map(lambda x: x[idx], train_trajs)
                t1 = time.perf_counter()
                new_theta, opt_state, loss, aux, grads, ok = jax.block_until_ready(
                    compiled(theta, opt_state, mult, batch, refs_a))
                step_times.append(time.perf_counter() - t1)
                g = np.asarray(aux.violation)
                gs.append(g)
                history.append({"epoch": epoch, "step": n_steps, "loss": float(loss),
                                "tracking": float(aux.tracking), "qd_excess": float(g[0]),
                                "qdd_excess": float(g[1]), "lambda_qd": float(mult.lam[0]),
                                "lambda_qdd": float(mult.lam[1]), "rho": float(mult.rho),
                                "n_diverged": int(aux.n_diverged), "batch": m,
                                "grad_norm": float(optax.tree.norm(grads)),
                                "skipped": not bool(ok), "time_s": step_times[-1],
                                **{k: float(np.exp(theta[k])) for k in problem.params},
                                **{f"grad_log_{k}": float(grads[k]) for k in problem.params}})
                theta = new_theta
                n_steps += 1
                bar.update(1)
                bar.set_postfix(loss=f"{float(loss):.4g}", viol=f"{float(g.sum()):.3g}")
            if al:  # PHR multiplier update, once per epoch
                g_ep = np.mean(gs, axis=0)
                lam = np.asarray(mult.lam) + float(mult.rho) * g_ep
                rho = float(mult.rho)
                if prev_g is not None and g_ep.sum() > 0.25 * prev_g:
                    rho = min(rho * ts.rho_growth, ts.rho_max)
                prev_g = float(g_ep.sum())
                mult = Multipliers(jnp.asarray(lam, dtype), jnp.asarray(rho, dtype))

    tuned = problem.gains(theta)
    base = problem.gains(problem.theta0())
    hold = _judge(problem, {"base": base, "tuned": tuned}, hold_trajs, hold_names, cfg)
    hist = pd.DataFrame(history)
    hist.to_csv(out / "history.csv", index=False)
    hold.to_csv(out / "holdout.csv", index=False)
    gains_path = out / "gains.json"
    try:  # the file must read back through make_gains (D > dt K for the stable PD, positivity)
        gains_from_json(gains_to_json(tuned, gains_path), st.dt, problem.control.impedance)
        valid = True
    except ValueError as exc:
        valid = str(exc)
    _plot(hist, problem.params, out / "history.png")
    cost.update(step_s=float(np.median(step_times[1:] or step_times)), batch=m,
                steps_per_trajectory=int(train_trajs.t.shape[1]), chunk=ts.chunk)
    summary = {"fdc_jax_version": library_version(), "config_hash": config_hash(cfg), "device": device_label(),
               "dtype": st.dtype, "config": cfg.to_dict(), "train": train_names, "holdout": hold_names,
               "refs": {"pos_ref_mm": refs[0], "rot_ref_deg": refs[1]},
               "initial": {k: float(np.exp(problem.theta0()[k])) for k in problem.params},
               "tuned": {k: float(np.exp(theta[k])) for k in problem.params},
               "multipliers": {"lambda": np.asarray(mult.lam).tolist(), "rho": float(mult.rho)},
               "best_feasible": _best_feasible(hist, problem.params),
               "steps": n_steps, "skipped_steps": int(hist["skipped"].sum()) if len(hist) else 0,
               "diverged_members": int(hist["n_diverged"].sum()) if len(hist) else 0,
               "gains_valid": valid, "gradient_step": cost, "holdout_summary": _holdout_summary(hold)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return gains_path


def _judge(problem: TuneProblem, gains: dict[str, Gains], trajs, names, cfg: TuneConfig):
    """Hard metrics (continuous saturation, eq. (3) limits) of each gain set on each trajectory."""
    import pandas as pd
    control = cfg.study.controller()
    if control.saturation == "smooth":
        control = control.replace(saturation="continuous")
    dtype = trajs.t.dtype
    lim = cfg.limits.limits()
    limits = Limits(jnp.asarray(lim.qd_max, dtype), jnp.asarray(lim.qdd_max, dtype))

    @jax.jit
    def evaluate(g, trajs):
        def one(tr):
            return simulate(problem.nominal, g, tr, control, limits, real=problem.real,
                            decimation=tr.t.shape[0])[0]
        return jax.vmap(one)(trajs)

    rows = []
    for label, g in gains.items():
        met = jax.device_get(evaluate(g, trajs))
        for i, name in enumerate(names):
            row = {"gains": label, "trajectory": name}
            for k, x in met._asdict().items():
                x = np.asarray(x)[i]
                if x.ndim:
                    row.update({f"{k}_{j + 1}": float(v) for j, v in enumerate(x)})
                else:
                    row[k] = bool(x) if k == "diverged" else float(x)
            row["feasible"] = (not row["diverged"]) and row["qd_ratio_max"] <= 1 and row["qdd_ratio_max"] <= 1
            rows.append(row)
    return pd.DataFrame(rows)


def _best_feasible(hist, params) -> dict | None:
    """The evaluated iterate with the lowest tracking loss and no limit exceeded on its batch."""
    if not len(hist):
        return None
    ok = hist[(hist["qd_excess"] == 0) & (hist["qdd_excess"] == 0) & (hist["n_diverged"] == 0)]
    if not len(ok):
        return None
    row = ok.loc[ok["tracking"].idxmin()]
    return {"step": int(row["step"]), "tracking": float(row["tracking"]), **{k: float(row[k]) for k in params}}


def _holdout_summary(hold) -> dict:
    out = {}
    for label, df in hold.groupby("gains"):
        ok = df[~df["diverged"]]
        out[label] = {"n": len(df), "n_diverged": int(df["diverged"].sum()),
                      "n_feasible": int(df["feasible"].sum()),
                      **{f"{k}_mean": float(ok[k].mean()) if len(ok) else math.nan
                         for k in ("pos_err_rms_mm", "rot_err_rms_deg", "time_outside_s")},
                      **{f"{k}_max": float(ok[k].max()) if len(ok) else math.nan
                         for k in ("qd_ratio_max", "qdd_ratio_max")}}
    return out


def _plot(hist, params, path: Path) -> None:
    from matplotlib.figure import Figure  # no pyplot: leaves the caller's backend alone
    fig = Figure(figsize=(7, 8))
    ax = fig.subplots(3, 1, sharex=True)
    if len(hist):
        s = hist["step"]
        ax[0].plot(s, hist["loss"], label="loss L")
        ax[0].plot(s, hist["tracking"], label="tracking f")
        ax[1].semilogy(s, hist["qd_excess"] + 1e-12, label="peak |qdot| / limit - 1")
        ax[1].semilogy(s, hist["qdd_excess"] + 1e-12, label="peak |qddot| / limit - 1")
        for k in params:
            ax[2].semilogy(s, hist[k] / hist[k].iloc[0], label=k)
    ax[0].set_ylabel("objective")
    ax[1].set_ylabel("eq. (3) violation")
    ax[2].set_ylabel("value / initial")
    ax[2].set_xlabel("gradient step")
    for a in ax:
        a.legend(loc="best", fontsize=8)
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
