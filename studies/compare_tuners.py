"""Gradient tuning against a Sobol sweep, Optuna TPE and Optuna CMA-ES at equal rollout-step budget.

    python studies/compare_tuners.py [--config studies/configs/compare_tuners_small.toml] [--out DIR]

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
import contextlib
import faulthandler
import json
import shutil
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

PARAMS = ("f_cut", "b0", "a")
METHODS = ("sobol", "optuna_tpe", "optuna_cmaes", "gradient", "sobol+gradient")  # "methods" picks some
# keys only the gradient tuner reads: runs that differ in them share the samplers' rows (and `methods`
# and `tuner_seed` pick what runs and which draws, not the study)
GRADIENT_ONLY_KEYS = {"methods", "grad_batch", "gradient_paths", "line_search", "line_search_paths",
                      "line_search_keep_inside", "constraint", "descent",
                      "select_iterates",
                      "learning_rate", "schedule", "chunk", "gradient_saturation", "clip_norm", "warm_start_fraction",
                      "warm_start_schedule", "warm_start_learning_rate", "tuner_seed"}
LOG_BOX = {"f_cut": (30.0, 30000.0), "b0": (1.0, 300.0), "a": (0.005, 0.3)}  # [N], [N m s/rad], [m^3]


def load_config(path: Path) -> dict:
    cfg = tomllib.loads(Path(path).read_text())
    need = {"duration", "n_train", "holdout_per_kind", "n_trials", "batch", "scales", "margin", "mu",
            "grad_batch", "learning_rate", "seed"}
    missing = need - set(cfg)
    if missing:
        raise ValueError(f"compare config {path}: missing keys {sorted(missing)}")
    unknown = set(cfg.get("methods", ())) - set(METHODS)
    if unknown:
        raise ValueError(f"compare config {path}: unknown methods {sorted(unknown)}, expected some of {list(METHODS)}")
    kg = cfg.get("payload_kg")
    if kg is not None and not (isinstance(kg, list) and len(kg) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in kg) and 0 <= kg[0] <= kg[1]):
        raise ValueError(f"compare config {path}: payload_kg must be [lo, hi] with 0 <= lo <= hi, got {kg!r}")
    if kg is not None and not cfg.get("nric"):
        raise ValueError(f"compare config {path}: payload_kg needs nric = true (the payload is the real plant's)")
    if cfg.get("constraint", "augmented_lagrangian") not in ("augmented_lagrangian", "penalty"):
        raise ValueError(f"compare config {path}: constraint must be \"augmented_lagrangian\" or \"penalty\", "
                         f"got {cfg['constraint']!r}")
    k = cfg.get("select_iterates", 0)
    if not isinstance(k, int) or isinstance(k, bool) or k < 0:
        raise ValueError(f"compare config {path}: select_iterates must be a whole number >= 0, got {k!r}")
    gp, n_shared = cfg.get("gradient_paths"), cfg["n_train"] + cfg.get("nonsingular_train", 0)
    if gp is not None and not (isinstance(gp, int) and not isinstance(gp, bool) and gp >= n_shared):
        raise ValueError(f"compare config {path}: gradient_paths must be a whole number >= the {n_shared} training "
                         f"paths, got {gp!r}")
    ts = cfg.get("tuner_seed", 0)
    if not (isinstance(ts, int) and not isinstance(ts, bool) and ts >= 0):
        raise ValueError(f"compare config {path}: tuner_seed must be a whole number >= 0, got {ts!r}")
    from fdc_jax.studies.config import LINE_SEARCH_PATHS
    lsp = cfg.get("line_search_paths", "batch")
    if lsp not in LINE_SEARCH_PATHS or (lsp == "next" and not cfg.get("line_search")):
        raise ValueError(f"compare config {path}: line_search_paths must be \"batch\" or \"next\" (with "
                         f"line_search >= 1), got {lsp!r}")
    ki = cfg.get("line_search_keep_inside", False)
    if not isinstance(ki, bool) or (ki and not cfg.get("line_search")):
        raise ValueError(f"compare config {path}: line_search_keep_inside must be true or false (true with "
                         f"line_search >= 1), got {ki!r}")
    cn = cfg.get("clip_norm")
    if cn is not None and not (isinstance(cn, (int, float)) and not isinstance(cn, bool) and cn > 0):
        raise ValueError(f"compare config {path}: clip_norm must be a number > 0, got {cn!r}")
    tm = cfg.get("train_margin", 0.0)
    if not (isinstance(tm, (int, float)) and not isinstance(tm, bool) and 0 <= tm < 1):
        raise ValueError(f"compare config {path}: train_margin must be a number in [0, 1), got {tm!r}")
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
    tf, tt = cfg.get("tail_fraction", 0.0), cfg.get("tail_target", 1.0)
    if not (number(tf) and 0 <= tf <= 1):
        raise ValueError(f"compare config {path}: tail_fraction must be a number in [0, 1], got {tf!r}")
    if tt == "reference" and not tf:
        raise ValueError(f'compare config {path}: tail_target = "reference" needs tail_fraction > 0')
    if tt != "reference" and not (number(tt) and tt > 0):
        raise ValueError(f'compare config {path}: tail_target must be a number > 0 or "reference", got {tt!r}')
    from fdc_jax.studies.config import DESCENTS
    de = cfg.get("descent", "joint")
    if de not in DESCENTS or (de == "common" and not tf):
        raise ValueError(f'compare config {path}: descent must be "joint" or "common" (with tail_fraction > 0), '
                         f'got {de!r}')
    return cfg


def _stack(batch, idx):
    import jax
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[idx], batch)


def split_paths(p):
    """(trajectories, payloads [kg] or None) of a path set: a bare trajectory batch, or a
    (trajectories, payloads) pair. A Trajectory is itself a NamedTuple, so it is told by its .t."""
    return (p, None) if hasattr(p, "t") else p


HOLDOUT_KINDS = ("wrist", "elbow", "shoulder")  # held-out crossings, kind k drawn from seed + 101 + k


def study_paths(cfg: dict, kinds=HOLDOUT_KINDS, nonsingular_holdout: bool = True) -> dict:
    """The study's paths, each set with its payloads where the config has `payload_kg`.

    "train_b": the training trajectories, stacked (n_train random crossings from seed + 11, then
    `nonsingular_train` figure-eights from seed + 13); "train": those with the gradient tuner's
    payload draw (study.seed); "holdout": kind -> `holdout_per_kind` crossings of that kind (only
    `kinds`, each from its own seed, so a subset draws the same paths); "holdout_nonsingular": the
    `holdout_nonsingular` figure-eights (seed + 201), or None; "gradient_b": the gradient tuner's
    paths, train_b followed, with `gradient_paths` N, by N - len(train_b) more in the training mix
    (crossings from seed + 17, figure-eights from seed + 19)."""
    import jax
    import jax.numpy as jnp
    from fdc_jax.sim.trajectories import random_nonsingular, random_singular
    from fdc_jax.studies.designs import path_payloads
    dur, seed = cfg["duration"], cfg["seed"]
    kg_range = tuple(cfg["payload_kg"]) if "payload_kg" in cfg else None

    def loaded(batch, kg_seed):  # the paths with a payload each (the gradient tuner's draw), or bare
        b = jax.tree_util.tree_map(jnp.asarray, batch)
        kg = path_payloads(kg_range, int(b.t.shape[0]), kg_seed)
        return b if kg is None else (b, jnp.asarray(kg))

    train_b = random_singular(seed + 11, cfg["n_train"], duration=dur)
    if cfg.get("nonsingular_train"):  # figure-eights away from singularities, so accuracy there counts too
        ns_b = random_nonsingular(seed + 13, cfg["nonsingular_train"], duration=dur)
        train_b = jax.tree_util.tree_map(lambda a, b: np.concatenate([np.asarray(a), np.asarray(b)]), train_b, ns_b)
    hold = {kind: loaded(random_singular(seed + 101 + k, cfg["holdout_per_kind"], duration=dur, kinds=(kind,)),
                         seed + 101 + k)
            for k, kind in enumerate(HOLDOUT_KINDS) if kind in kinds}
    hold_ns = None
    if nonsingular_holdout and cfg.get("holdout_nonsingular"):  # held-out figure-eights, as training mixes them in
        hold_ns = loaded(random_nonsingular(seed + 201, cfg["holdout_nonsingular"], duration=dur), seed + 201)
    grad_b = train_b
    extra = int(cfg.get("gradient_paths") or 0) - int(train_b.t.shape[0])
    if extra > 0:  # more paths of the same families and mix, for the gradient tuner's steps only
        n_ns = int(cfg.get("nonsingular_train", 0))
        more_ns = round(extra * n_ns / (cfg["n_train"] + n_ns))
        more = [random_singular(seed + 17, extra - more_ns, duration=dur)] if extra > more_ns else []
        more += [random_nonsingular(seed + 19, more_ns, duration=dur)] if more_ns else []
        grad_b = jax.tree_util.tree_map(lambda *x: np.concatenate([np.asarray(a) for a in x]), train_b, *more)
    return {"train_b": train_b, "train": loaded(train_b, seed), "holdout": hold, "holdout_nonsingular": hold_ns,
            "gradient_b": grad_b}


class Stages:
    """What a study has finished, one file per stage in DIR/stages/: each method's pick with its
    trials, and each judged row. Written the moment a stage ends (atomically), so that `--resume`
    after a kill or a hang skips every finished stage instead of tuning and judging it again.

    Every file records the key of the config it came from (the config without `methods`, which only
    picks what runs); reading a stage of another config is an error. A run without `--resume` starts
    with no stages (the folder is emptied)."""

    def __init__(self, out: Path, cfg: dict, resume: bool, enabled: bool = True):
        import hashlib
        self.dir, self.enabled = out / "stages", enabled
        text = json.dumps({k: v for k, v in cfg.items() if k != "methods"}, sort_keys=True, default=str)
        self.key = hashlib.sha256(text.encode()).hexdigest()[:16]
        if enabled and not resume:
            shutil.rmtree(self.dir, ignore_errors=True)

    def _path(self, name: str) -> Path:
        return self.dir / ("".join(c if c.isalnum() or c in "._-+" else "_" for c in name) + ".json")

    def get(self, name: str):
        """The saved content of stage `name`, or None where it has not finished."""
        path = self._path(name)
        if not (self.enabled and path.is_file()):
            return None
        saved = json.loads(path.read_text())
        if saved.get("config_key") != self.key:
            raise ValueError(f"{path} was written by another config (key {saved.get('config_key')}, this one "
                             f"{self.key}): run without --resume, or use a new --out")
        return saved["content"]

    def put(self, name: str, content) -> None:
        if self.enabled:
            from fdc_jax.common.files import write_json
            self.dir.mkdir(parents=True, exist_ok=True)
            write_json(self._path(name), {"config_key": self.key, "content": _finite_or_none(content)})


def _finite_or_none(x):
    """x with every NaN or infinite float as None (strict JSON; pandas reads None back as NaN)."""
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, (float, np.floating)) and not np.isfinite(x):
        return None
    return x.item() if isinstance(x, np.generic) else x


WATCHDOG_S: float | None = None  # --watchdog: the longest one vmapped evaluation may run


@contextlib.contextmanager
def watched():
    """Run the body under the watchdog: past WATCHDOG_S seconds the process prints every thread's
    traceback to stderr ("Timeout") and exits with status 1, so that a stalled XLA execution ends
    instead of holding the study for hours; `--resume` then continues from the finished stages."""
    if not WATCHDOG_S:
        yield
        return
    faulthandler.dump_traceback_later(WATCHDOG_S, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def _log(msg: str) -> None:
    """Progress of a long study, on stderr (stdout carries the result rows)."""
    print(f"[compare_tuners {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _method_json(mth: dict) -> dict:
    return {k: (np.asarray(v).tolist() if k == "theta" else v) for k, v in mth.items()}


def _method_of(saved: dict) -> dict:
    return {**saved, "theta": np.asarray(saved["theta"], float)}


class Evaluator:
    """Metrics of many gain sets on many paths, one jitted vmap(vmap(simulate)) per shape.

    A path set given as (trajectories, payloads) drives the real plant with payloads[k] [kg] on
    path k (`with_payload`); a bare trajectory batch keeps the real plant's own payload."""

    def __init__(self, nominal, config, limits, real=None):
        import jax
        import jax.numpy as jnp
        from fdc_jax.control.fdc import fdc
        from fdc_jax.control.gains import paper
        from fdc_jax.model.robot import with_payload
        from fdc_jax.sim.rollout import simulate
        from fdc_jax.studies.sweep import vmap_sharded
        base = paper()

        def one(theta, traj, kg):
            g = base.replace(f_cut=jnp.exp(theta[0]), b0=jnp.exp(theta[1]), a=jnp.exp(theta[2]))
            plant = real if kg is None else with_payload(real, kg)
            return simulate(fdc(nominal, plant, g, config, limits), traj, limits, decimation=traj.t.shape[0])[0]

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


