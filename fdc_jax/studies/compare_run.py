"""`studies/compare_tuners.py`: gradient tuning vs a Sobol sweep, Optuna TPE and CMA-ES at equal rollout-step budget.

All four tune (log f_cut, log b0, log a) of JD + the config's `saturation` ("constraint_smooth" by
default) and `governor` ("none" by default; "clip": `fdc_jax.control.governor`), margin m, on the
same training crossings, for each limit scale s (qd_max and
qddot_max of eq. (24) times s), against the same objective

    J = mean_k e_k + mu mean_k g_k,   e_k = pos_rms_k / pos_ref + rot_rms_k / rot_ref,
    g_k = (r_qd,k - 1)+ + (r_qdd,k - 1)+   (peak ratios against s x eq. (24); 10 if path k diverged),

so every training path counts (not their mean excess alone). With `train_margin` t the peak ratios
in g_k are taken against (1 - t) s x eq. (24) (the gradient tuner's tune.margin; the controller
itself keeps s x eq. (24)), so that a pick keeps room for the paths it did not see; the fraction
inside is judged against s x eq. (24) itself, and holdout_J is J with the margin. With
`tail_fraction` alpha > 0, J += mu (CVaR_alpha(r) - `tail_target`)+ for every tuner alike
(`objective`; the gradient tuner's tune.tail_fraction): the mean of the worst alpha of the paths'
peak ratios r_k = max(r_qd,k, r_qdd,k), which sees how close the tail comes to the limits before
any path leaves them; `tail_target = "reference"` sets the target at each scale to the paper's
gains' own CVaR on the training paths (`resolve_tail`, judged before any tuner runs and not
charged; saved as picks.json's "tail_target"), so no pick pays for a tail no closer to the limits
than the reference gains'. Budget: the Sobol sweep's
n_trials x n_train x T rollout steps. Optuna's samplers get the same number of trials through
ask-and-tell, `batch` trials at a time, each batch evaluated in one vmapped call. The gradient tuner
(`fdc_jax.studies.tune_run.run_tune`, a multiplier per path, augmented Lagrangian, minibatches)
gets floor(budget / ((3 + k) m T)) steps of m paths: a checkpointed gradient step costs about three
rollouts (forward, recomputed forward, backward), and `line_search` k (`tune.line_search`: the
best of k fractions of adam's update, or none, by the objective on the step's paths) k more;
`line_search_paths = "next"` (`tune.line_search_paths`) judges them on the next step's paths
instead, against the step's start on those paths: k + 1 more. `line_search_keep_inside = true`
(`tune.line_search_keep_inside`) refuses a trial with more of those paths outside the limits.
`descent = "common"` (`tune.descent`, with a tail term) steps the gradient tuner along the common
descent of the tracking term and the tail CVaR instead of J's gradient, and takes a trial only where
neither gets worse on the paths that judge it: one backward pass more per step (3 + k + 1 + 1).
Each method's pick is its best trial by J
(the gradient tuner's: its last iterate; with `select_iterates` k, the best by J of its start and
k of its epoch ends, evenly spaced back from the last, each judged on every training path as a
sweep's trial is and charged to its budget: k x n_train x T fewer steps for the gradient). With
`warm_start_fraction` f, a fifth method spends f of the budget on the first f x n_trials points of the same Sobol sequence and the rest on the gradient
tuner started from the best of them ("sobol+gradient"), its step-size schedule
`warm_start_schedule` (default: `schedule`; "warmup_cosine" keeps its first steps small) and
its peak step size `warm_start_learning_rate` (default: `learning_rate`). `constraint` is the
gradient tuner's (`tune.constraint`): "augmented_lagrangian" (default) starts every path's
multiplier at 0 and raises it per epoch, so its early epochs weigh an excess less than J does;
"penalty" fixes the multiplier at mu, and the tuner's objective on its minibatch is then J itself.
With `gradient_paths` N the gradient tuner's steps draw their minibatches from N paths, the
training set followed by N - (n_train + nonsingular_train) more from the same families in the same
mix (`study_paths`), while its budget stays the sweep's on the shared training set and its
training J is judged there, as every pick's: a sampler compares its trials on one common set, a
gradient step needs no comparison and can see a fresh sample of paths each time.
`methods` (default: all of `METHODS`) runs only some; the paper's rows are always judged.
`clip_norm` c clips the gradient tuner's gradient to global norm c before adam (`tune.clip_norm`).
`tuner_seed` (or `--tuner-seed`; default: `seed`) seeds the tuners' own draws only: the Sobol
scramble, Optuna's samplers and the gradient tuner's data order (`tune.data_seed`). The paths and
payloads keep `seed`, so runs that differ in it repeat one study with other draws of each tuner.

With `nric = true` every rollout, in training and in judgement, drives the real plant
(models/indy7_real.xml, its own 1 kg payload) through NRIC (eq. 6), and the limits bind the real
plant's joint rates; the gradient tuner gets the same plant through study.nric. With `payload_kg` =
[lo, hi] as well, each path, training and held-out, gets its own payload mass, uniform in that range
(`fdc_jax.studies.designs.path_payloads`; the gradient tuner draws the same through train.payload_kg),
and results.csv gains the fraction inside per third of the range (`inside_LO-HIkg`).

Judged on held-out crossings per singularity type (never seen by any tuner) and the Fig. 7
non-singular path: the fraction inside s x eq. (24) (`within_limits`), the mean RMS position
error per type, the mean RMS orientation error, and `holdout_J`, the tuners' own objective J on
the held-out crossings (tracking in position and orientation, with the training refs). With
`holdout_nonsingular` N, also on N held-out random figure-eights, and `holdout_J_mix`, J on the
held-out paths in the training set's mix of crossings and figure-eights (the generalisation of
the very objective the tuners minimise). Beside them: the paper's gains (eq. 23, JD+CFS
continuous, f_cut = 300 N) as the reference row, and the same gains under the study's controller
("paper (study controller)": with the governor, the point the tuners must beat). Writes
DIR/results.csv, DIR/results.md, DIR/picks.json, DIR/trials.csv; `--resume` after a kill continues
the gradient tuners from their checkpoints in DIR; `--judge-only` judges the picks
of an earlier run in DIR again (new held-out keys of the config) and writes DIR/results.csv,
DIR/results.md and DIR/judge.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from fdc_jax.studies.compare_config import METHODS, load_config
from fdc_jax.studies.compare_gradient import run_gradient, select_iterate
from fdc_jax.studies.judge import (PARAMS, Evaluator, resolve_tail, set_watchdog, split_paths, study_J,
                                   tracking_refs, watched)
from fdc_jax.studies.path_sets import study_paths
from fdc_jax.studies.samplers import paper_gains, run_optuna, run_sobol
from fdc_jax.studies.stages import Stages


def _log(msg: str) -> None:
    """Progress of a long study, on stderr (stdout carries the result rows)."""
    print(f"[compare_tuners {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _method_json(mth: dict) -> dict:
    return {k: (np.asarray(v).tolist() if k == "theta" else v) for k, v in mth.items()}


def parser(description: str, default_config: str) -> argparse.ArgumentParser:
    """The command line of `studies/compare_tuners.py`."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--config", default=default_config)
    ap.add_argument("--out", default="out/compare_tuners")
    ap.add_argument("--judge-only", action="store_true", help="judge the picks of --out's results.csv again")
    ap.add_argument("--resume", action="store_true",
                    help="after a kill: skip the stages finished in --out (each method's pick, each judged row:"
                         " --out/stages) and continue the gradient tuners from their checkpoints")
    ap.add_argument("--methods", help="comma-separated methods to run, replacing the config's `methods` (a study"
                                      " split over processes: each its own --out)")
    ap.add_argument("--watchdog", type=float, metavar="S",
                    help="end the process (status 1, every thread's traceback on stderr) when one vmapped"
                         " evaluation runs longer than S seconds; continue with --resume")
    ap.add_argument("--tuner-seed", type=int, metavar="N",
                    help="the tuners' own seed, replacing the config's `tuner_seed` (the paths keep `seed`)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="change or add a key (CompareKeys)")
    return ap


def config_of(ap: argparse.ArgumentParser, args) -> dict:
    """The study's config from the command line: --config with --set, --tuner-seed and --methods applied (bad
    ones -> `ap.error`, exit 2); also arms the --watchdog."""
    if args.tuner_seed is not None and args.tuner_seed < 0:
        ap.error(f"--tuner-seed must be >= 0, got {args.tuner_seed}")
    if args.watchdog is not None and not args.watchdog > 0:
        ap.error(f"--watchdog must be > 0 seconds, got {args.watchdog}")
    set_watchdog(args.watchdog)
    try:
        cfg = load_config(Path(args.config), args.set)
    except ValueError as e:
        ap.error(str(e))
    if args.tuner_seed is not None:
        cfg["tuner_seed"] = args.tuner_seed
    if args.methods:
        cfg["methods"] = [m.strip() for m in args.methods.split(",") if m.strip()]
        unknown = set(cfg["methods"]) - set(METHODS)
        if unknown:
            ap.error(f"--methods: unknown {sorted(unknown)}, expected some of {list(METHODS)}")
    return cfg


def _tune(scale, cfg, ev, train, train_b, train_j, refs, paper_th, J0, worst0, T, out, resume, stages):
    """Every method's pick at one scale (the paper's gains under the study's controller first) and the
    samplers' trials: (methods, trials). Stages finished before a kill come from `stages`."""
    seed = cfg.get("tuner_seed", cfg["seed"])  # the tuners' own draws; the paths and payloads keep cfg["seed"]
    methods = {"paper (study controller)": {"theta": paper_th[0], "train_J": float(J0[0]),
                                            "train_worst_excess": float(worst0[0]), "row_steps": 0,
                                            "wall_s": 0.0, "trials": 1}}
    trials = []
    run = set(cfg.get("methods", METHODS))  # the config may pick some of METHODS

    def sweep(fn, name):  # a sampler's pick: its best trial by J, and every trial's record
        t0, s0 = time.perf_counter(), ev.row_steps
        th, J, worst = fn()
        best = int(np.argmin(J))
        mth = {"theta": th[best], "train_J": float(J[best]), "train_worst_excess": float(worst[best]),
               "row_steps": ev.row_steps - s0, "wall_s": time.perf_counter() - t0, "trials": len(J)}
        _log(f"scale {scale} {name}: {len(J)} trials in {mth['wall_s']:.0f} s, training J {J[best]:.4f}")
        return mth, [{"scale": scale, "method": name, "trial": i, **dict(zip(PARAMS, np.exp(t).tolist())),
                      "J": float(j), "worst_excess": float(w)} for i, (t, j, w) in enumerate(zip(th, J, worst))]

    def gradient(name, start, fraction=1.0, cost=(0, 0.0)):
        """The gradient tuner from start (theta, J, worst excess) on `fraction` of the budget; cost:
        (rollout steps, seconds) already spent on finding the start."""
        t0 = time.perf_counter() - cost[1]
        _log(f"scale {scale} {name}: tuning")
        info = run_gradient(train, scale, cfg, out, refs, T,
                            theta0=None if name == "gradient" else start[0], fraction=fraction,
                            tag="gradient" if name == "gradient" else "warm_gradient", resume=resume,
                            budget_paths=int(train_b.t.shape[0]))
        sel = select_iterate(ev, train_j, refs, cfg, info.pop("run_dir"), start)
        info.update(row_steps=info["row_steps"] + cost[0] + sel.pop("select_row_steps"),
                    wall_s=time.perf_counter() - t0)
        _log(f"scale {scale} {name}: {info['steps']} steps in {info['wall_s']:.0f} s, pick {sel['pick']}, "
             f"training J {sel['train_J']:.4f} (candidates {sel['candidates_J']})")
        return {**sel, **info}, None

    def warm_gradient():  # a Sobol sweep on `warm` of the budget, then the gradient tuner from its best trial
        t0, s0 = time.perf_counter(), ev.row_steps
        k = max(1, int(round(warm * cfg["n_trials"])))
        th_s, J_s, w_s = run_sobol(ev, train_j, refs, {**cfg, "n_trials": k}, seed, _log)
        i0 = int(np.argmin(J_s))
        return gradient("sobol+gradient", (th_s[i0], J_s[i0], w_s[i0]), 1.0 - k / cfg["n_trials"],
                        (ev.row_steps - s0, time.perf_counter() - t0))

    warm = cfg.get("warm_start_fraction")
    samplers = {"sobol": lambda: run_sobol(ev, train_j, refs, cfg, seed, _log),
                "optuna_tpe": lambda: run_optuna("tpe", ev, train_j, refs, cfg, seed, _log),
                "optuna_cmaes": lambda: run_optuna("cmaes", ev, train_j, refs, cfg, seed, _log)}
    tuners = {**{n: (lambda f=f, n=n: sweep(f, n)) for n, f in samplers.items()},
              "gradient": lambda: gradient("gradient", (paper_th[0], J0[0], worst0[0])),
              **({"sobol+gradient": warm_gradient} if warm else {})}  # each -> (pick, trials or None)
    for name, tune in tuners.items():
        if name not in run:
            continue
        saved = stages.get(f"pick_s{scale}_{name}")
        if saved is not None:  # --resume: tuned before the kill
            methods[name] = {**saved["method"], "theta": np.asarray(saved["method"]["theta"], float)}
            trials += saved.get("trials", [])
            _log(f"scale {scale} {name}: pick from {stages.dir} (resumed)")
            continue
        methods[name], new = tune()
        trials += new or []
        stages.put(f"pick_s{scale}_{name}", {"method": _method_json(methods[name]),
                                              **({"trials": new} if new is not None else {})})
    return methods, trials


def _judge_row(row, judge, paths, ns, refs, cfg):
    """`row` (scale, method, gains, tuning record) with its held-out judgement added: the fraction inside
    and the errors per singularity type, holdout_J, the held-out figure-eights' and Fig. 7's."""
    import jax
    from fdc_jax.studies.designs import payload_bands
    from fdc_jax.sim.metrics import within_limits
    kg_range = tuple(cfg["payload_kg"]) if "payload_kg" in cfg else None
    n_cross, n_ns = cfg["n_train"], cfg.get("nonsingular_train", 0)
    inside, errs, rots, Js, kgs = [], [], [], [], []
    for kind, trajs in paths["holdout"].items():
        m = judge(trajs)
        if kg_range is not None:
            kgs.append(np.asarray(split_paths(trajs)[1]))
        ok = np.asarray(within_limits(np.asarray(m.diverged), np.asarray(m.qd_ratio_max),
                                      np.asarray(m.qdd_ratio_max)))
        live = ~np.asarray(m.diverged)
        err, rot = np.asarray(m.pos_err_rms_mm)[live], np.asarray(m.rot_err_rms_deg)[live]
        row[f"inside_{kind}"] = float(ok.mean())
        row[f"err_mm_{kind}"] = float(err.mean()) if err.size else float("nan")
        inside.append(ok)
        errs.append(err)
        rots.append(rot)
        # the tuners' own objective on these paths (per-path terms; diverged paths count 10)
        Js.append(study_J(jax.tree_util.tree_map(lambda x: np.asarray(x)[None], m), refs, cfg)[0][0] * len(ok))
    n_hold = sum(len(x) for x in inside)
    row["inside_all"] = float(np.concatenate(inside).mean())
    row["err_mm_all"] = float(np.concatenate(errs).mean())
    if kg_range is not None:  # per payload band: the range in three equal parts
        row.update(payload_bands(np.concatenate(kgs), np.concatenate(inside), kg_range))
    row["err_deg_all"] = float(np.concatenate(rots).mean())
    row["holdout_J"] = float(sum(Js) / n_hold)
    if cfg.get("holdout_nonsingular"):
        m = judge(paths["holdout_nonsingular"])
        live = ~np.asarray(m.diverged)
        row["heldout_ns_inside"] = float(np.asarray(within_limits(np.asarray(m.diverged), np.asarray(
            m.qd_ratio_max), np.asarray(m.qdd_ratio_max))).mean())
        row["heldout_ns_err_mm"] = float(np.asarray(m.pos_err_rms_mm)[live].mean())
        row["heldout_ns_J"] = float(study_J(jax.tree_util.tree_map(lambda x: np.asarray(x)[None], m), refs,
                                            cfg)[0][0])
        # the held-out objective in the training set's mix of crossings and figure-eights
        row["holdout_J_mix"] = (n_cross * row["holdout_J"] + n_ns * row["heldout_ns_J"]) / (n_cross + n_ns)
    m = judge(ns)
    row["nonsingular_err_mm"] = float(np.asarray(m.pos_err_rms_mm)[0])
    row["nonsingular_inside"] = bool(within_limits(bool(np.asarray(m.diverged)[0]),
                                                   float(np.asarray(m.qd_ratio_max)[0]),
                                                   float(np.asarray(m.qdd_ratio_max)[0])))
    return row


def _write(out, rows, picks, trials, meta, cfg, judge_only):
    """results.csv and results.md, and picks.json with trials.csv (a tuning run) or judge.json (--judge-only)."""
    import pandas as pd
    from fdc_jax.common.files import markdown_table
    df = pd.DataFrame(rows)
    for scale in cfg["scales"]:
        ref = df[(df.scale == scale) & (df.method == "paper (JD+CFS)")]["nonsingular_err_mm"].iloc[0]
        df.loc[df.scale == scale, "nonsingular_err_vs_paper"] = df.loc[df.scale == scale, "nonsingular_err_mm"] / ref
    df.to_csv(out / "results.csv", index=False)
    if not judge_only:  # a --judge-only run keeps the tuning run's picks and trials
        pd.DataFrame(trials).to_csv(out / "trials.csv", index=False)
        (out / "picks.json").write_text(json.dumps({**meta, "picks": picks}, indent=2) + "\n")
    else:
        (out / "judge.json").write_text(json.dumps(meta, indent=2) + "\n")
    cols = ["scale", "method", "f_cut", "b0", "a", "budget_row_steps", "inside_all", "inside_wrist", "inside_elbow",
            "inside_shoulder"] + [c for c in df.columns if c.startswith("inside_") and c.endswith("kg")] + [
            "holdout_J", "err_deg_all", "err_mm_all", "err_mm_wrist", "err_mm_elbow",
            "err_mm_shoulder"] + (["heldout_ns_inside", "heldout_ns_err_mm", "holdout_J_mix"]
                                  if cfg.get("holdout_nonsingular") else []) + [
            "nonsingular_err_mm", "nonsingular_err_vs_paper", "nonsingular_inside"]
    if "pick" in df:
        cols.insert(cols.index("a") + 1, "pick")
        df["pick"] = df["pick"].fillna("-")
    (out / "results.md").write_text(markdown_table(df[cols]))
    print(df[cols].to_string(index=False))
    print(f"wrote {out}/results.csv, results.md, " + ("judge.json" if judge_only else "picks.json, trials.csv")
          + f" in {meta['wall_s']} s")


def _prior_methods(prior, scale) -> dict:
    """--judge-only: the methods at `scale` and their tuning record, from an earlier run's results.csv."""
    return {r.method: {"theta": np.log([r.f_cut, r.b0, r.a]), "train_J": r.train_J,
                       "train_worst_excess": r.train_worst_excess, "row_steps": r.budget_row_steps,
                       "wall_s": r.tune_wall_s,
                       **({"pick": r.pick} if isinstance(getattr(r, "pick", None), str) else {})}
            for r in prior[(prior.scale == scale) & prior.train_J.notna()].itertuples()}


def run(args, cfg: dict) -> None:
    """The study of the module docstring for parsed arguments `args` (`parser`) and config `cfg` (`config_of`)."""
    from fdc_jax.common.devices import set_cpu_devices
    set_cpu_devices()  # one XLA device per core; the paths are split over them
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import pandas as pd
    from fdc_jax.control.config import mode
    from fdc_jax.control.gains import paper
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.model.real_plant import real_plant_for
    from fdc_jax.model.robot import load_robot, with_payload
    from fdc_jax.sim.rollout import simulate
    from fdc_jax.sim.trajectories import nonsingular
    from fdc_jax.studies.results import device_label
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    nominal = load_robot()
    real = real_plant_for(nominal)[0] if cfg.get("nric") else None  # as the gradient tuner's study.nric
    paths = study_paths(cfg)
    train_b, train_j, hold = paths["train_b"], paths["train"], paths["holdout"]
    grad_b = paths["gradient_b"]  # the gradient tuner's steps draw from these (train_b, or more with gradient_paths)
    train = {f"train-{i}": jax.tree_util.tree_map(lambda x, i=i: np.asarray(x)[i], grad_b)
             for i in range(int(grad_b.t.shape[0]))}
    T = int(train_b.t.shape[1])
    ns = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], nonsingular(duration=cfg.get("nonsingular_duration", 6.0)))
    prior = pd.read_csv(out / "results.csv") if args.judge_only else None
    stages = Stages(out, {k: v for k, v in cfg.items() if k != "methods"}, resume=args.resume, enabled=prior is None)
    rows, picks, trials, tail_targets = [], {}, [], {}
    paper_g = paper()
    study_cfg = cfg  # as given (saved, and matched on --resume); each scale's `cfg` has its tail target resolved
    for scale in study_cfg["scales"]:
        limits = paper_limits().scaled(scale)
        config = mode("JD+CFS", saturation=cfg.get("saturation", "constraint_smooth"), nric=real is not None,
                      governor=cfg.get("governor", "none"), margin=cfg["margin"])
        ev = Evaluator(nominal, config, limits, real)
        # tracking normalisation: the paper's gains on the training set (shared by all methods, not charged)
        paper_th = np.log([[paper_gains()[k] for k in PARAMS]])
        m0 = ev(paper_th, train_j)
        refs = tracking_refs(m0)
        cfg = resolve_tail(study_cfg, m0)
        if cfg.get("tail_fraction"):
            tail_targets[str(scale)] = float(cfg["tail_target"])
            _log(f"scale {scale}: tail target CVaR_{cfg['tail_fraction']:g} = {cfg['tail_target']:.4f}")
        J0, worst0 = study_J(m0, refs, cfg)
        if prior is not None:  # --judge-only: the methods and their tuning record from the earlier run
            methods = _prior_methods(prior, scale)
        else:  # the paper's gains under the study's own controller (governor, saturation): the point to beat
            methods, new = _tune(scale, cfg, ev, train, train_b, train_j, refs, paper_th, J0, worst0, T, out,
                                 args.resume, stages)
            trials += new
        # the reference row: the paper's controller (JD+CFS, continuous saturation, f_cut = 300 N)
        ref_one = lambda tr, kg: simulate(nominal, paper_g, tr, mode("JD+CFS", nric=real is not None), limits,
                                          real=real if kg is None else with_payload(real, kg),
                                          decimation=tr.t.shape[0])[0]
        ref_bare, ref_loaded = jax.jit(jax.vmap(lambda tr: ref_one(tr, None))), jax.jit(jax.vmap(ref_one))

        def judge_ref(p):
            with watched():
                return jax.device_get(ref_bare(p) if split_paths(p)[1] is None else ref_loaded(*p))

        judged = {"paper (JD+CFS)": judge_ref}
        for name, mth in methods.items():
            judged[name] = (lambda th: lambda trajs: jax.tree_util.tree_map(lambda x: np.asarray(x)[0],
                                                                            ev(th[None], trajs)))(mth["theta"])
        for name, judge in judged.items():
            theta = np.asarray(methods[name]["theta"]).tolist() if name in methods else None
            saved = stages.get(f"row_s{scale}_{name}")
            if saved is not None and saved["theta"] == theta:  # --resume: judged before the kill
                rows.append(saved["row"])
                if name in methods:
                    picks.setdefault(str(scale), {})[name] = {k: float(v) for k, v in zip(PARAMS, np.exp(theta))}
                _log(f"scale {scale} {name}: judged row from {stages.dir} (resumed)")
                continue
            t_row = time.perf_counter()
            row = {"scale": scale, "method": name}
            if name in methods:
                mth = methods[name]
                row.update({k: float(v) for k, v in zip(PARAMS, np.exp(mth["theta"]))},
                           train_J=mth["train_J"], train_worst_excess=mth["train_worst_excess"],
                           budget_row_steps=mth["row_steps"], tune_wall_s=round(mth["wall_s"], 1))
                if mth.get("pick"):  # which iterate the gradient tuner returned
                    row["pick"] = mth["pick"]
                picks.setdefault(str(scale), {})[name] = {k: float(v) for k, v in zip(PARAMS, np.exp(mth["theta"]))}
            else:
                row.update(f_cut=300.0, b0=50.0, a=0.04)
            rows.append(_judge_row(row, judge, paths, ns, refs, cfg))
            stages.put(f"row_s{scale}_{name}", {"theta": theta, "row": row})
            print(json.dumps(row), flush=True)
            _log(f"scale {scale} {name}: judged in {time.perf_counter() - t_row:.0f} s")
    cfg = study_cfg
    meta = {"config": cfg, "plant": "real (NRIC)" if real is not None else "nominal", "device": device_label(),
            "wall_s": round(time.perf_counter() - t_start, 1),
            "samples_per_path": T, "n_holdout": {k: int(split_paths(v)[0].t.shape[0]) for k, v in hold.items()},
            "n_holdout_nonsingular": int(cfg.get("holdout_nonsingular", 0)),
            **({"tail_target": tail_targets} if tail_targets else {})}
    _write(out, rows, picks, trials, meta, cfg, prior is not None)
