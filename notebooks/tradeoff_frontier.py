# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The tracking / safety frontier of the impedance reshaping
#
# Section VI of the paper reshapes the task impedance near singularities with three gains: the
# spring-force saturation `f_cut` (eq. 18), and the peak `b0` and width `a` of the selective joint
# damping (eq. 17). Each trades tracking accuracy against the joint limits of eq. (3): a low
# `f_cut` or a wide, strong damping peak keeps the joints slow but lets the pose error grow.
#
# This notebook reads a gain sweep over `f_cut x b0 x a` and shows, for each singularity type
# (wrist, elbow, shoulder):
#
# 1. the **Pareto frontier** of tracking error against constraint violation, with the paper's point
#    (`b0 = 50`, `a = 1/25`, and `f_cut = 300 N`, the library default since the paper gives none)
#    and, where a tuned gains file exists, the tuned point;
# 2. the **sensitivity** of every metric to each gain: rank correlations and partial dependence.
#
# **Data.** A `results.parquet` written by
# `fdc-jax sweep studies/configs/frontier.toml --out out/frontier`, read from `RESULTS` below
# (default: `studies/results/frontier.parquet`, else `out/frontier/results.parquet`). When no file
# exists, or with `FDC_NB_QUICK=1` in the environment, the notebook runs a tiny sweep itself:
# 16 gain sets on the three singular paths compressed to 1 s, the other settings those of
# `frontier.toml`. Compressed paths are far more violent than the 6 s ones, so quick numbers
# show the method, not the study's result.

# %% tags=["parameters"]
import os

RESULTS = os.environ.get("FDC_NB_FRONTIER")  # results.parquet of `fdc-jax sweep`; None: the defaults above
CONFIG = "studies/configs/frontier.toml"  # the sweep's config: reference points, path kinds, the quick sweep
TUNED_GAINS = os.environ.get("FDC_NB_TUNED_GAINS")  # gains JSON of `fdc-jax tune`; None: the defaults below
QUICK = os.environ.get("FDC_NB_QUICK") == "1"  # always run the tiny sweep
QUICK_GAIN_SETS = 16  # Sobol points of the tiny sweep
QUICK_DURATION = 1.0  # [s] per path in the tiny sweep

# %%
import functools
import tempfile
import time
import tomllib
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import matplotlib.ticker as mticker
import numpy as np
import pandas as pd

jax.config.update("jax_enable_x64", True)
warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm.auto, imported even without a bar
if os.environ.get("FDC_JAX_CACHE_DIR"):  # JAX's persistent compilation cache, as in the tests
    jax.config.update("jax_compilation_cache_dir", os.environ["FDC_JAX_CACHE_DIR"])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)

import fdc_jax
from fdc_jax.control.gains import F_CUT_DEFAULT, Gains, paper
from fdc_jax.model.robot import NOMINAL_MODEL, REAL_MODEL, load_robot
from fdc_jax.sim.rollout import simulate
from fdc_jax.studies.config import VARIABLES
from fdc_jax.studies.config_reader import load_study_config, parse_study_config
from fdc_jax.studies.sweep import device_label, load_trajectories, run_sweep, stack_trajectories
from fdc_jax.sim.trajectories import random_singular_specs
from fdc_jax.studies.gains_file import gains_from_json


def repo_root() -> Path:
    """The repository: the first folder up from here with studies/configs, else the installed package's."""
    for p in (Path.cwd(), *Path.cwd().parents, Path(fdc_jax.__file__).resolve().parents[1]):
        if (p / "studies" / "configs").is_dir():
            return p
    raise FileNotFoundError("studies/configs/ not found: run the notebook from inside the repository")


REPO = repo_root()
T_START = time.perf_counter()

# %% [markdown]
# ## The sweep
#
# Either the results file of a full sweep, checked against its config by the config hash that
# every row carries, or a tiny sweep run here into a temporary directory.

# %%
def first_existing(*paths):
    """The first of `paths` (relative to the repository) that is a file, else None."""
    for p in paths:
        if p is not None and (REPO / p).is_file():
            return REPO / p
    return None


results_path = None if QUICK else first_existing(RESULTS, "studies/results/frontier.parquet",
                                                 "out/frontier/results.parquet")
