"""Multi-objective tuners on one problem: the problem, the samplers, and the judging of their fronts.

The problem: choose the gains x = (k_scale, f_cut, b0, a) in a box with every axis logarithmic
(`BOX`; the search works on the unit cube u = (log x - log lo) / (log hi - log lo)), to minimise
on a set of paths the two objectives of `fdc_jax.studies.front_report` ("error": the mean RMS
position error [mm]; "peak": the worst peak joint-rate ratio, eq. (3) holds at <= 1), with the
constraint peak <= 1 for the samplers that take one. Every contestant starts with the paper's
gains (eq. 23, f_cut = 300 N) as its first trial and evaluates its trials in vmapped calls
(`FrontBench.objectives`): ours `batch` at a time, the samplers `population` at a time (their
population; by default `batch`), so that on a GPU, where a call of 1,024 costs about what a call of 16
does, each evaluates in calls of the size it is built for. A `Trace` records every trial with the
evaluations and wall seconds charged up to it.

- Ours, `fdc_jax.studies.front_refine.run_sweep_local`: a scrambled Sobol sweep, then batched
  refinement of its front (local resampling, optionally batched gradient steps of a penalised weighted
  sum, `FrontBench._grad`). A gradient step is charged as many evaluations as its measured wall time
  buys (`Trace.evals`), not a fixed count.
- `run_optuna`: Optuna's NSGA-II or its multi-objective TPE (MOTPE), with `constraints_func`
  (peak - 1), ask-and-tell in batches. `run_pymoo`: pymoo's NSGA-II with the same constraint.
  Optuna and pymoo are optional extras (`pip install fdc_jax[optuna,pymoo]`).
"""

from __future__ import annotations

import dataclasses
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import ControllerConfig
from fdc_jax.sim.metrics import peak_ratio
from fdc_jax.studies.config_reader import as_config
from fdc_jax.studies.pareto import nondominated
from fdc_jax.studies.stages import finite_or_none  # noqa: F401 (the driver's strict JSON, from its one home)
from fdc_jax.studies.tune import TuneProblem, make_problem

BOX = {"k_scale": (0.25, 4.0), "f_cut": (30.0, 3000.0), "b0": (1.0, 300.0), "a": (0.005, 0.3)}  # log axes
PAPER = {"k_scale": 1.0, "f_cut": 300.0, "b0": 50.0, "a": 0.04}  # eq. (23), f_cut = 300 N
DIVERGED = 1e3  # what a sampler is told for each objective of a trial with a diverged path


class Trace(NamedTuple):
    """Every trial of one tuner run, in the order they were evaluated."""

    u: np.ndarray  # (n, 4) trials in the unit cube
    F: np.ndarray  # (n, 2) (error [mm], peak ratio) on the training paths; NaN where a path diverged
    evals: np.ndarray  # (n,) evaluations charged up to and including the trial
    seconds: np.ndarray  # (n,) wall seconds up to and including the trial


@dataclasses.dataclass(frozen=True)
class FrontBench:
    """The problem of the module docstring: models, judged controller, box and compiled programs."""

    problem: TuneProblem  # its control is the smooth saturation that gradients flow through
    judged: ControllerConfig  # the study's own saturation, that every trial is judged with
    names: tuple[str, ...]
    lo: np.ndarray  # (4,) log of the box's lower corner
    hi: np.ndarray  # (4,)
    batch: int  # trials per vmapped call of ours
    _eval: object = dataclasses.field(repr=False, default=None)
    _grad: object = dataclasses.field(repr=False, default=None)
    population: int | None = None  # trials per vmapped call of a sampler, its population; None: batch

    @property
    def pop(self) -> int:
        """The samplers' population and call size."""
        return self.population or self.batch

    def theta(self, u) -> dict[str, jax.Array]:
        """Log-gains (the TuneProblem's theta) of unit-cube points u, (n, 4) -> {name: (n,)}."""
        x = self.lo + np.clip(np.asarray(u, float), 0.0, 1.0) * (self.hi - self.lo)
        return {k: jnp.asarray(x[:, i]) for i, k in enumerate(self.names)}

    def unit(self, gains: dict[str, float]) -> np.ndarray:
        """The unit-cube point of gains {name: value}, (4,)."""
        return (np.log([gains[k] for k in self.names]) - self.lo) / (self.hi - self.lo)

    def gains(self, u) -> list[dict[str, float]]:
        """The gains of unit-cube points, one dict per row."""
        th = self.theta(np.atleast_2d(u))
        return [{k: float(np.exp(th[k][i])) for k in self.names} for i in range(len(th[self.names[0]]))]

    def objectives(self, u, trajs, size: int | None = None) -> np.ndarray:
        """(error, peak) of each row of u on the stacked paths `trajs`, (n, 2), NaN where one diverged;
        `size` rows per call (default `batch`; the last call padded with its last row)."""
        u, size = np.atleast_2d(np.asarray(u, float)), size or self.batch
        out = []
        for s in range(0, len(u), size):
            chunk = u[s:s + size]
            pad = np.vstack([chunk, np.repeat(chunk[-1:], size - len(chunk), 0)])
            err, peak, div = jax.device_get(self._eval(self.theta(pad), trajs))
            F = np.stack([err.mean(axis=1), peak.max(axis=1)], axis=1)
            F[div.any(axis=1)] = np.nan
            out.append(F[:len(chunk)])
        return np.concatenate(out)


