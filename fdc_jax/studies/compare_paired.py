"""Single-objective tuners from the paper's gains, charged measured wall time, judged path by path.

The problem: choose (f_cut, b0, a) of JD+CFS in a box with logarithmic axes centred on the
paper's gains (`centred_box`: each gain times or divided by 10^w), to minimise on a set of
training paths the J of `fdc_jax.studies.judge.objective`,

    J = (1/n) sum_k (e_k + mu g_k),  e_k = pos_k / pos_ref + rot_k / rot_ref,
    g_k = (r_qd,k - 1)+ + (r_qdd,k - 1)+,

with pos_ref, rot_ref the paper's gains' mean errors on the training paths. Every contestant's
first trial is the paper's gains (eq. 23, f_cut = 300 N), every sampler evaluates `batch` trials
per vmapped call with the judged controller (`SingleBench.metrics`), and every run's pick is its
best trial by training J. An evaluation is one gain set on the training paths.

- "sobol": the paper's gains, then a scrambled Sobol sequence (`seed`) of the box.
- "optuna_tpe", "optuna_cmaes": `fdc_jax.studies.samplers.run_optuna` in the same box, the
  paper's gains enqueued first (CMA-ES's x0).
- "gradient": the step of `fdc-jax tune` (`fdc_jax.studies.tune_step.make_step`, constraint "penalty",
  aggregate "mean": its L is J, through the smooth saturation), adam from the paper's gains on all
  training paths. A step is charged the evaluations its measured wall time buys (seconds / the
  measured seconds of one evaluation in a batched call), not a count of rollouts; a step is taken
  while it fits the budget at the last step's price (the first's is learnt by taking it, so a
  run may end above the budget by one step); the paper's gains and every iterate are then
  evaluated like a sampler's trials, and the pick is the best of them by J.

`judge_paths` gives each pick's J term e_k + mu g_k and inside flag on every held-out path, and
`paired_table` the paired comparison (`fdc_jax.studies.bootstrap`). The tuners, the box and J
are ours: the paper picks its gains by hand.
"""

from __future__ import annotations

import dataclasses
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from fdc_jax.control.config import ControllerConfig
from fdc_jax.studies.bootstrap import bootstrap_mean
from fdc_jax.studies.config_reader import as_config
from fdc_jax.studies.judge import PARAMS, path_terms
from fdc_jax.studies.samplers import paper_gains, run_optuna, sobol_points, to_theta
from fdc_jax.studies.tune import TuneProblem, make_problem
from fdc_jax.studies.tune_step import make_step
from fdc_jax.studies.tune_objective import initial_multipliers

CONTESTANTS = ("sobol", "optuna_tpe", "optuna_cmaes", "gradient")
PAPER_ROW = "paper's gains"
CONTROLLER_KEYS = ("saturation", "governor", "margin", "nric")  # [study] fields of the judged controller


def centred_box(decades: float, gains: dict | None = None) -> dict[str, tuple[float, float]]:
    """{name: (g / 10^decades, g x 10^decades)} around `gains` (default: the paper's) for PARAMS."""
    if not decades > 0:
        raise ValueError(f"box_decades must be > 0, got {decades}")
    g = paper_gains() if gains is None else gains
    return {k: (g[k] * 10.0 ** -decades, g[k] * 10.0 ** decades) for k in PARAMS}


class Pick(NamedTuple):
    """One tuner run's result."""

    theta: np.ndarray  # (3,) log (f_cut, b0, a) of the pick
    train_J: float
    evals: float  # evaluations charged (gradient steps at their measured price)
    seconds: float  # wall seconds of the whole run
    trials: int  # gain sets evaluated
    steps: int = 0  # gradient steps taken


