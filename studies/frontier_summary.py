"""Chart a sweep's trade-off frontier from its per-gain-set summary alone.

    python studies/frontier_summary.py RESULTS.parquet|SUMMARY.csv --out DIR [--title T] [--run MANIFEST.json]

A sweep's results.parquet is summarised first (`fdc_jax.studies.sweep.summarize`: one row per
gain set, means and maxima over the paths; written to DIR/summary.csv); a SUMMARY.csv is such a
summary already. Writes DIR/frontier.png (every set's mean RMS position error
against its worst peak joint-rate ratio, coloured by f_cut, the Pareto front, the limit of eq. (3),
the set nearest the paper's gains), DIR/front.md (the front, at most 25 rows, evenly spaced in
error) and DIR/headline.json (`fdc_jax.studies.frontier.headline`, and the sweep's device, sizes
and timings from MANIFEST.json when given).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary", help="a sweep's results.parquet, or its summary .csv")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    ap.add_argument("--run", help="the sweep's manifest.json: its device, sizes and timings are recorded")
    args = ap.parse_args(argv)
    if not Path(args.summary).is_file():
        ap.error(f"no such file: {args.summary}")
    import numpy as np
    import pandas as pd
    from fdc_jax.common.figures import save_figure
    from fdc_jax.common.files import markdown_table, write_json
    from fdc_jax.control.gains import paper
    from fdc_jax.studies.frontier import ERROR, PEAK, front, headline, nearest, plot
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.summary.endswith(".parquet"):
        from fdc_jax.studies.sweep import summarize
        s = summarize(pd.read_parquet(args.summary))
        s.to_csv(out / "summary.csv", index=False)
    else:
        s = pd.read_csv(args.summary)
    g = paper()
    point = {"f_cut": float(g.f_cut), "b0": float(g.b0), "a": float(g.a)}
    head = headline(s, point)
    if args.run:
        m = json.loads(Path(args.run).read_text())
        run = m.get("last_run", {})
        head["sweep"] = {"device": m.get("device"), "rows": m.get("n_rows"), "samples_per_path": m.get(
            "samples_per_trajectory"), "compile_s": run.get("compile_s"), "run_s": run.get("run_s"),
            "row_steps_per_s": run.get("row_steps_per_s"), "config_hash": m.get("config_hash")}
    f = front(s)
    keep = np.unique(np.linspace(0, len(f) - 1, min(25, len(f))).round().astype(int))
    cols = ["f_cut", "b0", "a", ERROR, "pos_err_rms_mm_max", "rot_err_rms_deg_mean", PEAK, "feasible"]
    (out / "front.md").write_text(markdown_table(f.iloc[keep][cols], digits=4))
    save_figure(plot(s, nearest(s, point), args.title), out / "frontier.png")
    write_json(out / "headline.json", head)
    print(json.dumps(head, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