def objective(m, refs, mu, tracking="ratio", margin=0.0, tail_fraction=0.0, tail_target=1.0):
    """J per gain set (N,) from metrics (N, n): mean tracking + mu x mean per-path excess, the
    excess over (1 - margin) x the limits (as tune.margin), and each set's worst excess. With
    tail_fraction alpha > 0, J += mu (CVaR_alpha(r) - tail_target)+, r_k = max(r_qd,k, r_qdd,k)
    (10 where path k diverged), CVaR_alpha the mean of the worst ceil(alpha n) paths (as the
    gradient tuner's tune.tail_fraction)."""
    from fdc_jax.sim.metrics import cvar
    pos, rot = np.asarray(m.pos_err_rms_mm) / refs[0], np.asarray(m.rot_err_rms_deg) / refs[1]
    if tracking == "log":  # as fdc_jax.studies.tune (tune.tracking = "log")
        pos, rot = np.log(np.maximum(pos, 1e-9)), np.log(np.maximum(rot, 1e-9))
    e = pos + rot
    r_qd, r_qdd = np.asarray(m.qd_ratio_max) / (1 - margin), np.asarray(m.qdd_ratio_max) / (1 - margin)
    g = np.maximum(r_qd - 1, 0) + np.maximum(r_qdd - 1, 0)
    bad = np.asarray(m.diverged) | ~np.isfinite(e) | ~np.isfinite(g)
    e, g = np.where(bad, 10.0, e), np.where(bad, 10.0, g)
    J = e.mean(axis=1) + mu * g.mean(axis=1)
    if tail_fraction > 0:
        r = np.where(bad, 10.0, peak_ratios(m, margin))
        J = J + mu * np.maximum(cvar(r, tail_fraction) - tail_target, 0.0)
    return J, g.max(axis=1)


