"""A sweep's trade-off front as a measured object: its Pareto set, hypervolume and IGD+.

`measure_front(table, objectives, ref)` takes a sweep's rows (`fdc_jax.studies.sweep.run_sweep`'s
results) or their per-gain-set summary (`sweep.summarize`) and returns a `FrontReport`: the
non-dominated gain sets of the chosen objectives (each with its gains and whether it is feasible,
eq. (3)), the hypervolume against a declared reference point and, given a reference front, IGD+.
The objectives (`OBJECTIVES`, all minimised, one value per gain set over its paths):

- "error": the mean over the paths of the RMS position error [mm];
- "peak": the worst peak joint-rate ratio over the paths, max(|qdot_i| / qdot_max,i,
  |qddot_i| / qddot_max,i) (eq. (3) holds at <= 1): the default constraint measure, since it
  grades every set, the feasible ones too, by how close they run to the limits;
- "outside": the longest time any path spends outside the limits of eq. (3) [s] (0 on every
  feasible set, so it separates infeasible sets only);
- "governed": the mean time the governor (our addition, `fdc_jax.control.governor`) acts [s].

Default: ("error", "peak"). Sets with a diverged path have no defined objectives and are left
out (counted). Feasible and infeasible sets share one front; `hypervolume_feasible` is that of
the front of the feasible sets alone. The reference point is `ref` when given, else the rule of
`fdc_jax.studies.hypervolume.default_reference` on the front.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from fdc_jax.studies.config import VARIABLES
from fdc_jax.studies.hypervolume import REF_MARGIN, default_reference, hypervolume, igd_plus
from fdc_jax.studies.pareto import nondominated
from fdc_jax.sim.metrics import peak_ratio

OBJECTIVES = {  # name -> (summary column, unit, what it is)
    "error": ("pos_err_rms_mm_mean", "mm", "mean over the paths of the RMS position error"),
    "peak": ("peak_ratio_max", "1", "worst peak |qdot| or |qddot| ratio over the paths (eq. 3 at <= 1)"),
    "outside": ("time_outside_s_max", "s", "longest time a path spends outside the limits of eq. (3)"),
    "governed": ("governed_time_s_mean", "s", "mean time the governor acts (our addition)"),
}
DEFAULT_OBJECTIVES = ("error", "peak")
REF_RULE = (f"nadir + {REF_MARGIN:g} x (nadir - ideal) of the front, per objective "
            f"(an objective with no range: nadir + {REF_MARGIN:g} x max(|nadir|, 1))")


@dataclasses.dataclass(frozen=True)
class FrontReport:
    """The measured front of one table of gain sets."""

    objectives: tuple[str, ...]
    columns: tuple[str, ...]  # the summary column of each objective
    ref: tuple[float, ...]  # the reference point, one value per objective
    ref_rule: str  # how `ref` was chosen
    hypervolume: float  # of the whole front against ref
    hypervolume_feasible: float  # of the front of the feasible sets alone against ref
    front: pd.DataFrame  # the non-dominated sets, by the first objective: gains, objectives, feasible
    n_sets: int  # gain sets in the table
    n_diverged_sets: int  # sets with a diverged path (left out)
    n_feasible_sets: int
    igd_plus: float | None = None  # against the reference front, if one was given

    def points(self) -> np.ndarray:
        """The front's objective values, (m, d)."""
        return self.front[list(self.columns)].to_numpy(float)

    def to_dict(self) -> dict:
        """Everything, JSON-ready (the front's rows as records)."""
        d = {k: getattr(self, k) for k in ("objectives", "columns", "ref", "ref_rule", "hypervolume",
                                           "hypervolume_feasible", "n_sets", "n_diverged_sets",
                                           "n_feasible_sets", "igd_plus")}
        d["objective_units"] = {o: OBJECTIVES[o][1] for o in self.objectives}
        d["objective_meaning"] = {o: OBJECTIVES[o][2] for o in self.objectives}
        d["front_size"] = len(self.front)
        d["front_feasible"] = int(self.front["feasible"].sum())
        d["front"] = [{k: (bool(v) if k == "feasible" else int(v) if k == "gain_set" else float(v))
                       for k, v in r.items()} for r in self.front.to_dict("records")]
        return d


def parse_objectives(names) -> tuple[str, ...]:
    """Objective names (a comma-separated string or a sequence) checked against `OBJECTIVES`."""
    names = tuple(n.strip() for n in (names.split(",") if isinstance(names, str) else names))
    bad = [n for n in names if n not in OBJECTIVES]
    if bad or not 2 <= len(names) <= 3 or len(set(names)) != len(names):
        raise ValueError(f"objectives must be 2 or 3 distinct names of {', '.join(OBJECTIVES)}, "
                         f"got {','.join(names)}")
    return names


def per_gain_set(table: pd.DataFrame) -> pd.DataFrame:
    """The per-gain-set summary (rows are summarised first) with the "peak" column added."""
    if "n_diverged" not in table.columns:
        from fdc_jax.studies.sweep import summarize  # same layer; imported late, it pulls in JAX
        table = summarize(table)
    s = table.copy()
    if "peak_ratio_max" not in s.columns:
        s["peak_ratio_max"] = peak_ratio(s["qd_ratio_max_max"], s["qdd_ratio_max_max"])
    return s


