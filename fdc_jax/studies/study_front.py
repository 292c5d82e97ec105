"""The one-command study's sweep as a measured front (`fdc_jax.studies.front_report.measure_front`).

    study_table(sweep, refine) -> per-path rows in `run_sweep`'s columns
    study_front(sweep, refine, chosen_row) -> (table, FrontReport, dict for study.json)

The rows are what the study judged and recorded (stages/sweep.json, stages/refine.json): every
sweep design row on every training path (gain_set = the design row; row 0 is the derived gains),
and, where a refinement ran, the one fraction of its step it kept, as gain_set = n_sweep + 1
(the refinement records that row alone, so only it enters the table). The objectives are
`front_report.DEFAULT_OBJECTIVES` and the reference point its rule (`front_report.REF_RULE`),
so `fdc-jax frontier` on the same rows gives the same figures. Nothing here depends on wall
time: a resumed study measures the same front.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from fdc_jax.studies.front_report import FrontReport, measure_front
from fdc_jax.studies.judge import PARAMS

METRICS = ("pos_err_rms_mm", "rot_err_rms_deg", "qd_ratio_max", "qdd_ratio_max", "diverged")


def _gain_columns(theta: np.ndarray) -> dict:
    th = np.atleast_2d(np.asarray(theta, float))
    cols = {k: np.exp(th[:, i]) for i, k in enumerate(PARAMS)}
    cols["k_scale"] = np.exp(th[:, len(PARAMS)]) if th.shape[1] > len(PARAMS) else np.ones(len(th))
    return cols


def _rows(theta, metrics: dict, first_set: int) -> pd.DataFrame:
    """One row per (gain set, path) of recorded metrics (N, paths) (None: NaN)."""
    arr = {k: np.asarray([[np.nan if v is None else v for v in r] for r in metrics[k]], float) for k in METRICS}
    n, p = arr["diverged"].shape
    gains = _gain_columns(theta)
    df = pd.DataFrame({"gain_set": np.repeat(np.arange(first_set, first_set + n), p),
                       "trajectory_id": np.tile(np.arange(p), n),
                       **{k: np.repeat(v, p) for k, v in gains.items()},
                       **{k: arr[k].reshape(-1) for k in METRICS if k != "diverged"},
                       "diverged": arr["diverged"].reshape(-1).astype(bool)})
    return df


def study_table(sweep: dict, refine: dict | None = None) -> pd.DataFrame:
    """The study's judged rows: the sweep's, then the refinement's kept row (if it ran)."""
    parts = [_rows(sweep["theta"], sweep["metrics"], 0)]
    if refine is not None:
        parts.append(_rows([refine["theta"]], refine["metrics"], len(sweep["theta"])))
    return pd.concat(parts, ignore_index=True)


def chosen_on_front(report: FrontReport, point) -> dict:
    """Where `point` (its objective values) stands against the front: on it (equal to a front
    point at 1e-12 relative), or the number of front points that dominate it (weakly better in
    every objective, strictly in one)."""
    F = report.points()
    x = np.asarray(point, float)
    same = np.all(np.isclose(F, x[None], rtol=1e-12, atol=0.0), axis=1)
    dom = np.all(F <= x[None], axis=1) & np.any(F < x[None], axis=1)
    return {"on_front": bool(same.any()), "dominated_by": int(dom.sum())}


def study_front(sweep: dict, refine: dict | None, chosen_set: int):
    """(table, FrontReport, record): the front of `study_table` and what study.json holds of it
    (`FrontReport.to_dict`, the chosen gain set, its objectives and its place against the front)."""
    from fdc_jax.studies.front_report import per_gain_set
    table = study_table(sweep, refine)
    report = measure_front(table)
    s = per_gain_set(table).set_index("gain_set")
    point = [float(s.loc[chosen_set, c]) for c in report.columns]
    record = {**report.to_dict(),
              "rows": "gain_set: the sweep's design row (0: the derived gains); "
                      f"{len(sweep['theta'])}: the refinement's kept row, where it ran",
              "chosen": {"gain_set": int(chosen_set), **dict(zip(report.objectives, point)),
                         **chosen_on_front(report, point)}}
    return table, report, record