@dataclasses.dataclass(frozen=True)
class SingleBench:
    """The problem of the module docstring: models, judged controller, J's weights and programs."""

    problem: TuneProblem  # its control is the smooth saturation that the gradient flows through
    tune_config: object  # the TuneConfig it was made from (constraint "penalty", aggregate "mean")
    judged: ControllerConfig
    box: dict
    batch: int  # gain sets per vmapped call
    chunk_paths: int  # paths per vmapped call (a longer set is judged in chunks of this many)
    mu: float
    learning_rate: float
    tracking: str  # J's tracking term: "ratio" or "log" (`fdc_jax.studies.judge.path_terms`)
    _eval: object = dataclasses.field(repr=False, default=None)
    _step: object = dataclasses.field(repr=False, default=None)

    def metrics(self, theta, paths):
        """Metrics (leaves (N, n), NumPy) of log-gain rows theta (N, 3) on a path set (`path_set`):
        `batch` rows and `chunk_paths` paths per call, the last of each padded with its last one."""
        th = np.atleast_2d(np.asarray(theta, float))
        trajs, kg = paths
        n, c = int(trajs.t.shape[0]), self.chunk_paths
        cols = []
        for p in range(0, n, c):
            idx = np.minimum(np.arange(p, p + c), n - 1)
            part = jax.tree_util.tree_map(lambda x: x[idx], trajs)
            part_kg = None if kg is None else kg[idx]
            rows = []
            for s in range(0, len(th), self.batch):
                chunk = th[s:s + self.batch]
                pad = np.vstack([chunk, np.repeat(chunk[-1:], self.batch - len(chunk), 0)])
                m = jax.device_get(self._eval({k: jnp.asarray(pad[:, i]) for i, k in enumerate(PARAMS)}, part,
                                              part_kg))
                rows.append(jax.tree_util.tree_map(lambda x: np.asarray(x)[:len(chunk), :min(c, n - p)], m))
            cols.append(jax.tree_util.tree_map(lambda *x: np.concatenate(x, axis=0), *rows))
        return jax.tree_util.tree_map(lambda *x: np.concatenate(x, axis=1), *cols)

    def path_J(self, m, refs) -> np.ndarray:
        """Each path's term e_k + mu g_k of J (N, n); J is its mean over the paths."""
        e, g, _ = path_terms(m, refs, self.tracking)
        return e + self.mu * g

    def evaluate(self, theta, trajs, refs) -> np.ndarray:
        """J of each row of theta on trajs, (N,)."""
        return self.path_J(self.metrics(theta, trajs), refs).mean(axis=1)


def make_single_bench(duration: float, dt: float, batch: int, chunk_paths: int, box: dict, limit_scale: float,
                      mu: float, learning_rate: float, controller: dict | None = None,
                      tracking: str = "ratio", gradient_saturation: str = "smooth") -> SingleBench:
    """The SingleBench of the Indy7, JD+CFS, limits `limit_scale` x eq. (24), float64 (call under
    jax.enable_x64). `controller`: [study] fields of the judged controller (saturation, governor,
    margin, nric; default: JD+CFS with the continuous saturation, no governor, nominal plant); the
    gradient flows through the smooth counterpart of its saturation, or with gradient_saturation
    "exact" through the judged one (`tune.make_problem`)."""
    from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG
    g = paper_gains()
    cfg = as_config({"study": {"name": "compare_paired", "mode": "JD+CFS", "duration": duration, "dt": dt,
                               "dtype": "float64", **(controller or {})},
                     "base": {k: g[k] for k in PARAMS},
                     "limits": {"qd_max_deg": [limit_scale * x for x in PAPER_QD_MAX_DEG],
                                "qdd_max_deg": [limit_scale * x for x in PAPER_QDD_MAX_DEG]},
                     "tune": {"params": list(PARAMS), "margin": 0.0, "constraint": "penalty", "penalty": mu,
                              "aggregate": "mean", "learning_rate": learning_rate, "tracking": tracking,
                              "gradient_saturation": gradient_saturation},
                     "train": {"random": {"n": 1, "seed": 0}},
                     "holdout": {"random": {"n": 1, "seed": 1}}},  # unused: the paths are arguments
                    "tune")
    pb = make_problem(cfg, checkpoint=True)
    judged = cfg.study.controller()
    member = lambda theta, trajs, kg: pb.metrics(theta, trajs, kg, control=judged, limits=pb.control_limits,
                                                 checkpoint=False)
    ev = jax.jit(jax.vmap(member, in_axes=(0, None, None)))
    step = make_step(pb, optax.adam(learning_rate))
    return SingleBench(pb, cfg, judged, box, batch, chunk_paths, mu, learning_rate, tracking, ev, step)