def measure_front(table: pd.DataFrame, objectives=DEFAULT_OBJECTIVES, ref=None,
                  reference_front=None) -> FrontReport:
    """The `FrontReport` of a sweep's rows or summary.

    Args:
      table: `run_sweep`'s rows, or `summarize`'s per-gain-set summary.
      objectives: 2 or 3 names of `OBJECTIVES` (minimised), or a comma-separated string.
      ref: the reference point (one value per objective), or None for the default rule (`REF_RULE`).
      reference_front: (m, d) points of a reference front in the same objectives, for IGD+.

    Returns:
      The FrontReport.
    """
    objectives = parse_objectives(objectives)
    s = per_gain_set(table)
    cols = tuple(OBJECTIVES[o][0] for o in objectives)
    for o, c in zip(objectives, cols):
        if c not in s.columns:
            raise ValueError(f"objective '{o}' needs column {c}, which the table lacks (an older sweep, or no sweep's)")
    if "feasible" not in s.columns:
        raise ValueError("table has no column feasible (not a sweep's results or summary)")
    cand = s[(s["n_diverged"] == 0)].dropna(subset=list(cols))
    F = cand[list(cols)].to_numpy(float)
    if not len(F):
        raise ValueError("no gain set without a diverged path: nothing to measure")
    mask = nondominated(F)
    front = cand[mask]
    if ref is None:
        ref_arr, rule = default_reference(F), REF_RULE
    else:
        ref_arr, rule = np.asarray(ref, dtype=float).reshape(-1), "given"
    feas = cand["feasible"].astype(bool).to_numpy()
    hv = hypervolume(F[mask], ref_arr)
    hv_feas = hypervolume(F[feas], ref_arr) if feas.any() else 0.0
    gains = [c for c in VARIABLES if c in front.columns]
    keep = [c for c in ("gain_set", *gains) if c in front.columns] + list(cols) + ["feasible"]
    front = front[keep].sort_values(list(cols)).reset_index(drop=True)
    front["feasible"] = front["feasible"].astype(bool)
    igd = None if reference_front is None else igd_plus(front[list(cols)].to_numpy(float), reference_front)
    return FrontReport(objectives=objectives, columns=cols, ref=tuple(float(x) for x in ref_arr), ref_rule=rule,
                       hypervolume=hv, hypervolume_feasible=hv_feas, front=front, n_sets=len(s),
                       n_diverged_sets=int((s["n_diverged"] > 0).sum()), n_feasible_sets=int(feas.sum()),
                       igd_plus=igd)


def write_front(out_dir, report: FrontReport, sweep: str, reference_front: str | None = None):
    """OUT_DIR/front.json: `report.to_dict()` after the source of its rows (`sweep`) and, where
    IGD+ was taken, the reference front's file; the format of `fdc-jax frontier`. Returns the path."""
    from pathlib import Path
    from fdc_jax.common.files import write_json
    result = {"sweep": str(sweep), **report.to_dict()}
    if reference_front:
        result["reference_front"] = str(reference_front)
    path = Path(out_dir) / "front.json"
    write_json(path, result)
    return path


def plot_front(table: pd.DataFrame, report: FrontReport, title: str = ""):
    """Every gain set in the first two objectives, the front (feasible and infeasible told apart)
    and the reference point; a third objective colours the front."""
    from matplotlib.figure import Figure
    s = per_gain_set(table)
    s = s[s["n_diverged"] == 0]
    x, y = report.columns[:2]
    fig = Figure(figsize=(7.2, 4.8))
    ax = fig.add_subplot()
    ax.scatter(s[x], s[y], s=4, c="0.75", rasterized=True, label=f"gain sets ({len(s)})")
    f = report.front
    c = f[report.columns[2]] if len(report.columns) > 2 else None
    for feas, marker, name in ((True, "o", "front, feasible"), (False, "x", "front, infeasible")):
        sel = f["feasible"] == feas
        kw = dict(c=c[sel], cmap="viridis") if c is not None else dict(c="k" if feas else "tab:red")
        ax.scatter(f[x][sel], f[y][sel], marker=marker, s=22, label=f"{name} ({int(sel.sum())})", zorder=3, **kw)
    if len(report.columns) == 2:
        ax.step(f[x], f[y], where="post", color="k", lw=0.8)
    ax.scatter([report.ref[0]], [report.ref[1]], marker="s", c="tab:blue", s=40, label="reference point")
    if "peak" in report.objectives[:2]:
        (ax.axhline if report.objectives[1] == "peak" else ax.axvline)(1.0, color="tab:red", ls="--", lw=1,
                                                                       label="eq. (3): peak ratio 1")
    ax.set_xlabel(f"{report.objectives[0]}: {OBJECTIVES[report.objectives[0]][2]} [{OBJECTIVES[report.objectives[0]][1]}]",
                  fontsize=8)
    ax.set_ylabel(f"{report.objectives[1]} [{OBJECTIVES[report.objectives[1]][1]}]")
    if report.objectives[1] == "peak":
        ax.set_yscale("log")
    ax.set_title(title or f"hypervolume {report.hypervolume:.4g} (feasible {report.hypervolume_feasible:.4g})",
                 fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    return fig
