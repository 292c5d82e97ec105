"""The gain study of one arm in one call: paths -> sweep -> gradient refinement -> held-out check.

    run_study(robot, limits, out_dir, settings) -> StudyResult

Stages, each a function of what the one before it made, each recorded in out_dir/stages/ the
moment it ends (`fdc_jax.studies.stages`), so that `resume=True` after a kill skips what is done
(the sweep is recorded batch by batch: a kill loses at most the batch being judged):

1. paths (`study_paths`): n_train crossings and a figure-eight for training, n_holdout crossings
   and a figure-eight held out, from their own seed streams (`fdc_jax.studies.arm_paths`);
2. sweep (`sweep_stage`): the derived gains (`fdc_jax.studies.recommended.recommendation`) and
   n_sweep scrambled Sobol points of log(f_cut, b0, a) (and log k_scale) in a box of +-span
   around them, judged on the training paths under the recommended controller (JD+CFS,
   continuous saturation, the acceleration governor at margin x the limits); J of
   `fdc_jax.studies.judge.objective`; the pick is the feasible set of least J (`judge.feasible`),
   else the set of least worst excess;
3. refine (`refine_stage`): `refine_epochs` epochs of the optax tuner (`fdc_jax.studies.tune_run`)
   from the pick, then sweep_batch fractions t in (0, 2] of its step judged as the sweep judges
   (t = 1: the tuner's iterate); the best feasible one is kept only if it lowers J;
4. holdout (`holdout_stage`): the derived and the chosen gains on the held-out paths, driving the
   arm's real plant (`fdc_jax.model.real_plant.real_plant_for`) through NRIC (eq. 6), with a
   payload per path uniform in [payload_lo_kg, payload_hi_kg];
5. outputs: gains.json (`fdc-jax simulate --gains` reads it), study.json, report.md and its figures
   (`fdc_jax.studies.report`), and front.json: the sweep's (and the refinement's kept) rows measured
   as a front (`fdc_jax.studies.study_front`).

What is the paper's: the FDC controller (eqs. 10-12, 16-18, 22), JD+CFS, NRIC (eq. 6) and the
limits of eq. (3). What is ours: the acceleration governor, the gains derived from the arm and
its limits, the sweep, the objective J and the refinement.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from fdc_jax.studies.judge import PARAMS, Judge, feasible, objective, tracking_refs
from fdc_jax.studies.stages import Stages
from fdc_jax.studies.study_settings import StudySettings, validate

FIG7_DURATION, FIG7_AMPLITUDE, FIG7_TILT = 6.0, (0.04, 0.075, 0.02), (8.0, 5.0)  # [s], [m], [deg]: `nonsingular`'s
METRIC_KEYS = ("pos_err_rms_mm", "rot_err_rms_deg", "qd_ratio_max", "qdd_ratio_max", "diverged")
PAPERS = ("FDC step: eqs. (10)-(12), (16)-(18), (22) (JD+CFS)", "NRIC: eq. (6)", "joint limits: eq. (3)")
OURS = ("acceleration governor (fdc_jax.control.governor), margin x the limits",
        "gains derived from the arm and its limits (fdc_jax.studies.recommended)",
        "the sweep, the objective J and its feasibility rule (fdc_jax.studies.judge)",
        "gradient refinement (fdc_jax.studies.tune_run)", "the derived real plant of a non-Indy7 arm")


class StudyPaths(NamedTuple):
    train: object  # Trajectory, leaves (n_train + 1, T, ...)
    train_names: list
    holdout: object  # Trajectory, leaves (n_holdout + 1, T, ...)
    holdout_names: list
    payloads: np.ndarray  # (n_holdout + 1,) [kg]


class StudyResult(NamedTuple):
    out_dir: Path
    summary: dict  # what study.json holds
    wall_s: dict  # stage -> seconds of this call (resumed stages: 0)


def _log(msg: str) -> None:
    import sys
    print(f"[study {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _metrics_json(m, keys=METRIC_KEYS) -> dict:
    return {k: np.asarray(getattr(m, k)).tolist() for k in keys}


class _M(NamedTuple):  # metrics read back from a stage file: arrays of the saved keys
    pos_err_rms_mm: np.ndarray
    rot_err_rms_deg: np.ndarray
    qd_ratio_max: np.ndarray
    qdd_ratio_max: np.ndarray
    diverged: np.ndarray


def _metrics_of(d: dict) -> _M:
    return _M(*(np.asarray([[np.nan if v is None else v for v in row] for row in d[k]], float) if k != "diverged"
                else np.asarray(d[k], bool) for k in METRIC_KEYS))


@dataclasses.dataclass(frozen=True)
class _PathSpec:
    """What a study's paths are drawn from, besides the arm, its limits and the duration (the key of
    `path_cache`)."""

    n_train: int
    n_holdout: int
    seed: int


def study_paths(robot, limits, s: StudySettings) -> StudyPaths:
    """The training and held-out sets (`arm_paths.study_path_set`), each with a figure-eight about
    home (`nonsingular`, the same duration; amplitude and tilt x min(1, duration / 6 s), so that
    its speeds stay those of Fig. 7) so that accuracy away from singularities counts too. Read from
    the path cache where the same sets were built before (`fdc_jax.studies.path_cache`), bit for bit."""
    import jax
    import jax.numpy as jnp
    from fdc_jax.control.config import DT
    from fdc_jax.control.targets import Trajectory
    from fdc_jax.studies.arm_paths import payloads
    from fdc_jax.studies.path_cache import cached_trajectories

    def build() -> dict:  # every path by "train/I/NAME" or "holdout/I/NAME", as NumPy arrays
        p = _build_paths(robot, limits, s)
        return {f"{part}/{i}/{name}": jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), trajs)
                for part, trajs, names in (("train", p[0], p[1]), ("holdout", p[2], p[3]))
                for i, name in enumerate(names)}
    flat, _ = cached_trajectories(_PathSpec(s.n_train, s.n_holdout, s.seed), DT, s.duration, robot, limits, build)
    sets = []
    for part in ("train", "holdout"):
        names = [k for k in flat if k.startswith(part + "/")]
        sets += [Trajectory(*(jnp.asarray(np.stack(x)) for x in zip(*(flat[k] for k in names)))),
                 [k.split("/", 2)[2] for k in names]]
    return StudyPaths(*sets, payloads((s.payload_lo_kg, s.payload_hi_kg), s.n_holdout + 1, s.seed))


def _build_paths(robot, limits, s: StudySettings):
    """(train, train names, holdout, holdout names) of `study_paths`, built."""
    import jax
    import jax.numpy as jnp
    from fdc_jax.sim.trajectories import nonsingular
    from fdc_jax.studies.arm_paths import HOLDOUT_STREAM, TRAIN_STREAM, singular_kinds, study_path_set
    k = min(1.0, s.duration / FIG7_DURATION)  # the figure-eight of Fig. 7 at its own speed, shrunk to fit
    fig = nonsingular(robot, duration=s.duration, amplitude=tuple(k * np.asarray(FIG7_AMPLITUDE)),
                      tilt=tuple(k * np.asarray(FIG7_TILT)))
    eight = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], fig)
    cat = lambda a, b: jax.tree_util.tree_map(lambda x, y: jnp.concatenate([x, y.astype(x.dtype)]), a, b)
    kinds = singular_kinds(robot, s.seed)  # one search for both sets
    tr, tr_names = study_path_set(robot, limits, s.n_train, s.seed, TRAIN_STREAM, s.duration, kinds=kinds)
    ho, ho_names = study_path_set(robot, limits, s.n_holdout, s.seed, HOLDOUT_STREAM, s.duration, kinds=kinds)
    return cat(tr, eight), tr_names + ["figure-eight"], cat(ho, eight), ho_names + ["figure-eight"]


def save_paths(paths: StudyPaths, out: Path) -> None:
    """Every path as out/paths/{train,holdout}/NAME.npz (`save_npz`, written atomically)."""
    import jax
    from fdc_jax.common.files import atomic_write_bytes
    from fdc_jax.sim.trajectories import save_npz
    for part, trajs, names in (("train", paths.train, paths.train_names),
                               ("holdout", paths.holdout, paths.holdout_names)):
        (out / "paths" / part).mkdir(parents=True, exist_ok=True)
        for i, name in enumerate(names):
            one = jax.tree_util.tree_map(lambda x: np.asarray(x)[i], trajs)
            atomic_write_bytes(out / "paths" / part / f"{name}.npz", lambda fh, one=one: save_npz(one, fh))


def design(center: np.ndarray, s: StudySettings) -> np.ndarray:
    """(1 + n_sweep, d) log-parameters: the derived gains, then Sobol points of the box
    center +- log(span) (and log k_scale in +- log(k_span) where k_span > 1)."""
    from fdc_jax.studies.samplers import sobol_points
    half = np.r_[np.full(len(PARAMS), np.log(s.span)), [np.log(s.k_span)] if s.k_span > 1 else []]
    c = np.r_[center, [0.0] if s.k_span > 1 else []]
    u = sobol_points(s.n_sweep, len(c), s.seed)
    return np.vstack([c[None], c - half + 2 * half * u])


def sweep_stage(judge: Judge, trajs, thetas: np.ndarray, s: StudySettings, stages: Stages, progress=True) -> dict:
    """Every design row on the training paths, `sweep_batch` rows per judged (and recorded) batch;
    returns the rows' metrics (N, paths) as lists, J (refs: the derived gains' errors, row 0),
    worst excess and feasibility."""
    from tqdm import tqdm
    b = s.sweep_batch
    parts = []
    with tqdm(total=len(thetas), desc="sweep", unit="set", disable=not progress, file=None) as bar:
        for i in range(0, len(thetas), b):
            saved = stages.get(f"sweep_{i // b:05d}")
            if saved is None:
                rows = thetas[i:i + b]
                pad = np.vstack([rows, np.repeat(rows[-1:], b - len(rows), axis=0)])  # one compiled shape
                m = judge(pad, trajs)
                saved = {k: v[:len(rows)] for k, v in _metrics_json(m).items()}
                stages.put(f"sweep_{i // b:05d}", saved)
            parts.append(saved)
            bar.update(min(b, len(thetas) - i))
    m = _M(*(np.concatenate([_metrics_of(p)[j] for p in parts]) for j in range(len(METRIC_KEYS))))
    refs = tracking_refs(_M(*(x[:1] for x in m)))
    J, worst = objective(m, refs, s.mu)
    return {"theta": thetas.tolist(), "J": J.tolist(), "worst_excess": worst.tolist(),
            "feasible": feasible(m).tolist(), "refs": list(refs), "metrics": _metrics_json(m)}


def pick(sweep: dict) -> int:
    """The row of least J among the feasible ones, else of least worst excess (then J)."""
    J, feas, worst = np.asarray(sweep["J"], float), np.asarray(sweep["feasible"]), np.asarray(sweep["worst_excess"])
    J = np.where(np.isfinite(J), J, np.inf)
    if feas.any():
        return int(np.argmin(np.where(feas, J, np.inf)))
    return int(np.lexsort((J, worst))[0])


def refine_stage(robot, limits, rec, judge: Judge, paths: StudyPaths, start: np.ndarray, start_J: float,
                 refs, s: StudySettings, out: Path, resume: bool, real_model=None, progress: bool = True) -> dict:
    """`refine_epochs` epochs of `run_tune` from log-parameters `start`; then `sweep_batch`
    fractions of its step, judged on every training path by `judge` (the sweep's controller,
    measure and compiled shape); the feasible one of least J is accepted where J < start_J."""
    import jax
    from fdc_jax.studies.tune_run import run_tune
    n = int(paths.train.t.shape[0])
    first = out / "paths" / "train" / f"{paths.train_names[0]}.npz"
    names = list(PARAMS) + (["k_scale"] if len(start) > len(PARAMS) else [])
    g = rec.gains
    vec = lambda x: np.asarray(x, float).tolist()
    cfg = {"study": {"name": "refine", "seed": s.seed, "mode": "JD+CFS", "saturation": rec.config.saturation,
                     "governor": rec.config.governor, "margin": s.margin, "duration": s.duration,
                     "nric": s.train_plant == "real", "nominal_model": robot.path, "site": robot.site,
                     **({"real_model": str(real_model)} if real_model else {})},
           "limits": {"qd_max_deg": vec(np.rad2deg(limits.qd_max)), "qdd_max_deg": vec(np.rad2deg(limits.qdd_max))},
           "base": {"K": vec(g.K), "D": vec(g.D), "Ka": vec(g.Ka), "Kp": vec(g.Kp), "Ki": vec(g.Ki),
                    **{k: float(np.exp(v)) for k, v in zip(PARAMS, start)}},
           "tune": {"params": names, "epochs": s.refine_epochs, "batch_size": min(s.grad_batch, n),
                    "chunk": s.chunk, "learning_rate": s.learning_rate, "constraint": "augmented_lagrangian",
                    "aggregate": "per_path", "penalty": s.mu, "pos_ref_mm": refs[0], "rot_ref_deg": refs[1],
                    "data_seed": s.seed},
           "train": {"files": [str(first)]}, "holdout": {"files": [str(first)]}}  # replaced by the given paths
    if len(start) > len(PARAMS):  # the tuner's k_scale starts at 1: scale the base K, D to the pick
        ks = float(np.exp(start[3]))
        cfg["base"].update(K=vec(np.asarray(g.K) * ks), D=vec(np.asarray(g.D) * ks))
    one = lambda i: jax.tree_util.tree_map(lambda x: np.asarray(x)[i], paths.train)
    train = {name: one(i) for i, name in enumerate(paths.train_names)}
    run_dir = out / "refine"
    resume = resume and (run_dir / "checkpoint.npz").is_file()
    if not resume:
        shutil.rmtree(run_dir, ignore_errors=True)
    run_tune(cfg, run_dir, progress=progress, train=train, holdout={"first": one(0)}, resume=resume)
    tuned = json.loads((run_dir / "summary.json").read_text())["tuned"]
    theta = np.log([tuned[k] for k in PARAMS] + ([tuned["k_scale"] * np.exp(start[3])] if len(names) > 3 else []))
    # the sweep's compiled shape, filled with fractions t of the tuner's step (t = 1: its iterate)
    t = np.linspace(2.0 / s.sweep_batch, 2.0, s.sweep_batch)
    t[np.argmin(np.abs(t - 1.0))] = 1.0
    rows = start[None] + t[:, None] * (theta - start)[None]
    m = judge(rows, paths.train)
    J_all, _ = objective(m, refs, s.mu)
    ok_all = feasible(m)
    k = int(np.argmin(np.where(ok_all, J_all, np.inf))) if ok_all.any() else int(np.argmin(np.abs(t - 1.0)))
    m1 = _M(*(np.asarray(getattr(m, key))[k:k + 1] for key in METRIC_KEYS))
    J, ok = float(J_all[k]), bool(ok_all[k])
    return {"theta": rows[k].tolist(), "J": J, "feasible": ok, "accepted": bool(ok and J < start_J),
            "step_fraction": float(t[k]), "tuner_theta": theta.tolist(),
            "epochs": s.refine_epochs, "metrics": _metrics_json(m1)}


def holdout_stage(judge_real: Judge, paths: StudyPaths, thetas: dict) -> dict:
    """name -> held-out metrics (paths,) of each gain set, on the real plant through NRIC with the
    held-out payloads (one judged call for all gain sets)."""
    import jax.numpy as jnp
    names = list(thetas)
    m = judge_real(np.asarray([thetas[k] for k in names]), (paths.holdout, jnp.asarray(paths.payloads)))
    keys = METRIC_KEYS + ("governed_time_s",)
    return {n: {k: np.asarray(getattr(m, k))[i].tolist() for k in keys} for i, n in enumerate(names)}


def run_study(robot, limits, out_dir, settings: StudySettings | None = None, *, resume: bool = False,
              real_model=None, progress: bool = True, until: str | None = None) -> StudyResult:
    """The study of the module docstring on `robot` (a `Robot`) within `limits` (`Limits`) x
    settings.limit_scale, into out_dir. `until` ("paths", "sweep", "refine", "holdout") stops
    after that stage (what a kill between stages leaves; `resume=True` continues)."""
    from fdc_jax.common.files import ensure_writable_dir
    from fdc_jax.model.real_plant import real_plant_for
    from fdc_jax.studies.designs import trajectory_digest
    from fdc_jax.studies.recommended import recommendation
    s = validate(settings if settings is not None else StudySettings())
    out = ensure_writable_dir(out_dir, "study output directory", need_bytes=1 << 22)
    lim = limits.scaled(s.limit_scale)  # eq. (3) x limit_scale; joint ranges and torque limits as given
    key = {"settings": s.as_dict(), "model": robot.path, "site": robot.site, "real_model": str(real_model),
           "qd_max": np.asarray(lim.qd_max).tolist(), "qdd_max": np.asarray(lim.qdd_max).tolist()}
    stages = Stages(out, key, resume=resume)
    wall, t0 = {}, time.perf_counter()
    real, real_info = real_plant_for(robot, real_model)
    rec = recommendation({"qd_max_deg": np.rad2deg(np.asarray(lim.qd_max)).tolist(),
                          "qdd_max_deg": np.rad2deg(np.asarray(lim.qdd_max)).tolist()}, robot=robot, real=real)
    config = dataclasses.replace(rec.config, margin=s.margin)
    train_real = real if s.train_plant == "real" else None
    train_config = config if train_real is None else _with_nric(config)
    judge = Judge(robot, train_config, lim, train_real, base=rec.gains)

    paths = study_paths(robot, lim, s)
    digest = {"train": trajectory_digest(paths.train), "holdout": trajectory_digest(paths.holdout)}
    saved = stages.get("paths")
    if saved is not None and saved != digest:
        raise ValueError(f"{stages.dir}: the paths differ from the run being resumed: run without --resume")
    save_paths(paths, out)  # deterministic in the seed: written again on resume
    stages.put("paths", digest)
    wall["paths"] = time.perf_counter() - t0
    _log(f"paths: {len(paths.train_names)} training, {len(paths.holdout_names)} held-out, "
         f"{int(paths.train.t.shape[1])} samples each")
    if until == "paths":
        return StudyResult(out, {}, wall)

    t = time.perf_counter()
    center = np.log([float(getattr(rec.gains, k)) for k in PARAMS])
    sweep = stages.get("sweep")
    if sweep is None:
        sweep = sweep_stage(judge, paths.train, design(center, s), s, stages, progress)
        stages.put("sweep", sweep)
    best = pick(sweep)
    wall["sweep"] = time.perf_counter() - t
    _log(f"sweep: {len(sweep['J'])} gain sets, {int(np.sum(sweep['feasible']))} feasible, pick row {best} "
         f"(J {sweep['J'][best]})")
    if until == "sweep":
        return StudyResult(out, {}, wall)

    t = time.perf_counter()
    refine = stages.get("refine")
    if refine is None and s.refine_epochs > 0:
        refine = refine_stage(robot, lim, rec, judge, paths, np.asarray(sweep["theta"][best]), sweep["J"][best],
                              sweep["refs"], s, out, resume, real_model, progress)
        stages.put("refine", refine)
    wall["refine"] = time.perf_counter() - t
    if refine is not None:
        _log(f"refine: J {refine['J']}, feasible {refine['feasible']}, accepted {refine['accepted']}")
    if until == "refine":
        return StudyResult(out, {}, wall)

    chosen = np.asarray(refine["theta"] if refine and refine["accepted"] else sweep["theta"][best])
    source = "refined" if refine and refine["accepted"] else ("derived" if best == 0 else "sweep")
    t = time.perf_counter()
    hold = stages.get("holdout")
    if hold is None:
        judge_real = Judge(robot, _with_nric(config), lim, real, base=rec.gains)
        hold = holdout_stage(judge_real, paths, {"derived": sweep["theta"][0], "chosen": chosen.tolist()})
        stages.put("holdout", hold)
    wall["holdout"] = time.perf_counter() - t
    if until == "holdout":
        return StudyResult(out, {}, wall)

    from fdc_jax.studies.report import write_outputs
    t = time.perf_counter()
    summary = write_outputs(out, robot=robot, limits=lim, settings=s, rec=rec, config=config, real_info=real_info,
                            paths=paths, sweep=sweep, best=best, refine=refine, chosen=chosen, source=source,
                            hold=hold, papers=PAPERS, ours=OURS)
    wall["report"] = time.perf_counter() - t
    wall["total"] = time.perf_counter() - t0
    from fdc_jax.common.files import write_json
    write_json(out / "timings.json", {k: round(v, 2) for k, v in wall.items()})
    return StudyResult(out, summary, wall)


def _with_nric(config):
    """The controller `config` driving the real plant through NRIC (eq. 6)."""
    return dataclasses.replace(config, nric=True)
