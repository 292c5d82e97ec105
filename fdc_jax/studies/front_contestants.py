"""The front comparison's config and contestants (`studies/compare_fronts.py`), read and checked before any run.

A contestant's name says what runs:

- ``sweep+local``: ours, `fdc_jax.studies.front_refine.run_sweep_local`, with the config's [ours] settings;
- ``sweep+local:KEY=VALUE,...``: ours with those [ours] keys changed for this contestant only, e.g.
  ``sweep+local:n_sweep=96`` or ``sweep+local:n_sweep=32,r1=0.06``. Several settings of ours then meet the
  samplers in one run, all judged against its one pooled reference front, so they compare within the run;
- ``optuna_nsga2``, ``optuna_motpe``: Optuna's NSGA-II and MOTPE (`compare_fronts.run_optuna`);
- ``pymoo_nsga2``: pymoo's NSGA-II (`compare_fronts.run_pymoo`).

The config's top-level keys (not its tables) may be changed from the command line, ``--set KEY=VALUE``
with VALUE a TOML value of the key's type (`fdc_jax.studies.overrides`). Every error is one ValueError line
naming the key or the contestant.
"""

from __future__ import annotations

import inspect
import time
from pathlib import Path
from typing import get_type_hints

import numpy as np

from fdc_jax.common.files import read_toml
from fdc_jax.studies import compare_fronts as cf
from fdc_jax.studies.front_refine import check_settings, run_sweep_local
from fdc_jax.studies.overrides import parse_overrides, typed

OURS = "sweep+local"
SAMPLERS = {"optuna_nsga2": "optuna", "optuna_motpe": "optuna", "pymoo_nsga2": "pymoo"}


def ours_kinds() -> dict[str, type]:
    """{key: type} of the settings of `run_sweep_local` after its seed: the keys [ours] may hold."""
    names = list(inspect.signature(run_sweep_local).parameters)
    hints = get_type_hints(run_sweep_local)
    return {k: hints[k] for k in names[names.index("seed") + 1:]}


def ours_settings(name: str, ours: dict, budget: int) -> dict:
    """The settings of our contestant `name`: the [ours] table `ours`, then the overrides after ':' in `name`.

    Raises:
      ValueError: one line naming [ours] or the contestant, for an unknown key, a value of the wrong
        type, a missing key, or settings `check_settings` refuses.
    """
    kinds = ours_kinds()
    bad = sorted(set(ours) - set(kinds))
    if bad:
        raise ValueError(f"[ours] key {bad[0]!r} is unknown; known: {', '.join(kinds)}")
    try:
        settings = {k: typed(v, kinds[k]) for k, v in ours.items()}
    except ValueError as e:
        raise ValueError(f"[ours]: {e}") from None
    _, colon, spec = name.partition(":")
    where = f"contestant {name!r}:"
    if colon:
        settings.update(parse_overrides(spec.split(","), kinds, where))
    required = [k for k, p in inspect.signature(run_sweep_local).parameters.items()
                if k in kinds and p.default is inspect.Parameter.empty]
    if missing := [k for k in required if k not in settings]:
        raise ValueError(f"{where} {missing[0]} is set neither in [ours] nor in the name")
    try:
        check_settings(budget, **settings)
    except ValueError as e:
        raise ValueError(f"{where if colon else '[ours]:'} {e}") from None
    return settings


def is_ours(name: str) -> bool:
    """Whether the contestant `name` is ours: ``sweep+local`` or a variant ``sweep+local:KEY=VALUE,...``."""
    return name.split(":")[0] == OURS


def is_nsga2(name: str) -> bool:
    """Whether the contestant `name` is an NSGA-II, the samplers the front target is read against."""
    return "nsga2" in name


def plan(name: str, ours: dict, budget: int) -> tuple[str, dict]:
    """(runner, its keyword arguments) of the contestant `name` (module docstring)."""
    if is_ours(name):
        return "ours", ours_settings(name, ours, budget)
    if name in SAMPLERS:
        return SAMPLERS[name], ({"kind": name.removeprefix("optuna_")} if name.startswith("optuna_") else {})
    raise ValueError(f"contestant {name!r} is unknown; known: {OURS}[:KEY=VALUE,...], {', '.join(SAMPLERS)}")