cfg, trajs = None, None
if results_path is None:
    if RESULTS and not QUICK:
        print(f"note: {RESULTS} not found; running the tiny sweep instead")
    data = tomllib.loads((REPO / CONFIG).read_text())
    data["study"].update(name="frontier-quick", duration=QUICK_DURATION)
    data["design"].update(n=QUICK_GAIN_SETS)
    data["trajectories"] = {"builtin": ["wrist", "elbow", "shoulder"]}
    data["sweep"] = {"batch_size": 3 * QUICK_GAIN_SETS}  # one batch: one compiled program, run once
    cfg = parse_study_config(data, source=f"{Path(CONFIG).name} (quick)", base_dir=(REPO / CONFIG).parent)
    trajs = load_trajectories(cfg.trajectories, cfg.study.dt, cfg.study.duration)
    with tempfile.TemporaryDirectory(prefix="fdc_frontier_") as tmp:
        t0 = time.perf_counter()
        df = pd.read_parquet(run_sweep(cfg, tmp, progress=False, trajectories=trajs))
    print(f"tiny sweep: {len(df)} rows in {time.perf_counter() - t0:.1f} s")
else:
    df = pd.read_parquet(results_path)
    shown = results_path.relative_to(REPO) if results_path.is_relative_to(REPO) else \
        f"{results_path.name} (given by FDC_NB_FRONTIER, outside the repository)"
    print(f"read {len(df)} rows from {shown}")
    cfg = load_study_config(REPO / CONFIG)
    if df["config_hash"].iloc[0] != cfg.hash():
        print(f"note: the rows come from another config than {CONFIG} (hash {df['config_hash'].iloc[0]} "
              f"!= {cfg.hash()}): reference points and random path kinds are skipped")
        cfg = None

print(f"mode {df['mode'].iloc[0]}, saturation {df['saturation'].iloc[0]}, nric {bool(df['nric'].iloc[0])}, "
      f"dtype {df['dtype'].iloc[0]}, device {df['device'].iloc[0]}")
PARAMS = [c for c in VARIABLES if c in df.columns]  # the design axes (the sweep writes a column per axis)
LOG_AXES = ({ax.name for ax in cfg.design.axes if ax.scale == "log"} if cfg is not None
            else {p for p in PARAMS if df[p].min() > 0 and df[p].max() / df[p].min() > 20})
print("varied:", ", ".join(f"{p} in [{df[p].min():.4g}, {df[p].max():.4g}]"
                           + (" (log)" if p in LOG_AXES else "") for p in PARAMS))

# %% [markdown]
# Several model variants (payload, inertia scale) would mix different robots on one frontier;
# this notebook keeps the unmodified model (the model's own payload, inertia scale 1).

# %%
if df["variant"].nunique() > 1:
    keep = df["payload_kg"].isna() & (df["inertia_scale"] == 1.0)
    if not keep.any():
        raise ValueError("the sweep has no unmodified model variant (payload as modelled, inertia scale 1)")
    df = df[keep]
    print(f"kept the unmodified model variant: {len(df)} rows")

# %% [markdown]
# ## Metrics per singularity type
#
# Tracking error: the mean position error [mm] and mean orientation error [deg] over the path.
# Violation: the peak ratio `max(qd_ratio_max, qdd_ratio_max)` (eq. (3) holds when <= 1) and the
# time spent outside the limits [s]. The built-in paths are their own type; a random crossing
# takes the kind it was drawn as. Per gain set and type, errors are averaged and violations taken
# at their worst over the type's paths.
#
# A diverged row has no meaningful error: it is left out of every aggregate and counted, and a
# gain set that diverged on any path of a type is left off that type's frontier.

# %%
ERRORS = {"pos_err_mean_mm": "mean position error [mm]", "rot_err_mean_deg": "mean orientation error [deg]"}
VIOLATIONS = {"peak_ratio": "peak |qd|/qd_max, |qdd|/qdd_max", "time_outside_s": "time outside eq. (3) [s]"}
METRICS = [*ERRORS, *VIOLATIONS]


def path_kinds(names, cfg) -> dict[str, str]:
    """Singularity kind of each trajectory name: built-in names are kinds; random crossings as drawn."""
    kinds = {n: n for n in ("wrist", "elbow", "shoulder")}
    if cfg is not None and cfg.trajectories.random_n:
        spec, st = cfg.trajectories, cfg.study
        specs = random_singular_specs(spec.random_seed, spec.random_n, st.duration, st.dt)
        kinds.update({f"random-{spec.random_seed}-{i}": s.kind for i, s in enumerate(specs)})
    return {n: kinds.get(n, "random" if n.startswith("random-") else "other") for n in names}