REQUIRED_KEYS = ("duration", "dt", "limit_scale", "mu", "box_decades", "batch", "n_train", "train_seed", "n_heldout",
                 "heldout_seed", "budget", "seeds", "contestants", "learning_rate", "n_resamples")


def check_config(cfg: dict) -> dict:
    """cfg as given, after checking the keys the study reads.

    Raises:
      ValueError: naming a missing key, an unknown contestant, or a budget, seed list or path count
        that cannot make the study.
    """
    missing = [k for k in REQUIRED_KEYS if k not in cfg]
    if missing:
        raise ValueError(f"config: missing keys {missing}")
    unknown = set(cfg["contestants"]) - set(CONTESTANTS)
    if unknown:
        raise ValueError(f"config: contestants: unknown {sorted(unknown)}, expected some of {list(CONTESTANTS)}")
    whole = lambda v, lo: isinstance(v, int) and not isinstance(v, bool) and v >= lo
    for key, lo in (("budget", 2), ("batch", 1), ("n_train", 1), ("n_heldout", 1), ("n_resamples", 1)):
        if not whole(cfg[key], lo):
            raise ValueError(f"config: {key} must be a whole number >= {lo}, got {cfg[key]!r}")
    if not (cfg["seeds"] and all(whole(s, 0) for s in cfg["seeds"])):
        raise ValueError(f"config: seeds must be a non-empty list of whole numbers >= 0, got {cfg['seeds']!r}")
    return cfg


def bench_of(cfg: dict) -> SingleBench:
    """The SingleBench of a study config (studies/configs/tuners_paired.toml documents its keys)."""
    return make_single_bench(cfg["duration"], cfg["dt"], cfg["batch"], cfg["n_train"], centred_box(cfg["box_decades"]),
                             cfg["limit_scale"], cfg["mu"], cfg["learning_rate"],
                             {k: cfg[k] for k in CONTROLLER_KEYS if k in cfg}, cfg.get("tracking", "ratio"),
                             cfg.get("gradient_saturation", "smooth"))


def path_set(seed: int, n: int, duration: float, payload_kg=None) -> tuple:
    """(trajectories, payloads [kg] or None): n random singularity crossings drawn from `seed`, and
    with payload_kg = (lo, hi) a payload per path (`fdc_jax.studies.designs.path_payloads`, same seed)."""
    from fdc_jax.sim.trajectories import random_singular
    from fdc_jax.studies.designs import path_payloads
    trajs = jax.tree_util.tree_map(jnp.asarray, random_singular(seed, n, duration=duration))
    kg = path_payloads(None if payload_kg is None else tuple(payload_kg), n, seed)
    return trajs, None if kg is None else jnp.asarray(kg)


def paper_theta() -> np.ndarray:
    """log (f_cut, b0, a) of the paper's gains, (3,)."""
    g = paper_gains()
    return np.log([g[k] for k in PARAMS])


def _best(theta, J, t0, evals, steps=0) -> Pick:
    i = int(np.argmin(J))
    return Pick(np.asarray(theta[i]), float(J[i]), float(evals), time.perf_counter() - t0, len(J), steps)


def run_sobol(bench: SingleBench, trajs, refs, budget: int, seed: int) -> Pick:
    """The paper's gains, then budget - 1 points of a scrambled Sobol sequence of the box."""
    t0 = time.perf_counter()
    th = np.vstack([paper_theta(), to_theta(sobol_points(budget - 1, len(PARAMS), seed), bench.box)])
    return _best(th, bench.evaluate(th, trajs, refs), t0, len(th))


def run_sampler(bench: SingleBench, trajs, refs, budget: int, seed: int, kind: str) -> Pick:
    """Optuna's "tpe" or "cmaes" (`samplers.run_optuna`), `budget` trials, the paper's gains first."""
    t0 = time.perf_counter()
    ev = lambda th, tr: bench.metrics(th, tr)
    cfg = {"mu": bench.mu, "batch": bench.batch, "n_trials": budget, "tracking": bench.tracking}  # J as the bench's
    th, J, _ = run_optuna(kind, ev, trajs, refs, cfg, seed, box=bench.box, x0=paper_gains(), x0_first=True)
    return _best(th, J, t0, len(th))