def peak_ratios(m, margin=0.0) -> np.ndarray:
    """Each path's peak ratio r = max(r_qd, r_qdd) against (1 - margin) x the limits, 10 where it diverged."""
    from fdc_jax.sim.metrics import peak_ratio
    r = peak_ratio(np.asarray(m.qd_ratio_max), np.asarray(m.qdd_ratio_max)) / (1 - margin)
    return np.where(np.asarray(m.diverged) | ~np.isfinite(r), 10.0, r)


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


def to_theta(u):
    lo = np.log([LOG_BOX[k][0] for k in PARAMS])
    hi = np.log([LOG_BOX[k][1] for k in PARAMS])
    return lo + np.asarray(u) * (hi - lo)


def run_sobol(ev, trajs, refs, cfg, seed):
    from scipy.stats import qmc
    u = qmc.Sobol(len(PARAMS), scramble=True, seed=seed).random(cfg["n_trials"])
    th = to_theta(u)
    J, worst = [], []
    for i in range(0, len(th), cfg["batch"]):
        j, w = study_J(ev(th[i:i + cfg["batch"]], trajs), refs, cfg)
        J.append(j)
        worst.append(w)
        _log(f"sobol: {min(i + cfg['batch'], len(th))}/{len(th)} trials, best J {np.min(np.concatenate(J)):.4f}")
    return th, np.concatenate(J), np.concatenate(worst)


