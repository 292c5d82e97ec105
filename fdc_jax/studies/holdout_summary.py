"""The held-out judgement's results table: per candidate and limit scale, the fraction of paths inside
the limits of eq. (3) and the mean RMS error per singularity kind and payload band, the peaks, and
how much the acceleration governor acted (studies/holdout.py's results.csv)."""

from __future__ import annotations

from fdc_jax.sim.trajectories import KINDS


def summarize(df, paper_name: str):
    """Per candidate and scale: inside fraction and mean RMS error per type and payload band."""
    import pandas as pd
    from fdc_jax.studies.designs import payload_bands
    out = []
    for (scale, name), g in df.groupby(["scale", "candidate"], sort=False):
        held = g[g.kind != "nonsingular"]
        ok = ~held.diverged
        r = {"scale": scale, "candidate": name, "paths": len(held), "diverged": int(held.diverged.sum()),
             "inside_all": float(held.inside.mean()), "err_mm_all": float(held.pos_err_rms_mm[ok].mean())}
        for k in KINDS:
            h = held[held.kind == k]
            r[f"inside_{k}"] = float(h.inside.mean())
            r[f"err_mm_{k}"] = float(h.pos_err_rms_mm[~h.diverged].mean())
        r.update(payload_bands(held.payload_kg.to_numpy(), held.inside.to_numpy(), (0.0, 3.0)))
        ns = g[g.kind == "nonsingular"].iloc[0]
        r["nonsingular_err_mm"] = float(ns.pos_err_rms_mm)
        r["nonsingular_inside"] = bool(ns.inside)
        r["peak_qd_ratio"] = float(held.qd_ratio_max.max())
        r["peak_qdd_ratio"] = float(held.qdd_ratio_max.max())
        gov = held["governed_time_s"] if "governed_time_s" in held else None
        known = gov is not None and bool(gov.notna().all())  # rows of an earlier run lack it: NaN, not 0
        r["governed_paths"] = float((gov > 0).mean()) if known else float("nan")  # the governor acted at all
        r["governed_s_mean"] = float(gov.mean()) if known else float("nan")  # [s] per path
        out.append(r)
    s = pd.DataFrame(out)
    for scale in s.scale.unique():
        ref = s[(s.scale == scale) & (s.candidate == paper_name)].nonsingular_err_mm
        if len(ref):
            s.loc[s.scale == scale, "nonsingular_err_vs_paper"] = s.loc[s.scale == scale, "nonsingular_err_mm"] / ref.iloc[0]
    return s