def eval_price(bench: SingleBench, trajs, refs, repeats: int = 2) -> float:
    """Measured wall seconds of one evaluation in a full batched call (the mean of `repeats` calls)."""
    th = np.repeat(paper_theta()[None], bench.batch, axis=0)
    t = time.perf_counter()
    for _ in range(repeats):
        bench.evaluate(th, trajs, refs)
    return (time.perf_counter() - t) / (repeats * bench.batch)


def run_gradient(bench: SingleBench, trajs, refs, budget: int, per_eval: float) -> Pick:
    """fdc-jax tune's adam steps on J from the paper's gains (module docstring), each step charged
    its measured seconds / per_eval evaluations; the pick is the best by J of the start and the iterates."""
    t0 = time.perf_counter()
    theta = {k: jnp.asarray(v) for k, v in zip(PARAMS, paper_theta())}
    state = optax.adam(bench.learning_rate).init(theta)
    mult, r = initial_multipliers(bench.tune_config), jnp.asarray(refs, float)  # lambda = mu, rho = 0
    iterates, evals, cost = [], 0.0, 0.0
    while evals + cost + len(iterates) + 2 <= budget:  # + the start and this step's iterate, judged at the end
        t = time.perf_counter()
        theta, state, *_ = bench._step(theta, state, mult, trajs[0], r, trajs[1])
        theta = jax.block_until_ready(theta)
        cost = (time.perf_counter() - t) / per_eval  # a step costs what its wall time buys
        evals += cost
        iterates.append(np.array([float(theta[k]) for k in PARAMS]))
    th = np.vstack([paper_theta()] + iterates)
    return _best(th, bench.evaluate(th, trajs, refs), t0, evals + len(th), len(iterates))


def warm_up(bench: SingleBench, trajs, refs) -> float:
    """Compile the evaluation and the gradient step on trajs before any clock runs; their seconds."""
    t = time.perf_counter()
    bench.evaluate(paper_theta()[None], trajs, refs)
    theta = {k: jnp.asarray(v) for k, v in zip(PARAMS, paper_theta())}
    out = bench._step(theta, optax.adam(bench.learning_rate).init(theta), initial_multipliers(bench.tune_config),
                      trajs[0], jnp.asarray(refs, float), trajs[1])
    jax.block_until_ready(out[0])
    return time.perf_counter() - t


def run_contestant(name: str, bench: SingleBench, trajs, refs, budget: int, seed: int, per_eval: float) -> Pick:
    """One run of contestant `name` (one of CONTESTANTS) with tuner seed `seed`."""
    if name == "sobol":
        return run_sobol(bench, trajs, refs, budget, seed)
    if name in ("optuna_tpe", "optuna_cmaes"):
        return run_sampler(bench, trajs, refs, budget, seed, name.removeprefix("optuna_"))
    if name == "gradient":
        return run_gradient(bench, trajs, refs, budget, per_eval)
    raise ValueError(f"contestant must be one of {list(CONTESTANTS)}, got {name!r}")


