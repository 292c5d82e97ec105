"""The gradient tuner of a tuner comparison (studies/compare_tuners.py): `run_tune` on the sweep's
budget in rollout steps (`fdc_jax.studies.budget`), and its pick among its iterates."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np

from fdc_jax.studies.budget import gradient_budget, step_cost
from fdc_jax.studies.judge import PARAMS, study_J


def epoch_iterates(run_dir: Path, k: int) -> tuple[np.ndarray, list[int]]:
    """Log-parameters of a gradient run (`run_tune` output) at the end of k of its epochs, evenly
    spaced back from the last (its final iterate), and the epochs they end.

    Read from run_dir/history.csv, whose rows hold the iterate each step evaluated (so epoch e ends
    at the first row of epoch e + 1), and run_dir/summary.json ("tuned": the final iterate).
    """
    import pandas as pd
    hist = pd.read_csv(run_dir / "history.csv")
    tuned = json.loads((run_dir / "summary.json").read_text())["tuned"]
    firsts = hist.groupby("epoch", sort=True).head(1)
    ends = [np.log(firsts.iloc[e + 1][list(PARAMS)].to_numpy(float)) for e in range(len(firsts) - 1)]
    ends.append(np.log([tuned[p] for p in PARAMS]))
    n = len(ends)
    k = min(k, n)
    idx = sorted({n - 1 - i * n // k for i in range(k)})
    return np.array([ends[i] for i in idx]), idx


def select_iterate(ev, trajs, refs, cfg, run_dir: Path, start: tuple) -> dict:
    """The gradient tuner's pick: its final iterate, or (`select_iterates` k > 0) the best by J of
    its start (theta, J, worst excess: already judged, free) and k epoch ends (`epoch_iterates`),
    judged on `trajs`. Returns theta, train_J, train_worst_excess, the pick's name, the judging's
    rollout steps and every candidate's J (`candidates_J`, name -> J)."""
    k, s0 = int(cfg.get("select_iterates", 0)), ev.row_steps
    if k:
        cand, epochs = epoch_iterates(run_dir, k)
    else:
        cand = np.log([[json.loads((run_dir / "summary.json").read_text())["tuned"][p] for p in PARAMS]])
        epochs = [None]
    J, worst = study_J(ev(cand, trajs), refs, cfg)
    names = ["last" if e is None or e == epochs[-1] else f"epoch {e + 1}" for e in epochs]
    if k:
        cand, J, worst = np.vstack([start[0][None], cand]), np.r_[start[1], J], np.r_[start[2], worst]
        names = ["start"] + names
    best = int(np.argmin(J))
    return {"theta": cand[best], "train_J": float(J[best]), "train_worst_excess": float(worst[best]),
            "pick": names[best], "select_row_steps": ev.row_steps - s0 if k else 0,
            "candidates_J": {n: float(j) for n, j in zip(names, J)}}


def run_gradient(train_trajs, scale, cfg, out, refs, T, theta0=None, fraction=1.0, tag="gradient", resume=False,
                 budget_paths=None):
    """The gradient tuner on `fraction` of the budget, from the paper's gains or from log-parameters
    theta0: its cost and run folder ("run_dir"; the pick is `select_iterate`'s). The budget is the
    sweep's on `budget_paths` paths (default: all of train_trajs; with gradient_paths, the shared set).

    resume: continue from the checkpoint a killed study left in out/TAG_sSCALE (`run_tune`'s resume,
    which refuses a checkpoint of another config); otherwise that folder starts afresh."""
    from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG
    from fdc_jax.studies.tune_run import run_tune
    # the budget is the sweep's, on the shared training set; the tuner may draw its steps from more paths
    n_train = len(train_trajs)
    n_shared = n_train if budget_paths is None else int(budget_paths)
    m, k = cfg["grad_batch"], int(cfg.get("line_search", 0))
    held = k and cfg.get("line_search_paths", "batch") == "next"
    common = cfg.get("descent", "joint") == "common"
    cost = step_cost(k, held, common)  # `fdc_jax.studies.budget`
    budget = int(fraction * cfg["n_trials"] * n_shared * T) - int(cfg.get("select_iterates", 0)) * n_shared * T
    if budget < cost * m * T:
        raise ValueError(f"select_iterates = {cfg.get('select_iterates', 0)} leaves the gradient tuner no step of its budget")
    gb = gradient_budget(budget, n_train, m, T, cost)
    epochs, per_epoch = gb.epochs, gb.steps_per_epoch
    tune_cfg = {
        "study": {"name": f"compare_s{scale}", "seed": cfg["seed"], "mode": "JD+CFS",
                  "saturation": cfg.get("saturation", "constraint_smooth"), "governor": cfg.get("governor", "none"),
                  "duration": cfg["duration"], "nric": bool(cfg.get("nric", False))},
        "limits": {"qd_max_deg": [scale * x for x in PAPER_QD_MAX_DEG],
                   "qdd_max_deg": [scale * x for x in PAPER_QDD_MAX_DEG]},
        "tune": {"params": list(PARAMS), "epochs": int(epochs), "batch_size": m, "chunk": cfg.get("chunk", 200),
                 "learning_rate": cfg.get("warm_start_learning_rate", cfg["learning_rate"]) if theta0 is not None
                 else cfg["learning_rate"], "constraint": cfg.get("constraint", "augmented_lagrangian"),
                 "aggregate": "per_path", "penalty": cfg["mu"], "margin": cfg.get("train_margin", 0.0),
                 "pos_ref_mm": refs[0], "rot_ref_deg": refs[1], "rho_max": 1e4,
                 "tracking": cfg.get("tracking", "ratio"),
                 "schedule": cfg.get("warm_start_schedule" if theta0 is not None else "schedule",
                                     cfg.get("schedule", "constant")),
                 "gradient_saturation": cfg.get("gradient_saturation", "smooth"), "line_search": k,
                 **({"line_search_paths": "next"} if held else {}),
                 **({"line_search_keep_inside": True} if cfg.get("line_search_keep_inside") else {}),
                 **({"data_seed": int(cfg["tuner_seed"])} if "tuner_seed" in cfg else {}),
                 **({"clip_norm": float(cfg["clip_norm"])} if cfg.get("clip_norm") is not None else {}),
                 **({"tail_fraction": float(cfg["tail_fraction"]), "tail_target": float(cfg.get("tail_target", 1.0))}
                    if cfg.get("tail_fraction", 0.0) > 0 else {}),
                 **({"descent": "common"} if common else {})},
        "train": {"builtin": ["wrist"], **({"payload_kg": list(cfg["payload_kg"])} if "payload_kg" in cfg else {})},
        "holdout": {"builtin": ["wrist"]},
    }
    if theta0 is not None:
        tune_cfg["base"] = {k: float(np.exp(v)) for k, v in zip(PARAMS, theta0)}
    t0 = time.perf_counter()
    run_dir = out / f"{tag}_s{scale}"
    resume = resume and (run_dir / "checkpoint.npz").is_file()
    if not resume:
        shutil.rmtree(run_dir, ignore_errors=True)  # a re-run of the study starts afresh
    path = run_tune(tune_cfg, run_dir, progress=False, train=train_trajs,
                    holdout={"wrist": next(iter(train_trajs.values()))}, resume=resume)
    return {"steps": gb.steps, "epochs": gb.epochs, "wall_s": time.perf_counter() - t0, "row_steps": gb.row_steps,
            "run_dir": path.parent}
