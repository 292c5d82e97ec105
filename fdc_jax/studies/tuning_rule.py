"""`studies/tuning_rule.py`: a tuning rule for the impedance reshaping (b0, a, f_cut): the paper's open problem (section VI).
1. Sweep a Sobol design over f_cut [10, 3000] N (log), b0 [0, 200] N m s/rad, a [0.005, 0.2] m^3
   (log), JD+CFS, nominal plant, on `--train` random singularity crossings (wrist, elbow, shoulder;
   `fdc_jax.sim.trajectories.random_singular`) plus the three Fig. 8 lines.
2. Limits only judge a motion, they do not change it, so one sweep answers every limit: for a limit
   scale s (qd_max and qddot_max of eq. (24) times s), a gain set is feasible when no training row
   diverged and every peak ratio is <= s. For each s, the feasible gain set with the least mean
   RMS position error is the best; the rule is the fit log f_cut* = c0 + c1 log s, with b0 and a
   taken as the medians of the best sets (they vary little).
3. Judge the rule on `--holdout` new random crossings the sweep never saw: the share of held-out
   trajectories kept within s x eq. (24), its tracking error, beside the paper's gains (b0 = 50,
   a = 1/25, f_cut = the library default) at the same limits.

Writes DIR/sweep/ (the Parquet sweep, resumable), DIR/rule.json, DIR/holdout.csv, DIR/rule.png.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SCALES = (0.5, 0.75, 1.0, 1.5, 2.0)


def sweep_config(n: int, n_train: int, duration: float, dtype: str, batch: int, seed: int) -> dict:
    """The study config (`fdc_jax.studies.config_reader`) of step 1's sweep."""
    return {"study": {"name": "tuning_rule", "seed": seed, "mode": "JD+CFS", "duration": duration,
                      "dt": 0.0005, "dtype": dtype},
            "design": {"kind": "sobol", "n": n},
            "vary": {"f_cut": {"range": [10.0, 3000.0], "scale": "log"},
                     "b0": {"range": [0.0, 200.0], "scale": "linear"},
                     "a": {"range": [0.005, 0.2], "scale": "log"}},
            "trajectories": {"builtin": ["wrist", "elbow", "shoulder"], "random": {"n": n_train, "seed": seed + 1}},
            "sweep": {"batch_size": batch}}


def best_per_scale(df, scales=SCALES):
    """For each limit scale: the feasible gain set with the least mean RMS position error."""
    import pandas as pd
    g = df.groupby("gain_set")
    agg = pd.DataFrame({"f_cut": g["f_cut"].first(), "b0": g["b0"].first(), "a": g["a"].first(),
                        "diverged": g["diverged"].any(), "peak": g[["qd_ratio_max", "qdd_ratio_max"]].max().max(axis=1),
                        "err": g["pos_err_rms_mm"].mean(), "rot": g["rot_err_rms_deg"].mean()})
    rows = []
    for s in scales:
        ok = agg[~agg["diverged"] & (agg["peak"] <= s)]
        if ok.empty:
            rows.append({"scale": s, "n_feasible": 0})
            continue
        b = ok.sort_values("err").iloc[0]
        rows.append({"scale": s, "n_feasible": int(len(ok)), "gain_set": int(b.name), "f_cut": float(b.f_cut),
                     "b0": float(b.b0), "a": float(b.a), "train_err_rms_mm": float(b.err),
                     "train_peak": float(b.peak)})
    return pd.DataFrame(rows), agg


F_CUT_RANGE = (10.0, 3000.0)  # [N] the sweep's range: the rule is not extrapolated beyond it


def fit_rule(best) -> dict:
    """Step 2's rule from `best_per_scale`: log f_cut* = c0 + c1 log s, b0 and a the best sets' medians."""
    ok = best.dropna(subset=["f_cut"])
    if len(ok) < 2:
        raise ValueError(f"tuning rule: only {len(ok)} limit scale(s) have a feasible gain set; "
                         "widen the design or lengthen the trajectories")
    c1, c0 = np.polyfit(np.log(ok["scale"]), np.log(ok["f_cut"]), 1)
    return {"f_cut_at_scale_1": float(np.exp(c0)), "f_cut_exponent": float(c1),
            "b0": float(np.median(ok["b0"])), "a": float(np.median(ok["a"])),
            "form": "f_cut = f_cut_at_scale_1 * s ** f_cut_exponent, s = limit scale vs eq. (24)"}


