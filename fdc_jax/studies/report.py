"""The outputs of a one-command study: gains.json, study.json, report.md and its figures.

gains.json is `fdc_jax.studies.gains_file`'s format with the controller the gains were chosen
for, so `fdc-jax simulate --gains DIR/gains.json` runs them as the study judged them. study.json
records the arm, the limits, the settings, what is the paper's and what is ours, every stage's
result and the chosen point, and the sweep measured as a front (`fdc_jax.studies.study_front`),
also written as front.json in the format of `fdc-jax frontier`. Nothing here depends on wall time: a resumed study writes the same
files as an uninterrupted one (timings go to timings.json).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdc_jax.studies.judge import PARAMS, gains_at

FIGURES = ("frontier.png", "holdout_paths.png")


def _nanmean(x) -> float:
    x = np.asarray(x, float)
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")


def _peak(m) -> np.ndarray:
    """Per path of metrics dict m: max(r_qd, r_qdd), inf where it diverged."""
    r = np.maximum(np.asarray(m["qd_ratio_max"], float), np.asarray(m["qdd_ratio_max"], float))
    return np.where(np.asarray(m["diverged"], bool) | ~np.isfinite(r), np.inf, r)


def _gain_values(theta) -> dict:
    th = np.asarray(theta, float)
    out = {k: float(np.exp(v)) for k, v in zip(PARAMS, th)}
    out["k_scale"] = float(np.exp(th[3])) if th.shape[0] > len(PARAMS) else 1.0
    return out


def holdout_summary(m: dict, names: list) -> dict:
    """Inside fraction, mean RMS errors and peaks of one gain set's held-out metrics (paths,)."""
    from fdc_jax.sim.metrics import within_limits
    div = np.asarray(m["diverged"], bool)
    inside = np.asarray(within_limits(div, np.asarray(m["qd_ratio_max"], float), np.asarray(m["qdd_ratio_max"], float)))
    cross = np.array([n != "figure-eight" for n in names])
    err = np.where(div, np.nan, np.asarray(m["pos_err_rms_mm"], float))
    return {"inside": float(inside.mean()), "inside_crossings": float(inside[cross].mean()),
            "diverged": int(div.sum()), "err_mm_crossings": _nanmean(err[cross]),
            "err_mm_figure_eight": _nanmean(err[~cross]),
            "rot_err_deg": _nanmean(np.where(div, np.nan, np.asarray(m["rot_err_rms_deg"], float))),
            "peak_ratio_max": float(np.max(_peak(m))), "governed_s_mean": _nanmean(m["governed_time_s"])}


def frontier_figure(table, front, record: dict, best: int, path):
    """Every judged gain set's training error against its worst peak ratio, the Pareto set
    (feasible and infeasible told apart) and the reference point (`front_report.plot_front`),
    with the derived gains, the sweep's pick and the chosen point marked."""
    from fdc_jax.common.figures import save_figure
    from fdc_jax.studies.front_report import per_gain_set, plot_front
    fig = plot_front(table, front, title=f"Pareto set: {record['front_size']} of {record['n_sets']} gain sets, "
                                         f"hypervolume {front.hypervolume:.4g} against the reference point")
    ax = fig.axes[0]
    s = per_gain_set(table).set_index("gain_set")
    x, y = front.columns[:2]
    c = record["chosen"]
    ax.scatter([s.loc[0, x]], [s.loc[0, y]], marker="s", s=70, c="tab:orange", edgecolors="k", label="derived gains",
               zorder=5)
    ax.scatter([s.loc[best, x]], [s.loc[best, y]], marker="^", s=70, c="tab:green", edgecolors="k",
               label="sweep pick", zorder=5)
    where = "on the front" if c["on_front"] else f"dominated by {c['dominated_by']}"
    ax.scatter([c[front.objectives[0]]], [c[front.objectives[1]]], marker="*", s=200, c="tab:red", edgecolors="k",
               label=f"chosen ({where})", zorder=6)
    ax.set_xlabel("mean RMS position error on the training paths [mm]")
    ax.set_ylabel("worst peak |qdot| or |qddot| ratio")
    ax.legend(fontsize=7, loc="best")
    return save_figure(fig, path)


def front_lines(record: dict, front) -> list:
    """The report's lines on the measured front: objectives, hypervolume and its reference point,
    the Pareto set's rows with their gains, and where the chosen point stands."""
    from fdc_jax.common.files import markdown_table
    c = record["chosen"]
    objs = ", ".join(f"{o} ({record['objective_meaning'][o]}, {record['objective_units'][o]})"
                     for o in record["objectives"])
    where = "on the front" if c["on_front"] else f"off the front, dominated by {c['dominated_by']} of its sets"
    return ["### Measured front", "",
            f"Objectives, both minimised: {objs}. Pareto set: {record['front_size']} of {record['n_sets']} judged gain "
            f"sets ({record['front_feasible']} feasible; {record['n_diverged_sets']} sets with a diverged path left "
            f"out). Hypervolume {record['hypervolume']:.6g} (of the feasible sets alone "
            f"{record['hypervolume_feasible']:.6g}) against the reference point {list(record['ref'])}, "
            f"chosen by the rule {record['ref_rule']}. {record['rows']}. Also in front.json "
            "(the format of `fdc-jax frontier`).", "",
            markdown_table(front.front, digits=4),
            f"The chosen gain set ({c['gain_set']}) is {where}.", ""]


def paths_figure(hold: dict, names: list, path):
    """Per held-out path: RMS position error and peak ratio of the derived and chosen gains."""
    from matplotlib.figure import Figure
    from fdc_jax.common.figures import save_figure
    fig = Figure(figsize=(max(6.0, 0.35 * len(names) + 2), 5.0))
    ax1, ax2 = fig.add_subplot(211), fig.add_subplot(212)
    x = np.arange(len(names))
    for j, (name, m) in enumerate(hold.items()):
        ax1.bar(x + 0.4 * j - 0.2, np.asarray(m["pos_err_rms_mm"], float), 0.4, label=name)
        ax2.bar(x + 0.4 * j - 0.2, np.minimum(_peak(m), 10.0), 0.4, label=name)
    ax2.axhline(1.0, c="tab:red", ls="--", lw=1)
    ax1.set_ylabel("RMS error [mm]")
    ax2.set_ylabel("peak ratio")
    ax2.set_xticks(x, names, rotation=60, fontsize=6)
    ax1.set_xticks(x, [""] * len(names))
    ax1.legend(fontsize=7)
    return save_figure(fig, path)


def write_outputs(out: Path, *, robot, limits, settings, rec, config, real_info, paths, sweep, best, refine,
                  chosen, source, hold, papers, ours) -> dict:
    """gains.json, study.json, report.md and `FIGURES` in out; returns what study.json holds."""
    import jax.numpy as jnp
    from fdc_jax.common.files import markdown_table, write_json
    import pandas as pd
    from fdc_jax.studies.front_report import write_front
    from fdc_jax.studies.gains_file import gains_to_json
    from fdc_jax.studies.study_front import study_front
    from fdc_jax.studies.stages import finite_or_none
    controller = {"mode": "JD+CFS", "saturation": config.saturation, "governor": config.governor,
                  "margin": config.margin}
    gains = gains_at(rec.gains, jnp.asarray(chosen))
    gains_to_json(gains, out / "gains.json", controller=controller)
    m_train = refine["metrics"] if source == "refined" else {k: [v[best]] for k, v in sweep["metrics"].items()}
    J = refine["J"] if source == "refined" else sweep["J"][best]
    table, front, record = study_front(sweep, refine, len(sweep["theta"]) if source == "refined" else best)
    held = {name: holdout_summary(m, paths.holdout_names) for name, m in hold.items()}
    deg = lambda x: np.round(np.rad2deg(np.asarray(x)), 6).tolist()
    summary = {
        "arm": {"model": robot.path, "site": robot.site, "nv": robot.nv, "qd_max_deg": deg(limits.qd_max),
                "qdd_max_deg": deg(limits.qdd_max), "limit_scale": settings.limit_scale},
        "settings": settings.as_dict(), "paper": list(papers), "ours": list(ours), "controller": controller,
        "real_plant": real_info,
        "paths": {"train": paths.train_names, "holdout": paths.holdout_names,
                  "samples": int(paths.train.t.shape[1]), "holdout_payload_kg": np.asarray(paths.payloads).tolist()},
        "derived": _gain_values(sweep["theta"][0]),
        "derivation": getattr(rec, "derivation", None),  # how the derived gains were made (`recommended`)
        "sweep": {"gain_sets": len(sweep["J"]), "feasible": int(np.sum(sweep["feasible"])), "pick_row": best,
                  "pick": _gain_values(sweep["theta"][best]), "pick_J": sweep["J"][best],
                  "derived_J": sweep["J"][0], "refs": sweep["refs"]},
        "refine": None if refine is None else {k: refine.get(k) for k in ("J", "feasible", "accepted", "epochs", "step_fraction")}
        | {"gains": _gain_values(refine["theta"])},
        "chosen": {"source": source, **_gain_values(chosen), "train_J": J,
                   "train_feasible": bool(np.asarray(m_train["diverged"]).sum() == 0
                                          and np.max(_peak(m_train)) <= 1.0),
                   "train_peak_ratio": float(np.max(_peak(m_train))),
                   "train_err_mm": _nanmean(m_train["pos_err_rms_mm"])},
        "holdout": held,
        "front": record,
    }
    summary = finite_or_none(summary)  # strict JSON: a NaN (a mean over no live path) is null
    write_json(out / "study.json", summary)
    write_front(out, front, "the study's judged rows (stages/sweep.json, stages/refine.json)")
    frontier_figure(table, front, summary["front"], best, out / FIGURES[0])
    paths_figure(hold, paths.holdout_names, out / FIGURES[1])
    table = pd.DataFrame([{"gains": name, **{k: round(v, 6) if isinstance(v, float) else v for k, v in h.items()}}
                          for name, h in held.items()])
    c, d = summary["chosen"], summary["derived"]
    num = lambda v: float("nan") if v is None else v
    lines = [f"# Gain study: {Path(robot.path).name}, site {robot.site}", "",
             f"{robot.nv} joints; limits x {settings.limit_scale} (qd_max {summary['arm']['qd_max_deg']} deg/s, "
             f"qddot_max {summary['arm']['qdd_max_deg']} deg/s^2); seed {settings.seed}.", "",
             "## What is the paper's and what is ours", "", *[f"- paper: {p}" for p in papers],
             *[f"- ours: {o}" for o in ours], "",
             "## Chosen gains", "",
             f"From the {c['source']} stage: f_cut = {c['f_cut']:.4g} N, b0 = {c['b0']:.4g} N m s/rad, "
             f"a = {c['a']:.4g}, K x {c['k_scale']:.4g}; training J {num(c['train_J']):.4f}, feasible on every training "
             f"path: {c['train_feasible']}. Controller: {controller}. Written to gains.json "
             "(`fdc-jax simulate --gains gains.json`).", "",
             f"Derived gains: f_cut = {d['f_cut']:.4g} N, b0 = {d['b0']:.4g}, a = {d['a']:.4g} "
             f"(training J {num(summary['sweep']['derived_J']):.4f}).", "",
             "## Sweep", "",
             f"{summary['sweep']['gain_sets']} gain sets on {len(paths.train_names)} training paths of "
             f"{settings.duration} s, {summary['sweep']['feasible']} feasible; pick row {best} "
             f"(J {num(summary['sweep']['pick_J']):.4f}).", "", f"![frontier]({FIGURES[0]})", "",
             *front_lines(summary["front"], front), "",
             "## Refinement", "",
             ("none (refine_epochs = 0)" if refine is None else
              f"{refine['epochs']} epoch(s) of the optax tuner from the pick, then {settings.sweep_batch} fractions "
              f"of its step: the best at {refine.get('step_fraction', 1.0):.3g} x the step, J {num(refine['J']):.4f}, feasible "
              f"{refine['feasible']}, {'accepted' if refine['accepted'] else 'not accepted'}."), "",
             "## Held-out check", "",
             f"{len(paths.holdout_names)} held-out paths on the real plant ({real_info['source']}) through NRIC, "
             f"payloads {settings.payload_lo_kg}-{settings.payload_hi_kg} kg, governor on.", "",
             markdown_table(table), f"![per-path errors and peaks]({FIGURES[1]})", ""]
    (out / "report.md").write_text("\n".join(lines))
    return summary