def with_kinds(rows: pd.DataFrame, kinds: dict[str, str]) -> pd.DataFrame:
    rows = rows.assign(kind=rows["trajectory"].map(kinds), diverged=rows["diverged"].astype(bool))
    return rows.assign(peak_ratio=np.maximum(rows["qd_ratio_max"], rows["qdd_ratio_max"]))


def aggregate(rows: pd.DataFrame, by=("gain_set", "kind")) -> pd.DataFrame:
    """Per group: n_rows, n_diverged, the design parameters, mean errors and worst violations
    over the rows that did not diverge (NaN when all diverged)."""
    by = list(by)
    groups = rows.groupby(by, sort=True)
    res = pd.DataFrame({"n_rows": groups.size(), "n_diverged": groups["diverged"].sum().astype(int)})
    params = [p for p in PARAMS if p in rows.columns]
    if params:
        res = res.join(groups[params].first())
    ok = rows[~rows["diverged"]].groupby(by, sort=True)
    res = res.join(ok[list(ERRORS)].mean()).join(ok[list(VIOLATIONS)].max())
    return res.reset_index()


_toy = pd.DataFrame({"gain_set": [0, 0], "kind": ["wrist", "wrist"], "diverged": [False, True],
                     **{m: [1.0, 1e9] for m in METRICS}})
assert aggregate(_toy)[["n_diverged", *METRICS]].values.tolist() == [[1, 1.0, 1.0, 1.0, 1.0]]

KINDS = path_kinds(df["trajectory"].unique(), cfg)
rows = with_kinds(df, KINDS)
agg = aggregate(rows)
TYPES = [k for k in ("wrist", "elbow", "shoulder", "random", "other") if k in set(agg["kind"])]
counts = rows.groupby("kind").agg(paths=("trajectory", "nunique"), rows=("diverged", "size"),
                                  diverged=("diverged", "sum")).loc[TYPES]
counts["gain sets with a diverged row"] = agg[agg["n_diverged"] > 0].groupby("kind").size()
print(counts.fillna(0).astype(int).to_string())
print(f"diverged rows in all: {int(rows['diverged'].sum())} of {len(rows)} (excluded from every aggregate)")

# %% [markdown]
# ## Reference points: the paper's gains and the tuned gains
#
# Both are simulated here on the sweep's own trajectories with its controller mode and limits,
# and aggregated like the sweep's rows. As a check of that, the sweep's gain set 0 is run again
# beside them and must reproduce its rows.

# %%
@functools.partial(jax.jit, static_argnames="control")
def point_metrics(nominal, real, gains: Gains, trajs, limits, control):
    """Metrics (G, N) of each gain set (leading axis G) on each stacked trajectory (leading axis N)."""
    T = trajs.t.shape[1]
    one = lambda g, tr: simulate(nominal, g, tr, control, limits, real=real, decimation=T)[0]
    return jax.vmap(lambda g: jax.vmap(lambda tr: one(g, tr))(trajs))(gains)


def row_gains(row) -> Gains:
    """The resolved gains of one sweep row (its gain_* columns)."""
    vec = lambda k: np.array([row[f"gain_{k}_{j}"] for j in range(1, 7)])
    return Gains(K=vec("K"), D=vec("D"), b0=np.asarray(row["gain_b0"]), a=np.asarray(row["gain_a"]),
                 f_cut=np.asarray(row["gain_f_cut"]), Ka=vec("Ka"), Kp=vec("Kp"), Ki=vec("Ki"))


def evaluate_points(cfg, points: dict[str, Gains], trajs) -> pd.DataFrame:
    """One row per (point, trajectory): the sweep's scalar metric columns, 'point' naming the gains."""
    st = cfg.study
    dtype = np.dtype(st.dtype)
    nominal = load_robot(st.nominal_model or NOMINAL_MODEL, dtype=dtype)
    real = load_robot(st.real_model or REAL_MODEL, dtype=dtype) if st.nric else None
    stacked = jax.tree_util.tree_map(jnp.asarray, stack_trajectories(trajs, st.dt, dtype))
    limits = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), cfg.limits.limits())
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v, dtype) for v in x]),
                                   *points.values())
    met = jax.device_get(point_metrics(nominal, real, batch, stacked, limits, st.controller()))
    scalars = {k: np.asarray(v) for k, v in met._asdict().items() if np.ndim(v) == 2}  # (G, N)
    return pd.DataFrame([{"point": label, "trajectory": name, **{k: v[i, j] for k, v in scalars.items()},
                          **{k: float(getattr(points[label], k)) for k in ("f_cut", "b0", "a")}}
                         for i, label in enumerate(points) for j, name in enumerate(trajs)])


