"""Table and chart of studies/peers_compare.py's rows: per arm, limit scale and controller.

    python studies/peers_summary.py [--dir studies/results/peers]

Reads every rows.json under the directory (one per `peers_compare.py` run); writes table.md
(fraction inside the limits, mean and max position error, mean time outside, wall time per path;
nominal and real plant apart, crossings and paths away from singularities apart; crossings by kind)
and chart.png (crossings: mean error against the fraction inside, one panel per plant, scale and arm).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

AGG = dict(paths=("inside", "size"), inside=("inside", "mean"), pos_mean_mm=("pos_mean_mm", "mean"),
           pos_max_mm=("pos_max_mm", "max"), rot_mean_deg=("rot_mean_deg", "mean"),
           time_outside_s=("time_outside_s", "mean"), diverged=("diverged", "sum"),
           wall_ms=("wall_per_path_s", lambda x: 1e3 * x.mean()))


def table(df: pd.DataFrame, keys) -> str:
    g = df.groupby(keys, sort=False).agg(**AGG).reset_index()
    g["inside"] = (100 * g["inside"]).round(0).astype(int).astype(str) + " %"
    cell = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = ["| " + " | ".join(g.columns) + " |", "|" + "---|" * len(g.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in g.itertuples(index=False)]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", default="studies/results/peers")
    a = ap.parse_args(argv)
    d = Path(a.dir)
    files = sorted(d.rglob("rows.json"), key=lambda f: (len(f.parts), str(f)))  # the top run first
    if not files:
        ap.error(f"--dir {d}: no rows.json under it (a studies/peers_compare.py output folder)")
    df = pd.DataFrame([r for f in files for r in json.loads(f.read_text())])
    df.insert(0, "paths_of", df["kind"].map(lambda k: "away" if k == "none" else "crossings"))
    df["plant"] = df["plant"].fillna("nominal") if "plant" in df else "nominal"  # rows before --plant: nominal
    df.insert(1, "plant", df.pop("plant"))
    text = ["# FDC with the governor beside its peers (studies/peers_compare.py)", "",
            "Inside: not diverged and every joint within 1 x the limits of the scale at every step.",
            "Errors over valid steps; time outside: mean per path [s]; wall: per path, compile excluded.", "",
            "Paths: singular crossings, or away from singularities (kind none: figure-eights about home).",
            "Plant: the nominal model, or the arm's real plant driven through NRIC toward each controller's",
            "joint reference (FDC's: its nominal robot).", "",
            "## By paths, plant, arm, limit scale and controller", "",
            table(df, ["paths_of", "plant", "arm", "scale", "controller"]), "",
            "## Crossings by plant, arm, kind, limit scale and controller", "",
            table(df[df["paths_of"] == "crossings"], ["plant", "arm", "kind", "scale", "controller"]), ""]
    (d / "table.md").write_text("\n".join(text))
    crossings = df[df["paths_of"] == "crossings"]
    g = crossings.groupby(["plant", "arm", "scale", "controller"], sort=False).agg(**AGG).reset_index()
    arms = list(dict.fromkeys(g["arm"]))
    panels = list(dict.fromkeys(zip(g["plant"], g["scale"])))  # one row of panels per (plant, scale)
    fig, axes = plt.subplots(len(panels), len(arms), figsize=(4.2 * len(arms), 3.4 * len(panels)), squeeze=False)
    names = list(dict.fromkeys(g["controller"]))
    colors = {n: plt.cm.tab10(i) for i, n in enumerate(names)}
    for i, (plant, s) in enumerate(panels):
        for j, arm in enumerate(arms):
            ax = axes[i][j]
            for _, r in g[(g["plant"] == plant) & (g["arm"] == arm) & (g["scale"] == s)].iterrows():
                ax.scatter(100 * r["inside"], r["pos_mean_mm"], color=colors[r["controller"]], s=40,
                           marker="*" if r["controller"].startswith("fdc") else "x" if r["diverged"] else "o",
                           label=r["controller"])  # x: some paths diverged (errors only up to there)
            ax.set_yscale("log")
            ax.set_xlim(-5, 105)
            ax.set_title(f"{arm}, {plant} plant, {s} x limits", fontsize=10)
            ax.set_xlabel("paths inside the limits [%]")
            ax.set_ylabel("mean position error [mm]")
            ax.grid(alpha=0.3)
    handles = {h.get_label(): h for ax in axes.ravel() for h in ax.collections}
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=len(handles), fontsize=8)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(d / "chart.png", dpi=110)
    print(f"wrote {d / 'table.md'}, {d / 'chart.png'}")


if __name__ == "__main__":
    main()