def run_contestant(bench: cf.FrontBench, trajs, budget: int, seed: int, runner: tuple[str, dict]) -> cf.Trace:
    """One run of the contestant `runner` (a `plan`): `budget` evaluations on the paths `trajs`, tuner seed `seed`."""
    kind, kw = runner
    run = {"ours": run_sweep_local, "optuna": cf.run_optuna, "pymoo": cf.run_pymoo}[kind]
    return run(bench, trajs, budget, seed, **kw)


def run_all(bench: cf.FrontBench, trajs, cfg: dict, plans: dict, stages) -> dict:
    """Every contestant of `plans` for every tuner seed of `cfg`, `cfg["budget"]` evaluations each on the paths
    `trajs`: {(name, seed): Trace}. Each run is recorded in `stages` (`fdc_jax.studies.stages.Stages`, keyed by
    the config and the machine) the moment it ends, so that a resumed comparison takes the finished runs as
    they were measured, their seconds included, and a kill loses at most the run in progress."""
    runs, todo = {}, [(name, seed) for seed in cfg["seeds"] for name in cfg["contestants"]]
    for i, (name, seed) in enumerate(todo):
        saved = stages.get(f"run_{name}_{seed}")
        if saved is None:
            tr = run_contestant(bench, trajs, cfg["budget"], seed, plans[name])
            stages.put(f"run_{name}_{seed}", {k: np.asarray(v).tolist() for k, v in tr._asdict().items()})
        else:
            tr = cf.Trace(*(np.asarray(saved[k], float) for k in cf.Trace._fields))  # None: NaN again
        runs[name, seed] = tr
        print(f"[{i + 1}/{len(todo)}] {name} seed {seed}: {len(tr.u)} trials, {tr.evals[-1]:.0f} evals, "
              f"{tr.seconds[-1]:.1f} s{' (recorded before, resumed)' if saved is not None else ''}", flush=True)
    return runs


def dense_sweep(judge: cf.Judge, n: int, seed: int, stages) -> tuple[np.ndarray, float]:
    """(held-out (error, peak) of n scrambled Sobol points (`seed`), (n, 2); the seconds they took), recorded
    in `stages` as `run_all`'s runs are; on a resume also put into `judge`'s cache."""
    from scipy.stats import qmc
    u = qmc.Sobol(len(judge.bench.names), scramble=True, seed=seed).random(n)
    saved = stages.get("dense")
    if saved is None:
        t = time.perf_counter()
        F = judge(u)
        saved = {"F": F.tolist(), "seconds": time.perf_counter() - t}
        stages.put("dense", saved)
    F = np.asarray(saved["F"], float).reshape(-1, 2)
    judge.cache.update({judge.key(r): f for r, f in zip(u, F)})
    return F, saved["seconds"]


def lead(contestants) -> str:
    """The contestant of ours the time ratios are taken for: plain ``sweep+local`` if listed, else the first of ours."""
    ours = [c for c in contestants if is_ours(c)]
    return OURS if OURS in ours else ours[0]


RUN_KEYS = ("duration", "dt", "batch", "population", "n_train", "train_seed", "budget", "ours")  # what a run sees


def run_settings(cfg: dict) -> dict:
    """The config's keys a run depends on (`RUN_KEYS`): the held-out paths, the dense sweep and the judging
    are not among them, so the same runs can be judged on another held-out set (`--runs-from`)."""
    return {k: cfg.get(k) for k in RUN_KEYS}


def pick(curves, level: float = 0.99) -> str:
    """The variant of ours a development comparison (its curves.csv rows) picks, by a rule fixed before any
    run: the smallest worst-seed ratio of its seconds to reach `level` of the pooled front over each NSGA-II's
    seconds to reach the same (`compare_fronts.time_ratios`; a seed where it never reaches `level` counts
    as infinite), ties broken by the highest mean hypervolume ratio at the last checkpoint.

    Raises:
      ValueError: the rows hold no contestant of ours or no NSGA-II.
    """
    names = list(dict.fromkeys(curves["contestant"]))
    ours, nsga = [n for n in names if is_ours(n)], [n for n in names if is_nsga2(n)]
    if not ours or not nsga:
        raise ValueError(f"the development curves need a contestant of ours and an NSGA-II, got {names}")
    final = cf.final_figures(curves)

    def score(name):
        worst = max((e[f"ours_over_{n}"] if e["ours_reaches_level"] else float("inf"))
                    for e in cf.time_ratios(curves, level, name, nsga) for n in nsga)
        return worst, -final[name]["hv_ratio"]["mean"]
    return min(ours, key=score)