def rule_gains(rule: dict, s: float):
    """The rule's gains at limit scale s, f_cut clipped to the sweep's F_CUT_RANGE."""
    from fdc_jax.control.gains import paper
    f_cut = float(np.clip(rule["f_cut_at_scale_1"] * s ** rule["f_cut_exponent"], *F_CUT_RANGE))
    return paper(f_cut=f_cut).replace(
        b0=np.asarray(rule["b0"]), a=np.asarray(rule["a"]))


def judge(gains_by_label: dict, holdout, dtype):
    """Peak ratios and errors of each gain set on every held-out trajectory (vmapped)."""
    import jax
    import jax.numpy as jnp
    from fdc_jax.control.config import mode
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.model.robot import load_robot
    from fdc_jax.sim.rollout import simulate
    nom = load_robot(dtype=dtype)
    cfg = mode("JD+CFS")
    lim = jax.tree_util.tree_map(lambda x: x.astype(dtype), paper_limits())
    f = jax.jit(jax.vmap(lambda g, tr: simulate(nom, g, tr, cfg, lim, decimation=holdout.t.shape[1])[0],
                         in_axes=(None, 0)))
    out = {}
    for label, g in gains_by_label.items():
        g = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), g)
        m = jax.device_get(f(g, holdout))
        out[label] = {"peak": np.maximum(m.qd_ratio_max, m.qdd_ratio_max), "err": m.pos_err_rms_mm,
                      "diverged": m.diverged}
    return out


def holdout_rows(rule: dict, holdout, dtype):
    """Step 3: the rule's and the paper's gains (f_cut = the library default) at each of SCALES on the
    held-out paths: the share within s x eq. (24), the error, the peak and the divergences."""
    import pandas as pd
    from fdc_jax.control.gains import F_CUT_DEFAULT, paper
    rows = []
    for s in SCALES:
        cand = {"rule": rule_gains(rule, s), "paper": paper(f_cut=F_CUT_DEFAULT)}
        res = judge(cand, holdout, dtype)
        for label, r in res.items():
            ok = ~r["diverged"] & (r["peak"] <= s)
            rows.append({"scale": s, "gains": label, "within_limits": float(np.mean(ok)),
                         "n_holdout": int(len(ok)), "err_rms_mm_mean": float(np.mean(r["err"][~r["diverged"]])),
                         "peak_max": float(np.max(r["peak"])), "n_diverged": int(np.sum(r["diverged"])),
                         "f_cut": float(np.asarray(cand[label].f_cut)), "b0": float(np.asarray(cand[label].b0)),
                         "a": float(np.asarray(cand[label].a))})
    return pd.DataFrame(rows)


def plot(agg, hold, path: Path) -> None:
    """rule.png: every swept gain set's worst peak against its error (colour: f_cut), and the held-out
    share within the limits of the rule and the paper's gains per limit scale."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    sc = ax[0].scatter(agg["peak"], agg["err"], c=np.log10(agg["f_cut"]), s=8, cmap="viridis")
    ax[0].set_xscale("log")
    ax[0].set_yscale("log")
    ax[0].axvline(1.0, color="red", lw=1)
    ax[0].set_xlabel("worst peak |qdot| or |qddot| / eq. (24) limit over training paths")
    ax[0].set_ylabel("mean RMS position error [mm]")
    fig.colorbar(sc, ax=ax[0], label="log10 f_cut [N]")
    for label, m in (("rule", "o-"), ("paper", "s--")):
        h = hold[hold.gains == label]
        ax[1].plot(h.scale, h.within_limits, m, label=label)
    ax[1].set_xlabel("limit scale s (x eq. 24)")
    ax[1].set_ylabel("held-out trajectories within s x limits")
    ax[1].set_ylim(0, 1.05)
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