def make_bench(duration: float, dt: float, batch: int, box=BOX, mode: str = "JD+CFS",
               population: int | None = None) -> FrontBench:
    """The FrontBench of the Indy7 with `mode`'s controller, float64 (call under jax.enable_x64); ours
    evaluates `batch` trials a call, the samplers `population` (None: batch)."""
    cfg = as_config({"study": {"name": "compare_fronts", "mode": mode, "duration": duration, "dt": dt,
                               "dtype": "float64"},
                     "base": {"b0": PAPER["b0"], "a": PAPER["a"], "f_cut": PAPER["f_cut"]},
                     "tune": {"params": list(box), "margin": 0.0}, "train": {"random": {"n": 1, "seed": 0}},
                     "holdout": {"random": {"n": 1, "seed": 1}}},  # unused: the paths are arguments
                    "tune")
    pb = make_problem(cfg, checkpoint=True)
    judged = cfg.study.controller()

    def member(theta, trajs):  # one gain set on every path, the judged controller
        m = pb.metrics(theta, trajs, control=judged, limits=pb.control_limits, checkpoint=False)
        return m.pos_err_rms_mm, peak_ratio(m.qd_ratio_max, m.qdd_ratio_max), m.diverged

    def scalar(theta, w, ideal, span, rho, trajs):  # the penalised weighted sum through the smooth rollout
        m = pb.metrics(theta, trajs, checkpoint=False)
        f = jnp.stack([jnp.mean(m.pos_err_rms_mm), jnp.max(peak_ratio(m.qd_ratio_max, m.qdd_ratio_max))])
        z = (f - ideal) / span
        return w * z[0] + (1 - w) * z[1] + rho * jax.nn.relu(f[1] - 1.0) / span[1]

    ev = jax.jit(jax.vmap(member, in_axes=(0, None)))
    # forward mode: four parameters, one vectorised pass with four tangents and no stored trajectory
    value_and_jacfwd = lambda *a: (scalar(*a), jax.jacfwd(scalar)(*a))
    grad = jax.jit(jax.vmap(value_and_jacfwd, in_axes=(0, 0, None, None, None, None)))
    lo, hi = (np.log([box[k][i] for k in box]) for i in (0, 1))
    return FrontBench(pb, judged, tuple(box), lo, hi, batch, ev, grad, population)


class Clock:
    """Wall seconds and evaluations charged so far; `record` stamps a batch of trials."""

    def __init__(self):
        self.t0, self.evals, self.rows = time.perf_counter(), 0.0, []

    def record(self, u, F, evals=None):
        u, F = np.atleast_2d(u), np.atleast_2d(F)
        for i in range(len(u)):
            self.evals += 1 if evals is None else evals / len(u)
            self.rows.append((u[i], F[i], self.evals, time.perf_counter() - self.t0))
        return F

    def trace(self) -> Trace:
        u, F, e, s = zip(*self.rows)
        return Trace(np.array(u), np.array(F), np.array(e), np.array(s))


def sobol_with_paper(bench: FrontBench, n: int, seed: int) -> np.ndarray:
    """n unit-cube points: the paper's gains, then a scrambled Sobol sequence (`seed`)."""
    from scipy.stats import qmc
    return np.vstack([bench.unit(PAPER), qmc.Sobol(len(bench.names), scramble=True, seed=seed).random(n - 1)])


def _sampler_values(F: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(F), F, DIVERGED)