# %% [markdown]
# The points: the paper's (the sweep's base gains with f_cut, b0, a of section VI), the tuned
# gains if a file is found, and the sweep's first gain set as the check.

# %%
points = {}
if cfg is None:
    print("note: reference points skipped: the sweep's config is not known")
else:
    st = cfg.study
    impedance = st.controller().impedance
    base = cfg.base.gains(st.dt, impedance)
    points["paper"] = base.replace(f_cut=np.asarray(F_CUT_DEFAULT), b0=np.asarray(50.0), a=np.asarray(1 / 25))
    same = all(np.allclose(getattr(base, k), getattr(paper(st.dt), k), rtol=1e-5)
               for k in ("K", "D", "Ka", "Kp", "Ki"))
    print(f"the sweep's fixed gains {'are' if same else 'are NOT'} those of eqs. (23), (25)")
    tuned_path = first_existing(TUNED_GAINS, "studies/results/tuned_gains.json", "out/tune/gains.json")
    if tuned_path is not None:
        points["tuned"] = gains_from_json(tuned_path, st.dt, impedance)
        print(f"tuned gains from {tuned_path}")
    else:
        print(f"note: no tuned gains file ({TUNED_GAINS or 'studies/results/tuned_gains.json'}); the tuned "
              "point is skipped (write one with `fdc-jax tune studies/configs/tune.toml`)")
    G0 = int(df["gain_set"].min())
    swept0 = rows[rows["gain_set"] == G0].set_index("trajectory")
    points["check"] = row_gains(swept0.iloc[0])
for label, g in points.items():
    print(f"{label:>6}: f_cut = {float(g.f_cut):8.2f} N, b0 = {float(g.b0):7.2f} N m s/rad, "
          f"a = {float(g.a):.4f} m^3")

# %%
ref_agg = pd.DataFrame(columns=["point", "kind", "n_diverged", *METRICS])
if points:
    if trajs is None:
        trajs = load_trajectories(cfg.trajectories, st.dt, st.duration)
    t0 = time.perf_counter()
    ref_rows = with_kinds(evaluate_points(cfg, points, trajs), KINDS)
    print(f"{len(points)} gain sets x {len(trajs)} paths in {time.perf_counter() - t0:.1f} s")

    check = ref_rows[ref_rows["point"] == "check"].set_index("trajectory")
    swept = swept0.loc[check.index]
    rel = [(check[m] - swept[m]).abs() / swept[m].abs().clip(lower=1e-12) for m in METRICS]
    diff, tol = float(pd.concat(rel).max()), (1e-6 if st.dtype == "float64" else 1e-2)
    print(f"gain set {G0} re-run: largest relative difference from its sweep rows {diff:.1e}"
          + ("" if diff <= tol else f", above {tol:g}: the sweep ran on {swept0['device'].iloc[0]}, "
                                    f"the re-run on {device_label()}"))
    ref_agg = aggregate(ref_rows[ref_rows["point"] != "check"], by=("point", "kind"))
print(ref_agg[["point", "kind", "n_diverged", *METRICS]].round(4).to_string(index=False))

# %% [markdown]
# ## The Pareto frontier
#
# A gain set is on the frontier of (error, violation) when no other gain set is at least as good
# in both and better in one. The helper sorts by error and keeps each point that lowers the best
# violation seen so far (`fdc_jax.studies.frontier.pareto_front`); this cell checks it against the
# definition.

# %%
from fdc_jax.studies.frontier import pareto_front  # noqa: E402

_x, _y = np.random.default_rng(0).random((2, 200))
_dominated = [np.any((_x <= _x[i]) & (_y <= _y[i]) & ((_x < _x[i]) | (_y < _y[i]))) for i in range(len(_x))]
assert np.array_equal(pareto_front(_x, _y), ~np.array(_dominated))