def paper_gains() -> dict:
    """(f_cut, b0, a) of `fdc_jax.control.gains.paper` (eq. 23 and the paper's f_cut), as floats."""
    from fdc_jax.control.gains import paper
    g = paper()
    return {k: float(getattr(g, k)) for k in PARAMS}


def run_optuna(kind, ev, trajs, refs, cfg, seed):
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dist = {k: optuna.distributions.FloatDistribution(*LOG_BOX[k], log=True) for k in PARAMS}
    if kind == "tpe":
        sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=cfg["batch"], constant_liar=True)
    else:
        sampler = optuna.samplers.CmaEsSampler(seed=seed, popsize=cfg["batch"], x0=paper_gains(), n_startup_trials=0,
                                               warn_independent_sampling=False)
    study = optuna.create_study(sampler=sampler, direction="minimize")
    th_all, J_all, w_all = [], [], []
    sizes = [cfg["batch"]] * -(-cfg["n_trials"] // cfg["batch"])
    if kind != "tpe":
        # CMA-ES learns its search space from completed trials: a first batch asked before any tell
        # would be sampled at random, x0 unused. So x0 is trial 0, told alone; then batches follow.
        study.enqueue_trial(paper_gains())
        rest = cfg["n_trials"] - 1
        sizes = [1] + [cfg["batch"]] * (rest // cfg["batch"]) + ([rest % cfg["batch"]] if rest % cfg["batch"] else [])
    for size in sizes:
        trials = [study.ask(dist) for _ in range(size)]
        th = np.log([[t.params[k] for k in PARAMS] for t in trials])
        J, w = study_J(ev(th, trajs), refs, cfg)
        for t, j in zip(trials, J):
            study.tell(t, float(j))
        th_all.append(th)
        J_all.append(J)
        w_all.append(w)
        _log(f"optuna {kind}: {sum(map(len, J_all))}/{cfg['n_trials']} trials, best J {np.min(np.concatenate(J_all)):.4f}")
    return np.concatenate(th_all)[:cfg["n_trials"]], np.concatenate(J_all)[:cfg["n_trials"]], \
        np.concatenate(w_all)[:cfg["n_trials"]]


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
    cost = 3 + k + bool(held) + common  # rollouts per step and path: forward, recomputed forward, backward; k
    # line-search trials; with line_search_paths = "next" the step's start on the next step's paths; with
    # descent = "common" a second backward pass (the tail's cotangent beside the tracking term's)
    budget = int(fraction * cfg["n_trials"] * n_shared * T) - int(cfg.get("select_iterates", 0)) * n_shared * T
    if budget < cost * m * T:
        raise ValueError(f"select_iterates = {cfg.get('select_iterates', 0)} leaves the gradient tuner no step of its budget")
    steps = budget // (cost * m * T)
    per_epoch = -(-n_train // m)
    if steps < per_epoch:  # whole epochs only: a partial one would overrun the budget
        raise ValueError(f"the gradient tuner's budget buys {steps} steps of {m} paths, less than one epoch of its "
                         f"{n_train} paths ({per_epoch} steps): fewer gradient_paths or a smaller grad_batch")
    epochs = steps // per_epoch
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
    return {"steps": int(epochs * per_epoch), "epochs": int(epochs), "wall_s": time.perf_counter() - t0,
                "row_steps": int(cost * epochs * per_epoch * m * T), "run_dir": path.parent}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(Path(__file__).parent / "configs" / "compare_tuners_small.toml"))
    ap.add_argument("--out", default="out/compare_tuners")
    ap.add_argument("--judge-only", action="store_true",
                    help="judge the picks of an earlier run in --out (its results.csv) again, without tuning")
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
    args = ap.parse_args(argv)
    if args.tuner_seed is not None and args.tuner_seed < 0:
        ap.error(f"--tuner-seed must be >= 0, got {args.tuner_seed}")
    if args.watchdog is not None and not args.watchdog > 0:
        ap.error(f"--watchdog must be > 0 seconds, got {args.watchdog}")
    global WATCHDOG_S
    WATCHDOG_S = args.watchdog
    cfg = load_config(Path(args.config))
    if args.tuner_seed is not None:
        cfg["tuner_seed"] = args.tuner_seed
    if args.methods:
        cfg["methods"] = [m.strip() for m in args.methods.split(",") if m.strip()]
        unknown = set(cfg["methods"]) - set(METHODS)
        if unknown:
            ap.error(f"--methods: unknown {sorted(unknown)}, expected some of {list(METHODS)}")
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
    from fdc_jax.studies.designs import payload_bands
    from fdc_jax.sim.metrics import within_limits
    from fdc_jax.sim.rollout import simulate
    from fdc_jax.sim.trajectories import nonsingular
    from fdc_jax.common.files import markdown_table
    from fdc_jax.studies.results import device_label
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    seed = cfg.get("tuner_seed", cfg["seed"])  # the tuners' own draws; the paths and payloads keep cfg["seed"]
    nominal = load_robot()
    real = real_plant_for(nominal)[0] if cfg.get("nric") else None  # as the gradient tuner's study.nric
    paths = study_paths(cfg)
    train_b, train_j, hold, hold_ns = paths["train_b"], paths["train"], paths["holdout"], paths["holdout_nonsingular"]
    grad_b = paths["gradient_b"]  # the gradient tuner's steps draw from these (train_b, or more with gradient_paths)
    train = {f"train-{i}": _stack(grad_b, i) for i in range(int(grad_b.t.shape[0]))}
    T = int(train_b.t.shape[1])
    kg_range = tuple(cfg["payload_kg"]) if "payload_kg" in cfg else None
    n_cross, n_ns = cfg["n_train"], cfg.get("nonsingular_train", 0)
    ns = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], nonsingular(duration=cfg.get("nonsingular_duration", 6.0)))
    prior = pd.read_csv(out / "results.csv") if args.judge_only else None
    stages = Stages(out, cfg, resume=args.resume, enabled=prior is None)
    lim = paper_limits()
    rows, picks, trials, tail_targets = [], {}, [], {}
    study_cfg = cfg  # as given (saved, and matched on --resume); each scale's `cfg` has its tail target resolved
    for scale in study_cfg["scales"]:
        limits = lim.scaled(scale)
        config = mode("JD+CFS", saturation=cfg.get("saturation", "constraint_smooth"), nric=real is not None,
                      governor=cfg.get("governor", "none"), margin=cfg["margin"])
        ev = Evaluator(nominal, config, limits, real)
        # tracking normalisation: the paper's gains on the training set (shared by all methods, not charged)
        paper_th = np.log([[paper_gains()[k] for k in PARAMS]])
        m0 = ev(paper_th, train_j)
        refs = (float(np.nanmean(m0.pos_err_rms_mm)), float(np.nanmean(m0.rot_err_rms_deg)))
        cfg = resolve_tail(study_cfg, m0)
        if cfg.get("tail_fraction"):
            tail_targets[str(scale)] = float(cfg["tail_target"])
            _log(f"scale {scale}: tail target CVaR_{cfg['tail_fraction']:g} = {cfg['tail_target']:.4f}")
        J0, worst0 = study_J(m0, refs, cfg)
        # the paper's gains under the study's own controller (governor, saturation): the point to beat
        if prior is not None:  # --judge-only: the methods and their tuning record from the earlier run
            methods = {r.method: {"theta": np.log([r.f_cut, r.b0, r.a]), "train_J": r.train_J,
                                  "train_worst_excess": r.train_worst_excess, "row_steps": r.budget_row_steps,
                                  "wall_s": r.tune_wall_s,
                                  **({"pick": r.pick} if isinstance(getattr(r, "pick", None), str) else {})}
                       for r in prior[(prior.scale == scale) & prior.train_J.notna()].itertuples()}
        else:
            methods = {"paper (study controller)": {"theta": paper_th[0], "train_J": float(J0[0]),
                                                    "train_worst_excess": float(worst0[0]), "row_steps": 0,
                                                    "wall_s": 0.0, "trials": 1}}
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
                                    tag="gradient" if name == "gradient" else "warm_gradient", resume=args.resume,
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
                th_s, J_s, w_s = run_sobol(ev, train_j, refs, {**cfg, "n_trials": k}, seed)
                i0 = int(np.argmin(J_s))
                return gradient("sobol+gradient", (th_s[i0], J_s[i0], w_s[i0]), 1.0 - k / cfg["n_trials"],
                                (ev.row_steps - s0, time.perf_counter() - t0))

            warm = cfg.get("warm_start_fraction")
            samplers = {"sobol": lambda: run_sobol(ev, train_j, refs, cfg, seed),
                        "optuna_tpe": lambda: run_optuna("tpe", ev, train_j, refs, cfg, seed),
                        "optuna_cmaes": lambda: run_optuna("cmaes", ev, train_j, refs, cfg, seed)}
            tuners = {**{n: (lambda f=f, n=n: sweep(f, n)) for n, f in samplers.items()},
                      "gradient": lambda: gradient("gradient", (paper_th[0], J0[0], worst0[0])),
                      **({"sobol+gradient": warm_gradient} if warm else {})}  # each -> (pick, trials or None)
            for name, tune in tuners.items():
                if name not in run:
                    continue
                saved = stages.get(f"pick_s{scale}_{name}")
                if saved is not None:  # --resume: tuned before the kill
                    methods[name], trials = _method_of(saved["method"]), trials + saved.get("trials", [])
                    _log(f"scale {scale} {name}: pick from {stages.dir} (resumed)")
                    continue
                methods[name], new = tune()
                trials += new or []
                stages.put(f"pick_s{scale}_{name}", {"method": _method_json(methods[name]),
                                                      **({"trials": new} if new is not None else {})})
        # the reference row: the paper's controller (JD+CFS, continuous saturation, f_cut = 300 N)
        paper_g = paper()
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
            inside, errs, rots, Js, kgs = [], [], [], [], []
            for kind, trajs in hold.items():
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
                m = judge(hold_ns)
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
            rows.append(row)
            stages.put(f"row_s{scale}_{name}", {"theta": theta, "row": row})
            print(json.dumps(row), flush=True)
            _log(f"scale {scale} {name}: judged in {time.perf_counter() - t_row:.0f} s")
    cfg = study_cfg
    df = pd.DataFrame(rows)
    for scale in cfg["scales"]:
        ref = df[(df.scale == scale) & (df.method == "paper (JD+CFS)")]["nonsingular_err_mm"].iloc[0]
        df.loc[df.scale == scale, "nonsingular_err_vs_paper"] = df.loc[df.scale == scale, "nonsingular_err_mm"] / ref
    df.to_csv(out / "results.csv", index=False)
    meta = {"config": cfg, "plant": "real (NRIC)" if real is not None else "nominal", "device": device_label(), "wall_s": round(time.perf_counter() - t_start, 1),
            "samples_per_path": T, "n_holdout": {k: int(split_paths(v)[0].t.shape[0]) for k, v in hold.items()},
            "n_holdout_nonsingular": int(cfg.get("holdout_nonsingular", 0)),
            **({"tail_target": tail_targets} if tail_targets else {})}
    if prior is None:  # a --judge-only run keeps the tuning run's picks and trials
        pd.DataFrame(trials).to_csv(out / "trials.csv", index=False)
        (out / "picks.json").write_text(json.dumps({**meta, "picks": picks}, indent=2) + "\n")
    else:
        (out / "judge.json").write_text(json.dumps(meta, indent=2) + "\n")
    cols = ["scale", "method", "f_cut", "b0", "a", "budget_row_steps", "inside_all", "inside_wrist", "inside_elbow",
            "inside_shoulder"] + [c for c in df.columns if c.startswith("inside_") and c.endswith("kg")] + ["holdout_J", "err_deg_all", "err_mm_all", "err_mm_wrist", "err_mm_elbow",
            "err_mm_shoulder"] + (["heldout_ns_inside", "heldout_ns_err_mm", "holdout_J_mix"]
                                  if cfg.get("holdout_nonsingular") else []) + [
            "nonsingular_err_mm", "nonsingular_err_vs_paper", "nonsingular_inside"]
    if "pick" in df:
        cols.insert(cols.index("a") + 1, "pick")
        df["pick"] = df["pick"].fillna("-")
    (out / "results.md").write_text(markdown_table(df[cols]))
    print(df[cols].to_string(index=False))
    print(f"wrote {out}/results.csv, results.md, " + ("picks.json, trials.csv" if prior is None else "judge.json")
          + f" in {meta['wall_s']} s")


if __name__ == "__main__":
    sys.exit(main())