def judge_paths(bench: SingleBench, thetas: np.ndarray, held, refs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each gain row's J term e_k + mu g_k, inside flag (1 or 0) and RMS position error [mm] (NaN
    where the path diverged) on every held-out path, each (N, n)."""
    from fdc_jax.sim.metrics import within_limits
    m = bench.metrics(thetas, held)
    div = np.asarray(m.diverged)
    inside = np.asarray(within_limits(div, np.asarray(m.qd_ratio_max), np.asarray(m.qdd_ratio_max)))
    return bench.path_J(m, refs), inside.astype(float), np.where(div, np.nan, np.asarray(m.pos_err_rms_mm))


def paired_table(J: dict, inside: dict, runs: dict, level: float = 0.95, n_resamples: int = 10_000,
                 err: dict | None = None) -> list[dict]:
    """One row per contestant and one for the paper's gains: held-out J, its paired difference to the
    paper's gains and to the best other contestant, the fraction inside and its paired difference
    to the paper's (and with `err` the position error and its), each a mean with its crossed
    bootstrap interval over seeds and paths; the evaluations and wall seconds charged (range and
    mean over seeds).

    Args:
      J: {name: (S, P) held-out per-path J of each seed's pick}, with PAPER_ROW (1, P).
      inside: the same for the inside flags.
      runs: {name: [Pick per seed]}.
      err: the same for the RMS position errors [mm]; a contestant with a diverged path (NaN) gets None.
    """
    iv = lambda x: bootstrap_mean(x, level, n_resamples)
    ivn = lambda x: iv(x) if np.all(np.isfinite(x)) else None
    ref_J, ref_in = J[PAPER_ROW][0], inside[PAPER_ROW][0]
    names = [n for n in J if n != PAPER_ROW]
    order = sorted(names, key=lambda n: float(np.mean(J[n])))
    rows = []
    for name in [PAPER_ROW] + names:
        j, ins = J[name], inside[name]
        row = {"contestant": name, "heldout_J": iv(j), "inside": iv(ins)}
        if err is not None:
            row["err_mm"] = ivn(err[name])
            if name != PAPER_ROW:
                row["derr_vs_paper"] = ivn(err[name] - err[PAPER_ROW])
        if name != PAPER_ROW:
            other = order[1] if name == order[0] and len(order) > 1 else order[0]
            row.update(dJ_vs_paper=iv(j - ref_J[None]), dinside_vs_paper=iv(ins - ref_in[None]),
                       vs_best=other, dJ_vs_best=iv(j - J[other]) if other != name else None)
            picks = runs[name]
            row.update(train_J=float(np.mean([p.train_J for p in picks])),
                       evals=[min(p.evals for p in picks), max(p.evals for p in picks)],
                       seconds=[min(p.seconds for p in picks), float(np.mean([p.seconds for p in picks])),
                                max(p.seconds for p in picks)],
                       steps=[p.steps for p in picks],
                       returned_paper=int(sum(np.allclose(p.theta, paper_theta(), atol=1e-12) for p in picks)))
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    """The table of `paired_table` as Markdown: each interval as mean [lo, hi]."""
    f = lambda v, d=4: "" if v is None else f"{v.mean:+.{d}f} [{v.lo:+.{d}f}, {v.hi:+.{d}f}]"
    g = lambda v: "" if v is None else f"{v.mean:.4f} [{v.lo:.4f}, {v.hi:.4f}]"
    e = lambda r, k: "" if k not in r else (f(r[k], 2) if k.startswith("d") else
                                             ("" if r[k] is None else f"{r[k].mean:.2f} [{r[k].lo:.2f}, {r[k].hi:.2f}]"))
    head = ("| contestant | held-out J | dJ vs paper's gains | dJ vs best other (which) | inside | "
            "d inside vs paper's | error [mm] | d error vs paper's [mm] | evaluations charged | "
            "wall s (mean, range) | picks = paper's |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        if r["contestant"] == PAPER_ROW:
            lines.append(f"| {PAPER_ROW} | {g(r['heldout_J'])} | 0 | | {g(r['inside'])} | 0 | {e(r, 'err_mm')} | 0 "
                         f"| 1 | 0 | |")
            continue
        n = len(r["steps"])
        lines.append(f"| {r['contestant']} | {g(r['heldout_J'])} | {f(r['dJ_vs_paper'])} | "
                     f"{f(r['dJ_vs_best'])} ({r['vs_best']}) | {g(r['inside'])} | {f(r['dinside_vs_paper'], 3)} | "
                     f"{e(r, 'err_mm')} | {e(r, 'derr_vs_paper')} | "
                     f"{r['evals'][0]:.0f}-{r['evals'][1]:.0f} | {r['seconds'][1]:.1f} "
                     f"({r['seconds'][0]:.1f}-{r['seconds'][2]:.1f}) | {r['returned_paper']} of {n} |")
    return "\n".join(lines) + "\n"


def as_json(rows: list[dict]) -> list[dict]:
    """`paired_table` rows with each interval as {"mean", "lo", "hi"}."""
    return [{k: (v._asdict() if hasattr(v, "_asdict") else v) for k, v in r.items()} for r in rows]