# %%
def frontier(agg: pd.DataFrame, kind: str, err: str, viol: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(candidates, front) of one type: gain sets that never diverged there, and the non-dominated ones."""
    cand = agg[(agg["kind"] == kind) & (agg["n_diverged"] == 0)].dropna(subset=[err, viol])
    front = cand[pareto_front(cand[err], cand[viol])].sort_values(err)
    return cand, front


MARKERS = {"paper": dict(marker="*", s=260, c="tab:red", label=f"paper (f_cut = {F_CUT_DEFAULT:g} N)"),
           "tuned": dict(marker="D", s=110, c="tab:green", label="tuned")}
REF_LINES = {"paper": dict(color="k", ls="--"), "tuned": dict(color="0.5", ls=":")}  # partial dependence


def log_y(ax):
    """A logarithmic y axis with plain tick labels at 1, 2, 5 x 10^k."""
    def label(v, _):
        mantissa = v / 10 ** np.floor(np.log10(v))
        return f"{v:g}" if np.isclose(mantissa, [1, 2, 5]).any() else ""
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(mticker.FuncFormatter(label))
    ax.yaxis.set_minor_formatter(mticker.FuncFormatter(label))


def plot_frontiers(err: str, viol: str):
    fig, axes = plt.subplots(1, len(TYPES), figsize=(4.6 * len(TYPES), 4.2), squeeze=False)
    fc = agg["f_cut"] if "f_cut" in agg else None
    norm = plt.matplotlib.colors.LogNorm(fc.min(), fc.max()) if fc is not None else None
    for ax, kind in zip(axes[0], TYPES):
        cand, front = frontier(agg, kind, err, viol)
        color = dict(c=cand["f_cut"], norm=norm, cmap="viridis") if fc is not None else dict(c="0.4")
        sc = ax.scatter(cand[err], cand[viol], s=18, alpha=0.7, **color)
        ax.step(front[err], front[viol], where="post", color="k", lw=1.2, label="Pareto front")
        for label, style in MARKERS.items():
            p = ref_agg[(ref_agg["point"] == label) & (ref_agg["kind"] == kind)]
            if len(p) and not p[[err, viol]].isna().any(axis=None):
                ax.scatter(p[err], p[viol], edgecolors="k", zorder=5, **style)
            elif len(p):
                ax.text(0.02, 0.02, f"{label}: diverged", transform=ax.transAxes, color=style["c"])
        if viol == "peak_ratio":
            ax.axhline(1.0, color="red", ls=":", lw=1.2, label="limit of eq. (3)")
            log_y(ax)
        n_div = int((agg[agg["kind"] == kind]["n_diverged"] > 0).sum())
        ax.set_title(f"{kind}: {len(cand)} gain sets" + (f", {n_div} left out (diverged)" if n_div else ""))
        ax.set_xlabel(ERRORS[err])
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel(VIOLATIONS[viol])
    axes[0, 0].legend(fontsize=8, loc="upper right")
    if fc is not None:
        fig.colorbar(sc, ax=axes[0].tolist(), label="f_cut [N]", pad=0.01)
    fig.suptitle(f"{ERRORS[err]} against {VIOLATIONS[viol]}", y=1.02)
    plt.show()


plot_frontiers("pos_err_mean_mm", "peak_ratio")

# %%
plot_frontiers("rot_err_mean_deg", "time_outside_s")

# %% [markdown]
# The gain sets on the position / peak-ratio frontier of each type, and the most accurate one
# that keeps eq. (3) (peak ratio <= 1), if any.

# %%
for kind in TYPES:
    cand, front = frontier(agg, kind, "pos_err_mean_mm", "peak_ratio")
    print(f"--- {kind}: {len(front)} of {len(cand)} gain sets on the frontier")
    print(front[["gain_set", *PARAMS, *METRICS]].round(4).to_string(index=False))
    feasible = cand[cand["peak_ratio"] <= 1.0]
    if len(feasible):
        best = feasible.loc[feasible["pos_err_mean_mm"].idxmin()]
        print("most accurate within the limits:", ", ".join(f"{p} = {best[p]:.4g}" for p in PARAMS),
              f"-> {best['pos_err_mean_mm']:.3f} mm, peak ratio {best['peak_ratio']:.3f}")
    else:
        print("no gain set keeps eq. (3) on every path of this type")

# %% [markdown]
# ## Sensitivity
#
# Spearman rank correlation of each varied gain with each metric, per type, over the gain sets
# that did not diverge on that type. Ranks make it independent of the axis scale; +1 means the
# metric rises monotonically with the gain.

# %%
def rank_correlations(agg: pd.DataFrame) -> pd.DataFrame:
    """Spearman rho (type, parameter) x metric over the gain sets that never diverged on the type."""
    out = {}
    for kind in TYPES:
        sub = agg[(agg["kind"] == kind) & (agg["n_diverged"] == 0)]
        out[kind] = sub[PARAMS + METRICS].corr(method="spearman").loc[PARAMS, METRICS]
    return pd.concat(out, names=["kind", "parameter"])


rho = rank_correlations(agg)
print(rho.round(2).to_string())

fig, axes = plt.subplots(1, len(TYPES), figsize=(3.9 * len(TYPES), 0.9 + 0.55 * len(PARAMS)),
                         squeeze=False)
for ax, kind in zip(axes[0], TYPES):
    m = rho.loc[kind].to_numpy(dtype=float)
    im = ax.imshow(m, cmap="RdBu_r", vmin=-1, vmax=1)
    for (i, j), v in np.ndenumerate(m):
        ax.text(j, i, f"{v:+.2f}", ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(METRICS)), METRICS, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(PARAMS)), PARAMS)
    ax.set_title(kind)
fig.colorbar(im, ax=axes[0].tolist(), label="Spearman rho", pad=0.01)
plt.show()

# %% [markdown]
# Partial dependence: the median of each metric over the gain sets in quantile bins of one gain
# (the other gains vary freely within each bin), one line per type.

# %%
n_sets = agg["gain_set"].nunique()
n_bins = int(np.clip(n_sets // 4, 3, 8))
fig, axes = plt.subplots(len(METRICS), len(PARAMS), figsize=(4.2 * len(PARAMS), 2.6 * len(METRICS)),
                         squeeze=False, sharex="col")
for j, p in enumerate(PARAMS):
    for kind in TYPES:
        sub = agg[(agg["kind"] == kind) & (agg["n_diverged"] == 0)]
        if len(sub) < n_bins:
            continue
        bins = pd.qcut(sub[p], q=n_bins, duplicates="drop")
        med = sub.groupby(bins, observed=True)[[p, *METRICS]].median()
        for i, m in enumerate(METRICS):
            axes[i, j].plot(med[p], med[m], "o-", ms=3, label=kind)
    for i, m in enumerate(METRICS):
        ax = axes[i, j]
        if p in LOG_AXES:
            ax.set_xscale("log")
        if m == "peak_ratio":
            ax.axhline(1.0, color="red", ls=":", lw=1)
            log_y(ax)
        for label, style in REF_LINES.items():
            r = ref_agg[ref_agg["point"] == label]
            if len(r) and p in r:
                ax.axvline(r[p].iloc[0], lw=1.0, **style)
        ax.grid(alpha=0.3)
        if j == 0:
            ax.set_ylabel(m, fontsize=8)
    axes[-1, j].set_xlabel(p)
axes[0, 0].legend(fontsize=8)
fig.suptitle(f"partial dependence: medians in {n_bins} quantile bins of {n_sets} gain sets "
             "(dashed: the paper's point, dotted: the tuned one)", y=1.0)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The front, measured
#
# `fdc_jax.measure_front` (the figures `fdc-jax frontier` writes) over all the paths together:
# the Pareto set of (mean RMS position error, worst peak ratio), feasible and infeasible sets told
# apart, its hypervolume against the default reference point (the front's nadir + 10 % of its range
# per objective), and the hypervolume of its feasible sets alone. The hypervolume and the reference
# rule are our additions, not the paper's.

# %%
from fdc_jax.studies.front_report import measure_front

report = measure_front(df)
print(f"measured front: {len(report.front)} of {report.n_sets} gain sets "
      f"({int(report.front['feasible'].sum())} feasible), hypervolume {report.hypervolume:.4g} "
      f"(feasible sets {report.hypervolume_feasible:.4g}) against the reference point "
      f"{tuple(round(x, 4) for x in report.ref)}")
report.front.head(10)

# %%
print(f"notebook ran in {time.perf_counter() - T_START:.1f} s")
