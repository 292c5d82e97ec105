"""The tails of the per-path peak ratios of gain sets (`studies/peak_tails.py`): quantiles, tail means and
fractions beyond the limits, the gain sets of compare_tuners picks files, and their judging recorded stage
by stage (ours: a study of where the held-out peaks lie beyond the training ones)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fdc_jax.sim.metrics import cvar, peak_ratio
from fdc_jax.studies.judge import PARAMS

QUANTILES = (0.5, 0.9, 0.95, 0.99, 1.0)
CVARS = (0.1, 0.5)  # alpha of the tail means reported (fdc_jax.sim.metrics.cvar: the objective's tail term)


def peak_rows(ratios: np.ndarray, threshold: float) -> dict:
    """Quantiles of the per-path peak ratios (n,) (each one a path's ratio: the inverted CDF, so a
    diverged path's inf stays inf), their tail means CVaR_alpha for alpha in CVARS, and the
    fractions above 1 and above `threshold`."""
    r = np.asarray(ratios, float)
    row = {f"q{int(round(100 * q))}": float(np.quantile(r, q, method="inverted_cdf")) for q in QUANTILES}
    row.update({f"cvar{int(round(100 * a))}": float(cvar(r, a)) for a in CVARS})
    row.update(above_1=float(np.mean(r > 1.0)), above_threshold=float(np.mean(r > threshold)))
    return row


def gain_sets(picks_files: list[tuple[str, Path]]) -> dict[str, dict[str, dict]]:
    """scale -> name -> {f_cut, b0, a} from (label, compare_tuners picks.json) pairs: each method's
    pick named "LABEL METHOD" (or METHOD for an empty label). A name or a gain set met before keeps
    its first name, so one set is judged once."""
    sets: dict[str, dict[str, dict]] = {}
    for label, path in picks_files:
        for scale, methods in json.loads(Path(path).read_text())["picks"].items():
            named = sets.setdefault(scale, {})
            for name, g in methods.items():
                g = {k: float(g[k]) for k in PARAMS}
                name = f"{label} {name}" if label else name
                if name not in named and g not in named.values():
                    named[name] = g
    return sets


def judged_tails(ev, named: dict[str, dict], sets_of: dict, scale, threshold: float, stages) -> list[dict]:
    """`peak_rows` of every gain set of `named` ({name: {f_cut, b0, a}}) on every path set of `sets_of`
    ({set name: paths}) under the evaluator `ev` (`fdc_jax.studies.judge.Judge`), at limit scale `scale`.
    Each path set's ratios are recorded in `stages` (`fdc_jax.studies.stages.Stages`) as it ends and taken
    from it where recorded before (a resume); a diverged path's ratio is inf."""
    theta, rows = np.log([[g[k] for k in PARAMS] for g in named.values()]), []
    for set_name, p in sets_of.items():
        if (saved := stages.get(f"{scale} {set_name}")) is None:
            m = ev(theta, p)
            saved = {"r": peak_ratio(np.asarray(m.qd_ratio_max), np.asarray(m.qdd_ratio_max)).tolist(),
                     "diverged": np.asarray(m.diverged).tolist()}
            stages.put(f"{scale} {set_name}", saved)
        r = np.where(saved["diverged"], np.inf, np.asarray(saved["r"], float))  # beyond every limit
        print(f"scale {scale}, {set_name}: {r.shape[0]} gain sets x {r.shape[1]} paths", flush=True)
        for i, (name, g) in enumerate(named.items()):
            rows.append({"scale": scale, "gains": name, **g, "paths": set_name, "n": int(r.shape[1]),
                         **peak_rows(r[i], threshold)})
    return rows
