"""float32 against float64 on the 6 s frontier's paths: the first N gain sets of
studies/configs/frontier_10k.toml (its Sobol design, its 32 paths) swept on this machine in both
dtypes (`fdc-jax sweep`, chain backend), each compared row by row, and the float64 rows also
against the committed float64 summary of the whole frontier (studies/results/frontier_10k/).

    python benchmarks/frontier_precision.py [--n 64] [--out out/frontier_precision] [--gpu-rows HEAD.parquet]
        [--config studies/configs/frontier_10k_constraint.toml --gpu-summary SUMMARY.csv]

`--gpu-rows` also compares rows a GPU computed (the first rows of its sweep,
`HEAD_ROWS=... benchmarks/gpu/frontier.sh`) with this machine's rows of both dtypes; `--gpu-summary`
compares a GPU sweep's per-gain-set summary (`frontier.sh`'s NAME_summary.csv) with this machine's.
`--config` sweeps another frontier config (the committed float64 summary is used only for frontier_10k).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from fdc_jax.common.benchmarking import machine
from fdc_jax.studies.sweep import summarize

REPO = Path(__file__).resolve().parents[1]
CONFIG, SUMMARY = REPO / "studies/configs/frontier_10k.toml", REPO / "studies/results/frontier_10k/summary.csv"
COLUMNS = ("qd_ratio_max", "qdd_ratio_max", "pos_err_mean_mm", "pos_err_max_mm", "time_outside_s")


def sweep(n: int, dtype: str, out: Path, config: Path = CONFIG) -> pd.DataFrame:
    text = config.read_text()
    for key, value in (("n", str(n)), ("dtype", f'"{dtype}"'), ("backend", '"chain"')):
        text = re.sub(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
    cfg = out / f"frontier_{dtype}.toml"
    cfg.write_text(text)
    subprocess.run([sys.executable, "-m", "fdc_jax.cli", "sweep", str(cfg), "--out", str(out / dtype), "--overwrite",
                    "--no-progress"], check=True)
    return pd.read_parquet(out / dtype / "results.parquet").sort_values(["gain_set", "trajectory"]).reset_index(drop=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--out", default="out/frontier_precision")
    ap.add_argument("--gpu-rows", help="a GPU sweep's first rows (Parquet), compared with this machine's")
    ap.add_argument("--gpu-summary", help="a GPU sweep's summary (CSV), its first --n sets compared with this machine's")
    ap.add_argument("--config", type=Path, default=CONFIG)
    a = ap.parse_args(argv)
    (out := Path(a.out)).mkdir(parents=True, exist_ok=True)
    print(machine())
    f32, f64 = sweep(a.n, "float32", out, a.config), sweep(a.n, "float64", out, a.config)
    s64 = summarize(f64).set_index("gain_set")
    if a.config.resolve() == CONFIG:
        ref = pd.read_csv(SUMMARY).set_index("gain_set").loc[s64.index]
        print(f"float64 here against the committed float64 summary ({len(s64)} sets): "
              f"max relative {max_relative(s64, ref):.1e}")
    inside = lambda d: (d.qd_ratio_max <= 1) & (d.qdd_ratio_max <= 1) & ~d.diverged
    print(f"float32 against float64, {len(f64)} rows: inside agrees on {int((inside(f32) == inside(f64)).sum())}; "
          f"feasible sets agree on {int((summarize(f32).feasible.to_numpy() == summarize(f64).feasible.to_numpy()).sum())} "
          f"of {len(s64)}")
    compare(f32, f64, "float32 against float64")
    if a.gpu_rows:
        gpu = pd.read_parquet(a.gpu_rows).sort_values(["gain_set", "trajectory"]).reset_index(drop=True)
        gpu = gpu[gpu.gain_set < a.n].reset_index(drop=True)
        if len(gpu) != len(f64) or not (gpu[["gain_set", "trajectory"]] == f64[["gain_set", "trajectory"]]).all().all():
            raise SystemExit(f"error: {a.gpu_rows}: its rows are not the first {a.n} gain sets x every path")
        for label, host in (("float32", f32), ("float64", f64)):
            print(f"GPU rows against {label} here: inside agrees on {int((inside(gpu) == inside(host)).sum())} of {len(gpu)}")
            compare(gpu, host, f"GPU against {label} here")
    if a.gpu_summary:
        gs = pd.read_csv(a.gpu_summary).set_index("gain_set").loc[s64.index]
        for label, host in (("float32", summarize(f32).set_index("gain_set")), ("float64", s64)):
            print(f"GPU summary against {label} here ({len(s64)} sets): feasible agrees on "
                  f"{int((gs.feasible.to_numpy() == host.feasible.to_numpy()).sum())}; "
                  f"max relative {max_relative(gs, host):.1e}; per column:")
            for c in COLUMNS:
                cols = [k for k in (f"{c}_mean", f"{c}_max") if k in host.columns]
                print(f"  {c}: max rel {max_relative(gs[cols], host[cols]):.2e}")


def max_relative(a: pd.DataFrame, b: pd.DataFrame) -> float:
    """Largest |a - b| / |b| (|b| floored at 1e-6) over the numeric columns the two share."""
    common = [c for c in b.columns if c in a.columns and c not in ("feasible", "n_rows", "n_diverged")
              and pd.api.types.is_numeric_dtype(b[c])]
    return float(np.nanmax(((a[common] - b[common]).abs() / b[common].abs().clip(lower=1e-6)).to_numpy()))


def compare(a: pd.DataFrame, b: pd.DataFrame, label: str) -> None:
    print(label)
    for c in COLUMNS:
        d = (a[c].astype(np.float64) - b[c]).abs()
        print(f"  {c}: max abs {d.max():.2e}, max rel {(d / b[c].abs().clip(lower=1e-6)).max():.2e}")


if __name__ == "__main__":
    main()
