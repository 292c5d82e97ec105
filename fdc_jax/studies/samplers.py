"""Samplers of gain sets in log-parameter space: a scrambled Sobol design, Optuna's TPE and CMA-ES.

Each sampler proposes rows theta = log(f_cut, b0, a) (`fdc_jax.studies.judge.PARAMS`) inside a
box of log bounds, judges them in batches with a `Judge` on one set of paths, and returns every
trial (theta (N, d), J (N,), worst excess (N,)) so that a study can keep its best and chart all.
"""

from __future__ import annotations

import numpy as np

from fdc_jax.studies.judge import PARAMS, study_J

LOG_BOX = {"f_cut": (30.0, 30000.0), "b0": (1.0, 300.0), "a": (0.005, 0.3)}  # [N], [N m s/rad], [m^3]


def _quiet(msg: str) -> None:
    pass


def box_bounds(box: dict, names=PARAMS) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) log bounds (d,) of a box {name: (lo, hi)} for the columns `names`."""
    return np.log([box[k][0] for k in names]), np.log([box[k][1] for k in names])


def to_theta(u, box: dict = LOG_BOX, names=PARAMS) -> np.ndarray:
    """Unit-cube points u (N, d) as log-parameters, each axis log-uniform in its box."""
    lo, hi = box_bounds(box, names)
    return lo + np.asarray(u) * (hi - lo)


def sobol_points(n: int, d: int, seed: int) -> np.ndarray:
    """n points of a scrambled Sobol sequence in [0, 1)^d, deterministic in seed."""
    import warnings
    from scipy.stats import qmc
    with warnings.catch_warnings():  # the first n points of the sequence: balanced where n is a power of 2
        warnings.filterwarnings("ignore", "The balance properties of Sobol", UserWarning)
        return qmc.Sobol(d, scramble=True, seed=seed).random(n)


def run_sobol(ev, trajs, refs, cfg, seed, log=_quiet, box: dict = LOG_BOX):
    """cfg["n_trials"] Sobol points of `box`, judged cfg["batch"] at a time: (theta, J, worst)."""
    th = to_theta(sobol_points(cfg["n_trials"], len(PARAMS), seed), box)
    J, worst = [], []
    for i in range(0, len(th), cfg["batch"]):
        j, w = study_J(ev(th[i:i + cfg["batch"]], trajs), refs, cfg)
        J.append(j)
        worst.append(w)
        log(f"sobol: {min(i + cfg['batch'], len(th))}/{len(th)} trials, best J {np.min(np.concatenate(J)):.4f}")
    return th, np.concatenate(J), np.concatenate(worst)


def paper_gains() -> dict:
    """(f_cut, b0, a) of `fdc_jax.control.gains.paper` (eq. 23 and the paper's f_cut), as floats."""
    from fdc_jax.control.gains import paper
    g = paper()
    return {k: float(getattr(g, k)) for k in PARAMS}


def run_optuna(kind, ev, trajs, refs, cfg, seed, log=_quiet, box: dict = LOG_BOX, x0: dict | None = None,
               x0_first: bool = False):
    """Optuna's "tpe" or "cmaes" sampler through ask-and-tell, cfg["batch"] trials per judged batch,
    cfg["n_trials"] in all: (theta, J, worst). CMA-ES starts from x0 (default: the paper's gains),
    its first trial; with x0_first, TPE's first trial is x0 too."""
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    x0 = paper_gains() if x0 is None else x0
    dist = {k: optuna.distributions.FloatDistribution(*box[k], log=True) for k in PARAMS}
    if kind == "tpe":
        sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=cfg["batch"], constant_liar=True)
    else:
        sampler = optuna.samplers.CmaEsSampler(seed=seed, popsize=cfg["batch"], x0=x0, n_startup_trials=0,
                                               warn_independent_sampling=False)
    study = optuna.create_study(sampler=sampler, direction="minimize")
    th_all, J_all, w_all = [], [], []
    sizes = [cfg["batch"]] * -(-cfg["n_trials"] // cfg["batch"])
    if kind == "tpe" and x0_first:  # asked first, in the first batch
        study.enqueue_trial(x0)
    if kind != "tpe":
        # CMA-ES learns its search space from completed trials: a first batch asked before any tell
        # would be sampled at random, x0 unused. So x0 is trial 0, told alone; then batches follow.
        study.enqueue_trial(x0)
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
        log(f"optuna {kind}: {sum(map(len, J_all))}/{cfg['n_trials']} trials, best J {np.min(np.concatenate(J_all)):.4f}")
    n = cfg["n_trials"]
    return np.concatenate(th_all)[:n], np.concatenate(J_all)[:n], np.concatenate(w_all)[:n]