def run_optuna(bench: FrontBench, trajs, budget: int, seed: int, kind: str) -> Trace:
    """Optuna's "nsga2" (population `bench.pop`) or "motpe" with constraints_func, `budget` trials, asked and
    told `bench.pop` at a time."""
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    constraint = lambda t: (t.user_attrs["peak_minus_1"],)
    if kind == "nsga2":
        sampler = optuna.samplers.NSGAIISampler(population_size=bench.pop, seed=seed, constraints_func=constraint)
    elif kind == "motpe":
        sampler = optuna.samplers.TPESampler(seed=seed, constraints_func=constraint, n_startup_trials=bench.pop)
    else:
        raise ValueError(f"kind must be nsga2 or motpe, got {kind!r}")
    study = optuna.create_study(directions=["minimize", "minimize"], sampler=sampler)
    study.enqueue_trial({k: float(v) for k, v in zip(bench.names, bench.unit(PAPER))})
    clock = Clock()
    while len(clock.rows) < budget:
        trials = [study.ask() for _ in range(min(bench.pop, budget - len(clock.rows)))]
        u = np.array([[t.suggest_float(k, 0.0, 1.0) for k in bench.names] for t in trials])
        F = bench.objectives(u, trajs, bench.pop)
        for t, f in zip(trials, _sampler_values(F)):
            t.set_user_attr("peak_minus_1", float(f[1] - 1.0))
            study.tell(t, [float(f[0]), float(f[1])])
        clock.record(u, F)
    return clock.trace()


