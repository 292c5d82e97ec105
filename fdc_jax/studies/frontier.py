"""The trade-off frontier of a sweep: tracking error against the peak joint-rate ratio of eq. (3).

Works on the per-gain-set summary of `fdc_jax.studies.sweep.summarize` (one row per gain set, the
means and maxima of each metric over the paths), so a frontier too large to keep row by row (the
10,240 x 32 x 6 s GPU sweep) is charted from its summary alone.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from fdc_jax.sim.metrics import peak_ratio
from fdc_jax.studies.pareto import nondominated

ERROR = "pos_err_rms_mm_mean"  # mean over the paths of the RMS position error [mm]
PEAK = "peak_ratio_max"  # the worst peak |qdot| or |qddot| ratio over the paths (eq. 3 holds at <= 1)


def pareto_front(x, y) -> np.ndarray:
    """Mask of the non-dominated points of (x, y), both minimised (of equal points, one is kept)."""
    return nondominated(np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)]))


def with_peak(summary: pd.DataFrame) -> pd.DataFrame:
    """The summary with `PEAK`, the larger of the worst qdot and qddot peak ratios."""
    out = summary.copy()
    out[PEAK] = peak_ratio(out["qd_ratio_max_max"], out["qdd_ratio_max_max"])
    return out


def front(summary: pd.DataFrame, err: str = ERROR, viol: str = PEAK) -> pd.DataFrame:
    """The non-dominated gain sets of (err, viol) among those with no diverged path, by error."""
    s = with_peak(summary)
    cand = s[(s["n_diverged"] == 0)].dropna(subset=[err, viol])
    return cand[pareto_front(cand[err], cand[viol])].sort_values(err)


def nearest(summary: pd.DataFrame, point: dict[str, float], log=("f_cut", "a")) -> pd.Series:
    """The gain set nearest `point` in the design's unit box (log axes for `log`)."""
    d = np.zeros(len(summary))
    for k, v in point.items():
        col = np.log(summary[k]) if k in log else summary[k]
        ref = np.log(v) if k in log else v
        d += ((col - ref) / (col.max() - col.min())) ** 2
    return with_peak(summary).iloc[int(np.argmin(d.to_numpy()))]


def headline(summary: pd.DataFrame, point: dict[str, float]) -> dict:
    """The figures a reader needs: sets, diverged, feasible, the most accurate feasible set, the
    set nearest `point` (the paper's gains), and the rank correlations of each gain with the error
    and the worst peak ratio."""
    s = with_peak(summary)
    feas = s[s["feasible"].astype(bool)]
    best = feas.nsmallest(1, ERROR)
    near = nearest(s, point)
    rho = {f"{k}_vs_{m}": float(stats.spearmanr(s[k], s[m], nan_policy="omit").statistic)
           for k in point for m in (ERROR, PEAK)}
    pick = lambda r: {"f_cut": float(r["f_cut"]), "b0": float(r["b0"]), "a": float(r["a"]),
                      "err_mm": float(r[ERROR]), "peak_ratio": float(r[PEAK]), "feasible": bool(r["feasible"])}
    return {"gain_sets": len(s), "paths_per_set": int(s["n_rows"].max()),
            "sets_with_a_diverged_path": int((s["n_diverged"] > 0).sum()),
            "feasible_sets": len(feas), "most_accurate_feasible": pick(best.iloc[0]) if len(best) else None,
            "nearest_to_point": pick(near), "front_size": len(front(s)), "spearman": rho,
            "err_mm_range": [float(s[ERROR].min()), float(s[ERROR].max())]}


def plot(summary: pd.DataFrame, point_row: pd.Series | None = None, title: str = ""):
    """Every gain set's (error, worst peak ratio), coloured by f_cut, its front, the limit of eq. (3)."""
    import matplotlib.pyplot as plt
    s = with_peak(summary)
    f = front(s)
    fig, ax = plt.subplots(figsize=(7.2, 4.8))
    sc = ax.scatter(s[ERROR], s[PEAK], c=s["f_cut"], s=4, alpha=0.5, cmap="viridis",
                    norm=plt.matplotlib.colors.LogNorm(s["f_cut"].min(), s["f_cut"].max()), rasterized=True)
    fig.colorbar(sc, ax=ax, label="f_cut [N]")
    ax.step(f[ERROR], f[PEAK], where="post", color="k", lw=1.2, label=f"Pareto front ({len(f)} sets)")
    ax.axhline(1.0, color="tab:red", ls="--", lw=1, label="eq. (3): peak ratio 1")
    if point_row is not None:
        ax.scatter([point_row[ERROR]], [point_row[PEAK]], marker="*", s=260, c="tab:red", edgecolors="k",
                   label=f"nearest the paper's gains (f_cut {point_row['f_cut']:.0f} N)", zorder=5)
    ax.set_yscale("log")
    ax.set_xlabel("mean RMS position error over the paths [mm]")
    ax.set_ylabel("worst peak |qdot| or |qddot| ratio")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig
