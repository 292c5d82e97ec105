"""`studies/heldout_picks.py`: every tuner's pick of every compare_tuners study that shares one held-out set, on the bar of docs/studies.md.
Each ROOT is a compare_tuners.py result folder or a folder above several (every results.csv below
it with its picks.json is read). The studies must share the held-out paths and payloads and the
judged controller: their configs must agree in `HELDOUT_KEYS`, and the paper's gains under the
study's controller (the reference row) must have the same held-out outcome in each, or the
folders are refused. Studies may differ in what the tuners minimise (plain J, the tail term),
their budget split, the gradient tuner's keys and the tuner seed.

Writes DIR/picks.csv (one row per distinct gain set: its held-out fraction of crossings inside,
their mean position error, the tuners, J kinds and tuner seeds that returned it, and whether it
meets the bar against the reference: lower error at an equal or higher fraction inside),
DIR/summary.md, and DIR/picks.png (error against fraction inside, the reference's quadrant of the
picks that beat it shaded). Each gain set is counted once however many tuners returned it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from fdc_jax.common.files import markdown_table
from fdc_jax.studies.compare_rows import PAPER_ROWS, beats, gain_key
from fdc_jax.studies.judge import PARAMS as GAINS

REFERENCE = PAPER_ROWS[1]  # the paper's gains under the study's controller (governor and all)
HELDOUT_KEYS = ("seed", "nric", "payload_kg", "duration", "n_train", "nonsingular_train", "holdout_per_kind",
                "holdout_nonsingular", "nonsingular_duration", "saturation", "governor", "margin")


def find_studies(roots: list[Path]) -> list[Path]:
    """Every folder at or below the roots that holds results.csv and picks.json, in path order."""
    found = set()
    for root in roots:
        if not root.is_dir():
            raise ValueError(f"{root} is not a folder")
        found.update(p.parent for p in root.rglob("results.csv") if (p.parent / "picks.json").is_file())
    if not found:
        raise ValueError(f"no compare_tuners result folder (results.csv and picks.json) under {', '.join(map(str, roots))}")
    return sorted(found)


def j_kind(cfg: dict) -> str:
    """What the study's tuners minimised: "tail J" with the tail term (compare_tuners tail_fraction),
    else "J"; "tail J, common descent" where the gradient tuner descends tracking and tail together."""
    tail = float(cfg.get("tail_fraction", 0.0) or 0.0) > 0
    common = cfg.get("descent", "joint") == "common"
    return ("tail J, common descent" if common else "tail J") if tail else "J"


def read_picks(folders: list[Path], scale: float) -> tuple[pd.DataFrame, pd.Series]:
    """(rows of every tuner's pick at `scale`, one per folder and method; the reference row)."""
    rows, ref, held = [], None, None
    for d in folders:
        meta = json.loads((d / "picks.json").read_text())
        cfg = meta["config"]
        keys = {k: cfg.get(k) for k in HELDOUT_KEYS}
        if held is None:
            held, first = keys, d
        elif keys != held:
            diff = [k for k in HELDOUT_KEYS if keys[k] != held[k]]
            raise ValueError(f"{d} has other held-out paths or another judged controller than {first} "
                             f"(its config differs in {', '.join(diff)})")
        df = pd.read_csv(d / "results.csv")
        df = df[np.isclose(df["scale"], scale)]
        r = df[df.method == REFERENCE]
        if r.empty:
            continue
        r = r.iloc[0]
        if ref is None:
            ref = r
        elif not np.isclose([r.inside_all, r.err_mm_all], [ref.inside_all, ref.err_mm_all], rtol=1e-9).all():
            raise ValueError(f"{d}: the reference row differs from {first}'s "
                             f"({r.err_mm_all:.4f} mm, {r.inside_all:.4f} inside against {ref.err_mm_all:.4f}, "
                             f"{ref.inside_all:.4f}): not the same held-out set")
        for _, t in df[~df.method.isin(PAPER_ROWS)].iterrows():
            rows.append({**{g: t[g] for g in GAINS}, "inside_all": t.inside_all, "err_mm_all": t.err_mm_all,
                         "method": t.method, "j": j_kind(cfg), "tuner_seed": int(cfg.get("tuner_seed", cfg["seed"])),
                         "folder": str(d)})
    if ref is None:
        raise ValueError(f"no folder has the reference row ({REFERENCE!r}) at scale {scale}")
    if not rows:
        raise ValueError(f"no tuner's pick at scale {scale}")
    return pd.DataFrame(rows), ref


def distinct(picks: pd.DataFrame, ref: pd.Series) -> pd.DataFrame:
    """One row per gain set (equal to 9 significant digits, `compare_rows.gain_key`: the paper's gains returned by several tuners
    are one set), with who returned it and whether it beats the reference (`compare_rows.beats`)."""
    ref_key = gain_key(ref.to_frame().T).iloc[0]
    out = []
    for key, g in picks.assign(key=gain_key(picks)).groupby("key", sort=False):
        first = g.iloc[0]
        is_ref = key == ref_key
        out.append({**{k: first[k] for k in GAINS}, "inside_all": first.inside_all, "err_mm_all": first.err_mm_all,
                    "beats_reference": beats(first, ref), "is_reference": bool(is_ref),
                    "returned_by": "; ".join(sorted({f"{m} ({j}, seed {s})" for m, j, s in
                                                     zip(g.method, g.j, g.tuner_seed)})),
                    "tuners": len(g)})
    return pd.DataFrame(out).sort_values("err_mm_all").reset_index(drop=True)


def summary_md(sets: pd.DataFrame, picks: pd.DataFrame, ref: pd.Series, scale: float, n_folders: int) -> str:
    """summary.md: how many distinct sets beat the reference, per tuner and objective, and those sets."""
    won = sets[sets.beats_reference]
    lines = [f"Scale {scale}: {len(picks)} picks of {n_folders} study folders on one held-out set, "
             f"{len(sets)} distinct gain sets. Reference (the paper's gains, study controller): "
             f"{ref.inside_all:.4f} of the crossings inside, {ref.err_mm_all:.2f} mm.", "",
             f"{len(won)} distinct gain sets meet the bar against it (lower error at an equal or higher "
             f"fraction inside); {int(sets.is_reference.sum())} of the sets is the reference itself "
             f"(returned by {int(sets[sets.is_reference].tuners.sum()) if sets.is_reference.any() else 0} picks).", ""]
    # one row per tuner, objective, seed and gain set: the samplers' rows reappear in the folders that reuse them
    picks = picks.assign(key=gain_key(picks)).drop_duplicates(["method", "j", "tuner_seed", "key"])
    by = picks.assign(beats=[beats(r, ref) for _, r in picks.iterrows()],
                      same=picks.key == gain_key(ref.to_frame().T).iloc[0])
    tab = by.groupby(["method", "j"]).agg(picks=("beats", "size"), beat_reference=("beats", "sum"),
                                          returned_reference=("same", "sum"),
                                          inside_mean=("inside_all", "mean"), err_mm_mean=("err_mm_all", "mean"))
    lines += ["Per tuner and objective, each tuner seed's pick once (a study that reuses another's sampler rows "
              "adds nothing):", "",
              markdown_table(tab.reset_index(), 4), "",
              "The gain sets that beat the reference:", "",
              (markdown_table(won[[*GAINS, "inside_all", "err_mm_all", "returned_by"]], 4)
               if len(won) else "(none)"), ""]
    return "\n".join(lines)


def plot(sets: pd.DataFrame, ref: pd.Series, path: Path, scale: float) -> None:
    """Error against fraction inside of every distinct set; right: the neighbourhood of the reference."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fdc_jax.common.figures import save_figure
    kinds = {"gradient": ("o", "tab:red"), "sobol": ("s", "tab:blue"), "optuna_tpe": ("^", "tab:orange"),
             "optuna_cmaes": ("D", "tab:purple")}
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    near = (abs(sets.err_mm_all - ref.err_mm_all) <= 1.0) & (sets.inside_all >= ref.inside_all - 0.01)
    views = [(min(sets.err_mm_all.min(), ref.err_mm_all) - 0.3, sets.err_mm_all.max() + 0.3,
              max(0.0, sets.inside_all.min() - 0.01)),
             (ref.err_mm_all - 1.0, ref.err_mm_all + 1.0, ref.inside_all - 0.01)]
    for ax, (x0, x1, y0), title in zip(axes, views, ("every pick", f"within 1 mm and 1 point of the reference "
                                                                 f"({int(near.sum())} sets)")):
        ax.fill_between([x0, ref.err_mm_all], ref.inside_all, 1.002, color="tab:green", alpha=0.12,
                        label="beats the reference (the bar)")
        for _, r in sets.iterrows():
            first = r.returned_by.split(" (")[0].split()[-1]
            marker, colour = kinds.get(first, ("x", "tab:gray"))
            if "common descent" in r.returned_by:
                marker = "P"
            tail = "tail J" in r.returned_by
            face = colour if tail or marker == "x" else "none"
            ax.scatter(r.err_mm_all, r.inside_all, marker=marker, s=46, facecolors=face,
                       edgecolors=colour if marker != "x" else None, linewidths=1.3, zorder=3)
        ax.scatter(ref.err_mm_all, ref.inside_all, marker="*", s=260, color="k", zorder=4,
                   label="paper's gains + governor")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, 1.002)
        ax.set_xlabel("held-out crossings: mean position error [mm]")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    for name, (marker, colour) in kinds.items():
        axes[0].scatter([], [], marker=marker, color=colour, label=name)
    axes[0].scatter([], [], marker="P", color="tab:red", label="gradient, common descent")
    axes[0].scatter([], [], marker="o", color="none", edgecolors="k", label="open: plain J; filled: tail J")
    axes[0].set_ylabel("held-out crossings inside the limits (fraction)")
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Every tuner's pick on one held-out set, {scale}x eq. (24)")
    save_figure(fig, path)
    plt.close(fig)


def write(out: Path, folders: list[Path], picks: pd.DataFrame, ref: pd.Series, scale: float) -> str:
    """out/picks.csv (`distinct`), out/summary.md (`summary_md`, returned) and out/picks.png (`plot`)."""
    sets = distinct(picks, ref)
    out.mkdir(parents=True, exist_ok=True)
    sets.to_csv(out / "picks.csv", index=False)
    (out / "summary.md").write_text(summary_md(sets, picks, ref, scale, len(folders)))
    plot(sets, ref, out / "picks.png", scale)
    return (out / "summary.md").read_text()