def run_pymoo(bench: FrontBench, trajs, budget: int, seed: int) -> Trace:
    """pymoo's NSGA-II (population `bench.pop`, first member the paper's gains) with g = peak - 1 <= 0."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem
    problem = Problem(n_var=len(bench.names), n_obj=2, n_ieq_constr=1, xl=0.0, xu=1.0)
    x0 = np.vstack([bench.unit(PAPER), np.random.default_rng(seed).random((bench.pop - 1, len(bench.names)))])
    algo = NSGA2(pop_size=bench.pop, sampling=x0)
    algo.setup(problem, termination=("n_eval", budget), seed=seed)
    clock = Clock()
    while len(clock.rows) < budget:
        pop = algo.ask()
        u = pop.get("X")[: budget - len(clock.rows)]
        pop = pop[: len(u)]
        F = bench.objectives(u, trajs, bench.pop)
        V = _sampler_values(F)
        Evaluator().eval(StaticProblem(problem, F=V, G=V[:, 1:] - 1.0), pop)
        algo.tell(infills=pop)
        clock.record(u, F)
    return clock.trace()


class Judge:
    """(error, peak) of unit-cube points on held-out paths, each distinct point evaluated once."""

    def __init__(self, bench: FrontBench, trajs):
        self.bench, self.trajs, self.cache = bench, trajs, {}
        self.reference = None  # (m, 2) the reference front IGD+ is taken against, once known

    key = staticmethod(lambda r: tuple(np.round(r, 12)))  # a point's entry in `cache`

    def __call__(self, u) -> np.ndarray:
        keys = [self.key(r) for r in np.atleast_2d(u)]
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        if new:
            self.cache.update(zip(new, self.bench.objectives(np.array(new), self.trajs)))
        return np.array([self.cache[k] for k in keys]).reshape(-1, 2)

    def points(self) -> np.ndarray:
        """Every held-out (error, peak) judged so far, (m, 2)."""
        return np.array(list(self.cache.values())).reshape(-1, 2)


def pooled_reference(judge: Judge, dense_F: np.ndarray) -> np.ndarray:
    """The reference front: the feasible non-dominated points of the union of a dense sweep's held-out
    values dense_F (n, 2) and every point `judge` has judged (each contestant's judged fronts). No judged
    feasible point lies beyond it, so every front's hypervolume ratio against it is <= 1."""
    return feasible_front(np.vstack([np.reshape(dense_F, (-1, 2)), judge.points()]))


def judge_all(traces, judge: Judge, every: int) -> None:
    """Judge the training front of every trace at each of its `checkpoints` (fills judge's cache), all
    their distinct points together, in full calls."""
    fronts = [training_front(tr, i) for tr in traces for i in checkpoints(tr, every)]
    if fronts:
        judge(np.vstack(fronts))


def judge_runs(runs: dict, judge: Judge, dense_F: np.ndarray, every: int) -> tuple[list[dict], dict]:
    """Every run's `judged_curve` against the pooled reference front of `dense_F` (n, 2), the dense
    sweep's held-out values, and of all runs' judged points. Reference point: (the pooled front's
    largest error + REF_MARGIN of its error range, peak 1). Each row's hv_ratio divides by the pooled
    front's hypervolume, hv_ratio_dense by the dense sweep's own feasible front's, at the same point.

    Args:
      runs: {(contestant, seed): Trace}.
      judge: the held-out evaluator (its `reference` is set here).
      dense_F: the dense sweep's held-out (error, peak) rows.
      every: trials between checkpoints.

    Returns:
      (rows, one per run and checkpoint; the reference's figures: point, fronts, hypervolumes).
    """
    from fdc_jax.studies.hypervolume import REF_MARGIN, hypervolume
    judge_all(runs.values(), judge, every)
    Z = pooled_reference(judge, dense_F)
    if not len(Z):
        raise ValueError("no judged point is inside the limits (peak <= 1) on the held-out paths")
    judge.reference, D = Z, feasible_front(dense_F)
    ref = np.array([Z[:, 0].max() + REF_MARGIN * np.ptp(Z[:, 0]), 1.0])
    hv, hv_d = hypervolume(Z, ref), (hypervolume(D, ref) if len(D) else float("nan"))
    rows = [{"contestant": name, "seed": seed, "checkpoint": k, **r, "hv_ratio": r["hypervolume"] / hv,
             "hv_ratio_dense": r["hypervolume"] / hv_d} for (name, seed), tr in runs.items()
            for k, r in enumerate(judged_curve(tr, judge, every, ref, ref - Z.min(0)))]
    info = {"reference_point": ref.tolist(), "pooled": {"front_size": len(Z), "hypervolume": hv, "front": Z.tolist(),
            "from_dense": int(sum((np.abs(np.reshape(dense_F, (-1, 2)) - z).max(1) == 0).any() for z in Z))},
            "dense_front": {"front_size": len(D), "hypervolume": hv_d, "hv_ratio": hv_d / hv, "front": D.tolist(),
                            "feasible_trials": int(np.sum(np.reshape(dense_F, (-1, 2))[:, 1] <= 1))}}
    return rows, info


def checkpoints(trace: Trace, every: int) -> np.ndarray:
    """Row indices at which a run is judged: after every `every` trials, and its last."""
    n = len(trace.u)
    return np.unique(np.append(np.arange(every - 1, n, every), n - 1))


def training_front(trace: Trace, upto: int) -> np.ndarray:
    """Unit-cube points of the non-dominated trials among rows 0..upto (diverged ones left out)."""
    F, u = trace.F[: upto + 1], trace.u[: upto + 1]
    ok = np.all(np.isfinite(F), axis=1)
    return u[ok][nondominated(F[ok])]


def feasible_front(F: np.ndarray) -> np.ndarray:
    """The non-dominated points with peak <= 1 (inside the limits of eq. (3)) of (error, peak) rows."""
    F = F[np.all(np.isfinite(F), axis=1) & (F[:, 1] <= 1.0)]
    return F[nondominated(F)]


def judged_curve(trace: Trace, judge: Judge, every: int, ref, scale) -> list[dict]:
    """Held-out figures of a run at each of its `checkpoints`: its training front judged by `judge`,
    the hypervolume of what lands inside the limits against `ref`, and IGD+ against the reference
    front, both in objectives divided by `scale` (the reference front's ideal-to-ref range).

    Args:
      trace: the run.
      judge: held-out evaluator (its reference front is `judge.reference`, (m, 2)).
      every: trials between checkpoints.
      ref: (2,) the reference point.
      scale: (2,) per-objective divisor for IGD+.
    """
    from fdc_jax.studies.hypervolume import hypervolume, igd_plus
    rows = []
    for i in checkpoints(trace, every):
        H = feasible_front(judge(training_front(trace, i)))
        rows.append({"trials": int(i + 1), "evals": float(trace.evals[i]), "seconds": float(trace.seconds[i]),
                     "hypervolume": hypervolume(H, ref) if len(H) else 0.0,
                     "igd_plus": igd_plus(H / scale, judge.reference / scale) if len(H) else float("inf")})
    return rows


def interval(x, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high): the mean of x and its Student-t interval at `level` (nan for one value)."""
    from scipy import stats
    x = np.asarray(x, float)
    m = float(np.mean(x))
    if len(x) < 2 or not np.all(np.isfinite(x)):
        return m, float("nan"), float("nan")
    h = float(stats.t.ppf(0.5 + level / 2, len(x) - 1) * np.std(x, ddof=1) / np.sqrt(len(x)))
    return m, m - h, m + h


def time_to(rows: list[dict], level: float, key: str = "seconds") -> float:
    """The first checkpoint's `key` at which the hypervolume reaches `level` (inf if never)."""
    hit = [r[key] for r in rows if r["hypervolume"] >= level]
    return float(hit[0]) if hit else float("inf")


def on_grid(curves, key: str, grid) -> "pd.DataFrame":
    """Each run's held-out hypervolume ratio as a step function of `key` ("evals" or "seconds"),
    read at `grid` (0 before its first checkpoint), then the mean and 95 % interval over seeds.

    Args:
      curves: rows (contestant, seed, evals, seconds, hv_ratio, hv_ratio_dense, igd_plus), one per checkpoint.
      key: the budget axis.
      grid: (k,) budget values.

    Returns:
      One row per contestant and grid value: hv_ratio, hv_ratio_lo, hv_ratio_hi, hv_ratio_dense and
      igd_plus (means).
    """
    import pandas as pd
    out = []
    for name, g in curves.groupby("contestant", sort=False):
        runs = [r.sort_values(key) for _, r in g.groupby("seed")]
        for x in grid:
            at = [r[r[key] <= x + 1e-9].tail(1) for r in runs]
            hv = [float(a["hv_ratio"].iloc[0]) if len(a) else 0.0 for a in at]
            igd = [float(a["igd_plus"].iloc[0]) if len(a) else float("inf") for a in at]
            dense = [float(a["hv_ratio_dense"].iloc[0]) if len(a) else 0.0 for a in at]
            m, lo, hi = interval(hv)
            out.append({"contestant": name, key: float(x), "hv_ratio": m, "hv_ratio_lo": lo, "hv_ratio_hi": hi,
                        "hv_ratio_dense": float(np.mean(dense)), "igd_plus": float(np.mean(igd)), "runs": len(runs)})
    return pd.DataFrame(out)


def time_ratios(curves, level: float, ours: str, others, col: str = "hv_ratio") -> list[dict]:
    """Per seed: the seconds `ours` needs to reach the hypervolume ratio `level` in column `col` (inf: never within
    its budget), and each of `others`' seconds to reach what ours reached (its best ratio when it
    never reached `level`), with their ratio. Where one of `others` never reaches it within its
    budget, its time is unknown but above its run's last second, so the ratio is below
    `ours_over_{name}_bound` = ours / that last second (and `ours_over_{name}` is 0). The front
    target reads level = 0.99 and asks for ours / NSGA-II's <= 1/10."""
    out = []
    for seed, g in curves.groupby("seed"):
        rows = lambda name: g[g["contestant"] == name].sort_values("checkpoint").to_dict("records")
        mine = rows(ours)
        reached = [r for r in mine if r[col] >= level]
        goal = reached[0][col] if reached else max(r[col] for r in mine)
        hit = lambda rs: next((r["seconds"] for r in rs if r[col] >= goal - 1e-12), float("inf"))
        e = {"seed": int(seed), "ours_reaches_level": bool(reached), "goal_ratio": float(goal), "ours_seconds": hit(mine),
             "ours_seconds_to_level": hit(reached) if reached else float("inf")}
        for name in others:
            theirs = rows(name)
            e[f"{name}_seconds"] = hit(theirs)
            e[f"{name}_seconds_to_level"] = next((r["seconds"] for r in theirs if r[col] >= level), float("inf"))
            e[f"ours_over_{name}"] = e["ours_seconds"] / e[f"{name}_seconds"]
            e[f"{name}_reaches_goal"] = bool(np.isfinite(e[f"{name}_seconds"]))
            e[f"ours_over_{name}_bound"] = e["ours_seconds"] / (e[f"{name}_seconds"] if e[f"{name}_reaches_goal"]
                                                                else theirs[-1]["seconds"])
        out.append(e)
    return out


def final_figures(curves) -> dict:
    """Per contestant, its runs' last checkpoint: hv_ratio, hv_ratio_dense, igd_plus, evals, seconds as
    mean and 95 %."""
    last = lambda g, k: interval(g.sort_values("checkpoint").groupby("seed").tail(1)[k])
    keys = ("hv_ratio", "hv_ratio_dense", "igd_plus", "evals", "seconds")
    return {name: {k: dict(zip(("mean", "lo95", "hi95"), last(g, k))) for k in keys}
            for name, g in curves.groupby("contestant", sort=False)}
