"""Running a tuning study from a config: the loop, the held-out judgement, the files it writes."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np
import optax

from fdc_jax.control.config import Saturation
from fdc_jax.control.gains import Gains
from fdc_jax.control.limits import Limits
from fdc_jax.sim.rollout import simulate
from fdc_jax.common.figures import save_figure
from fdc_jax.common.files import ensure_writable_dir
from fdc_jax.sim.metrics import within_limits
from fdc_jax.studies.config import TuneConfig, config_hash
from fdc_jax.studies.config_reader import as_config
from fdc_jax.studies.results import device_label, library_version
from fdc_jax.control.targets import Trajectory
from fdc_jax.studies.gains_file import gains_from_json, gains_to_json
from fdc_jax.studies.designs import trajectory_digest
from fdc_jax.model.robot import with_payload
from fdc_jax.studies.tune import _per_path, _trajectories, TuneProblem, _optimizer, make_problem
from fdc_jax.studies.tune_step import make_step
from fdc_jax.studies.tune_objective import Multipliers, initial_multipliers
from fdc_jax.studies.tune_checkpoint import CHECKPOINT, RunState, load_checkpoint, save_checkpoint


def data_order(cfg: TuneConfig, n_train: int, m: int) -> list[list[np.ndarray]]:
    """The data order of a whole run, fixed up front: per epoch, its batches of m path indices.

    Drawn from tune.data_seed (study.seed where that is None), so that a resumed run replays it,
    and runs that differ only in data_seed see the same paths, with the same payloads, in other
    orders."""
    rng = np.random.default_rng(cfg.study.seed if cfg.tune.data_seed is None else cfg.tune.data_seed)
    return [_batches(n_train, m, rng) for _ in range(cfg.tune.epochs)]


def _batches(n: int, m: int, rng: np.random.Generator) -> list[np.ndarray]:
    """One epoch: a permutation of n split into batches of m, the last topped up from the start."""
    perm = rng.permutation(n)
    k = -(-n // m)
    idx = np.concatenate([perm, perm[: k * m - n]]) if k * m > n else perm
    return [idx[i * m:(i + 1) * m] for i in range(k)]


def run_tune(config, out_dir, *, progress: bool = True, train: Mapping[str, Trajectory] | None = None,
             holdout: Mapping[str, Trajectory] | None = None, resume: bool = False) -> Path:
    """Tune a TuneConfig (or TOML path, or dict) into `out_dir`; return the tuned gains.json path.

    Writes gains.json (`gains_to_json`), history.csv (one row per gradient step), history.png,
    holdout.csv (base and tuned gains on every held-out trajectory, hard metrics) and summary.json.
    `train` / `holdout` (name -> Trajectory) replace the config's trajectories. A checkpoint is
    saved every `tune.checkpoint_every` steps (`fdc_jax.studies.tune_checkpoint`); `resume=True`
    continues from it and ends with the files of an uninterrupted run.
    """
    cfg = as_config(config, "tune")
    out = Path(out_dir)
    ensure_writable_dir(out, need_bytes=1 << 20)  # tuning writes a few MiB
    with jax.enable_x64(cfg.study.dtype == "float64"):
        return _run_tune(cfg, out, progress, train, holdout, resume)


def _run_tune(cfg: TuneConfig, out: Path, progress, train, holdout, resume: bool = False) -> Path:
    import pandas as pd
    if progress:
        from tqdm.auto import tqdm  # a notebook widget where available
    else:
        from tqdm import tqdm  # disabled: no widget warning in kernels without ipywidgets
    st, ts = cfg.study, cfg.tune
    dtype = np.dtype(st.dtype)
    problem = make_problem(cfg)
    train_names, train_trajs, train_kg = _trajectories(cfg.train, train, st, dtype, cfg.limits.limits())
    hold_names, hold_trajs, hold_kg = _trajectories(cfg.holdout, holdout, st, dtype, cfg.limits.limits())
    n_train = len(train_names)
    m = min(ts.batch_size, n_train)
    theta = problem.theta0()
    opt = _optimizer(cfg, ts.epochs * -(-n_train // m))  # the run's step count (for a schedule)
    opt_state = opt.init(theta)
    step = make_step(problem, opt)

    # Normalisation of the tracking terms: given, or the base gains' mean on the training set.
    refs = [ts.pos_ref_mm, ts.rot_ref_deg]
    if None in refs:
        base_m = jax.jit(problem.metrics)(theta, train_trajs, train_kg)
        ok = ~np.asarray(base_m.diverged)
        measured = [float(np.mean(np.asarray(x)[ok])) if ok.any() else 1.0
                    for x in (base_m.pos_err_rms_mm, base_m.rot_err_rms_deg)]
        refs = [r if r is not None else max(v, 1e-6) for r, v in zip(refs, measured)]
    refs_a = jnp.asarray(refs, dtype)
    al = ts.constraint == "augmented_lagrangian"
    per_path = ts.aggregate == "per_path"
    mult = initial_multipliers(cfg, n_train)

    def mult_of(idx):  # what the step sees: the batch members' multiplier rows for per_path
        return Multipliers(mult.lam[idx], mult.rho) if per_path else mult

    kg_of = lambda idx: None if train_kg is None else train_kg[idx]  # the batch's payloads travel with it

    schedule = data_order(cfg, n_train, m)
    flat = [(e, i, idx) for e, epoch in enumerate(schedule) for i, idx in enumerate(epoch)]
    held = problem.checks_on_next
    if held and n_train <= m:
        raise ValueError(f'tune.line_search_paths = "next" judges each step on other paths: it needs more training '
                         f"paths than tune.batch_size ({m}), got {n_train}")

    def check_of(j):  # the step's check batch: the next step's paths (the last step: the first's)
        idx = flat[(j + 1) % len(flat)][2]
        return (jax.tree_util.tree_map(lambda x: x[idx], train_trajs), mult_of(idx), kg_of(idx)) if held else None
    run = RunState(step=0, history=[], prev_g=None, epoch_g=[], member_g=np.zeros((n_train, 2)))
    chash = config_hash(cfg, extra=trajectory_digest(train_trajs))
    ck_path = out / CHECKPOINT
    if resume:
        (theta, opt_state, mult, refs_a), run = load_checkpoint(ck_path, chash, (theta, opt_state, mult, refs_a))
    elif ck_path.exists():
        raise ValueError(f"{out} holds a tuning checkpoint: pass --resume (resume=True) to continue it, "
                         f"or use a new output directory")

    t0 = time.perf_counter()
    first = jax.tree_util.tree_map(lambda x: x[:m], train_trajs)
    compiled = step.lower(theta, opt_state, mult_of(flat[0][2]), first, refs_a, kg_of(flat[0][2]),
                          check_of(0)).compile()
    cost = {"compile_s": time.perf_counter() - t0, **_memory(compiled)}

    step_times = []
    bar = tqdm(total=len(flat), initial=run.step, unit="step", desc=f"tune {st.name}", disable=not progress,
               dynamic_ncols=True)
    with bar:
        for epoch, i, idx in flat[run.step:]:
            batch = jax.tree_util.tree_map(lambda x: x[idx], train_trajs)
            t1 = time.perf_counter()
            new_theta, opt_state, loss, aux, grads, ok = jax.block_until_ready(
                compiled(theta, opt_state, mult_of(idx), batch, refs_a, kg_of(idx), check_of(run.step)))
            step_times.append(time.perf_counter() - t1)
            g = np.asarray(aux.violation)
            run.epoch_g.append(g.tolist())
            run.member_g[idx] = np.asarray(aux.member_violation)
            lam = np.asarray(mult.lam)[idx].max(axis=0) if per_path else np.asarray(mult.lam)
            run.history.append({"epoch": epoch, "step": run.step, "loss": float(loss),
                                "tracking": float(aux.tracking), "qd_excess": float(g[0]),
                                "qdd_excess": float(g[1]), "lambda_qd": float(lam[0]),
                                "lambda_qdd": float(lam[1]), "rho": float(mult.rho),
                                "n_diverged": int(aux.n_diverged), "batch": m,
                                "grad_norm": float(optax.tree.norm(grads)), "skipped": not bool(ok),
                                "step_taken": float(aux.step_taken),
                                **{k: float(np.exp(theta[k])) for k in problem.params},
                                **{f"grad_log_{k}": float(grads[k]) for k in problem.params}})
            theta = new_theta
            run.step += 1
            if al and i == len(schedule[epoch]) - 1:  # PHR multiplier update, once per epoch
                g_ep = run.member_g if per_path else np.mean(run.epoch_g, axis=0)
                viol = float(g_ep.max(axis=0).sum()) if per_path else float(g_ep.sum())
                rho = float(mult.rho)
                lam = np.asarray(mult.lam) + rho * g_ep
                if run.prev_g is not None and viol > 0.25 * run.prev_g:
                    rho = min(rho * ts.rho_growth, ts.rho_max)
                run.prev_g, run.epoch_g = viol, []
                mult = Multipliers(jnp.asarray(lam, dtype), jnp.asarray(rho, dtype))
            if run.step % ts.checkpoint_every == 0 or run.step == len(flat):
                save_checkpoint(ck_path, chash, (theta, opt_state, mult, refs_a), run)
            bar.update(1)
            bar.set_postfix(loss=f"{float(loss):.4g}", viol=f"{float(g.sum()):.3g}")
    history, n_steps = run.history, run.step

    tuned = problem.gains(theta)
    base = problem.gains(problem.theta0())
    hold = _judge(problem, {"base": base, "tuned": tuned}, hold_trajs, hold_names, cfg, hold_kg)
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
    cost.update(step_s=float(np.median(step_times[1:] or step_times)) if step_times else None, batch=m,
                steps_per_trajectory=int(train_trajs.t.shape[1]), chunk=ts.chunk)
    summary = {"fdc_jax_version": library_version(), "config_hash": config_hash(cfg), "device": device_label(),
               "dtype": st.dtype, "config": cfg.to_dict(), "train": train_names, "holdout": hold_names,
               **({"train_payload_kg": np.asarray(train_kg).tolist()} if train_kg is not None else {}),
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


def _judge(problem: TuneProblem, gains: dict[str, Gains], trajs, names, cfg: TuneConfig, payload=None):
    """Hard metrics (continuous saturation, eq. (3) limits) of each gain set on each trajectory
    (payload (n,) [kg]: the real plant's on each, or None)."""
    import pandas as pd
    control = cfg.study.controller()
    if control.saturation == Saturation.SMOOTH:
        control = control.replace(saturation="continuous")
    dtype = trajs.t.dtype
    lim = cfg.limits.limits()
    limits = Limits(jnp.asarray(lim.qd_max, dtype), jnp.asarray(lim.qdd_max, dtype))

    @jax.jit
    def evaluate(g, trajs, payload):
        def one(tr, kg):
            real = problem.real if kg is None else with_payload(problem.real, kg)
            return simulate(problem.nominal, g, tr, control, limits, real=real, decimation=tr.t.shape[0])[0]
        return _per_path(one, trajs, payload)

    rows = []
    for label, g in gains.items():
        met = jax.device_get(evaluate(g, trajs, payload))
        for i, name in enumerate(names):
            row = {"gains": label, "trajectory": name}
            if payload is not None:
                row["payload_kg"] = float(payload[i])
            for k, x in met._asdict().items():
                x = np.asarray(x)[i]
                if x.ndim:
                    row.update({f"{k}_{j + 1}": float(v) for j, v in enumerate(x)})
                else:
                    row[k] = bool(x) if k == "diverged" else float(x)
            row["feasible"] = bool(within_limits(bool(row["diverged"]), row["qd_ratio_max"], row["qdd_ratio_max"]))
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
    save_figure(fig, path, dpi=120)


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
        _, trajs, kg = _trajectories(cfg.train, train, cfg.study, np.dtype(cfg.study.dtype), cfg.limits.limits())
        m = min(cfg.tune.batch_size, trajs.t.shape[0])
        batch = jax.tree_util.tree_map(lambda x: x[:m], trajs)
        kg = None if kg is None else kg[:m]
        opt = _optimizer(cfg)
        theta = problem.theta0()
        state = opt.init(theta)
        mult = initial_multipliers(cfg, m)
        refs = jnp.ones(2, trajs.t.dtype)
        step = make_step(problem, opt)
        t0 = time.perf_counter()
        compiled = step.lower(theta, state, mult, batch, refs, kg).compile()
        compile_s = time.perf_counter() - t0
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(theta, state, mult, batch, refs, kg))
            times.append(time.perf_counter() - t0)
    return {"compile_s": compile_s, "step_s": float(np.median(times)), "batch": int(m),
            "steps_per_trajectory": int(trajs.t.shape[1]), "checkpoint": checkpoint,
            "chunk": cfg.tune.chunk if checkpoint else 1, "device": device_label(),
            "dtype": cfg.study.dtype, **_memory(compiled)}