def load_config(path: str | Path, sets=()) -> tuple[dict, dict[str, tuple[str, dict]]]:
    """The config of the TOML file `path` with the ``KEY=VALUE`` items `sets` applied, and the `plan` of
    each of its contestants.

    Raises:
      ValueError: one line: a file that is missing or not TOML, an unknown key or a bad value in `sets`, a
        batch or population that is not a whole number >= 1, an unknown or repeated contestant, a bad [ours]
        setting, no contestant of ours, seeds that are not whole numbers.
    """
    cfg = read_toml(path)
    if "batch" in cfg:  # the samplers' population and call: ours' call size unless given
        cfg.setdefault("population", cfg["batch"])
    cfg.update(parse_overrides(sets, {k: type(v) for k, v in cfg.items() if not isinstance(v, dict)}))
    names, seeds = cfg["contestants"], cfg["seeds"]
    if not all(isinstance(n, str) for n in names):
        raise ValueError(f"contestants must be a list of names, got {names!r}")
    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise ValueError(f"seeds must be a non-empty list of whole numbers, got {seeds!r}")
    for key in {"batch", "population"} & set(cfg):
        if not (isinstance(v := cfg[key], int) and not isinstance(v, bool) and v >= 1):
            raise ValueError(f"{key} must be a whole number >= 1, got {v!r}")
    if dup := sorted({n for n in names if names.count(n) > 1}):
        raise ValueError(f"contestant {dup[0]!r} is listed twice")
    plans = {n: plan(n, cfg["ours"], cfg["budget"]) for n in names}
    if not any(kind == "ours" for kind, _ in plans.values()):
        raise ValueError(f"contestants: none is ours ({OURS}[:KEY=VALUE,...]), got {names!r}")
    return cfg, plans


def summarize(cfg: dict, curves, out: Path, dense_ratio: float) -> dict:
    """summary_evals.csv, summary_seconds.csv (every run read on one grid of each), fronts.png, and
    the figures: each contestant's last checkpoint (mean, 95 %) and the target's time ratios, against
    the pooled front and against the dense sweep's own front (its hypervolume: dense_ratio of the pooled)."""
    from matplotlib.figure import Figure
    from fdc_jax.common.figures import save_figure
    grids = {"evals": np.arange(cfg["judge_every"], cfg["budget"] + 1, cfg["judge_every"]),
             "seconds": np.linspace(0, curves["seconds"].max(), 25)[1:]}
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (key, grid) in zip(axes, grids.items()):
        (s := cf.on_grid(curves, key, grid)).to_csv(out / f"summary_{key}.csv", index=False)
        for name, g in s.groupby("contestant", sort=False):
            line, = ax.plot(g[key], g["hv_ratio"], marker="o", ms=3, label=name)
            ax.fill_between(g[key], g["hv_ratio_lo"], g["hv_ratio_hi"], alpha=0.2, color=line.get_color())
        ax.axhline(0.99, color="k", ls=":", lw=1)
        ax.axhline(dense_ratio, color="grey", ls="--", lw=1, label="dense Sobol front alone")
        ax.set_xlabel({"evals": "evaluations charged", "seconds": "wall seconds"}[key])
    axes[0].set_ylabel("held-out hypervolume / pooled front's (mean, 95 %)")
    axes[1].legend(fontsize=8)
    save_figure(fig, out / "fronts.png")
    ours = lead(cfg["contestants"])
    nsga = [c for c in cfg["contestants"] if is_nsga2(c)]
    return {"final": cf.final_figures(curves), "target": cf.time_ratios(curves, 0.99, ours, nsga),
            "target_dense": cf.time_ratios(curves, 0.99, ours, nsga, col="hv_ratio_dense")}
