"""End-to-end sweep: N gain sets x the 3 singular paths of Fig. 8 x D seconds at 2 kHz, results written.

    python benchmarks/bench_sweep.py [--n 10000] [--duration 10] [--dtype float32] [--batch 10000]
                                     [--cpu-devices auto] [--out out/bench_sweep]

A Sobol design over f_cut [10, 3000] N (log), b0 [0, 200] N m s/rad, a [0.005, 0.2] m^3 (log),
mode JD+CFS on the nominal plant, through `fdc_jax.studies.sweep.run_sweep` (sharded over all local
devices, Parquet parts, assembled results.parquet). `--cpu-devices` splits the CPU into that many XLA
devices first, as `fdc-jax sweep` does (default auto: one per core; 1 is the unsplit baseline). Prints the machine, compile and run seconds,
rows/s and steps/s; the result table is the frontier data set of studies/.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from fdc_jax.common.benchmarking import machine  # noqa: E402


def config(n: int, duration: float, dtype: str, batch: int, k_scale: bool, backend: str = "auto") -> dict:
    vary = {"f_cut": {"range": [10.0, 3000.0], "scale": "log"},
            "b0": {"range": [0.0, 200.0], "scale": "linear"},
            "a": {"range": [0.005, 0.2], "scale": "log"}}
    if k_scale:
        vary["k_scale"] = {"range": [0.01, 10.0], "scale": "log"}
    return {"study": {"name": "bench_sweep", "seed": 0, "mode": "JD+CFS", "duration": duration, "dt": 0.0005,
                      "dtype": dtype, "backend": backend},
            "design": {"kind": "sobol", "n": n}, "vary": vary,
            "trajectories": {"builtin": ["wrist", "elbow", "shoulder"]},
            "sweep": {"batch_size": batch}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--dtype", default="float32")
    ap.add_argument("--batch", type=int, default=10000)
    ap.add_argument("--k-scale", action="store_true", help="also vary the stiffness scale")
    ap.add_argument("--out", default="out/bench_sweep")
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--cpu-devices", default="auto", help="XLA devices the CPU is split into (N or auto)")
    ap.add_argument("--export", help="also write the design and scalar metrics alone to this Parquet file")
    args = ap.parse_args(argv)
    from fdc_jax.common.devices import set_cpu_devices
    set_cpu_devices(args.cpu_devices)
    import jax
    jax.config.update("jax_enable_x64", args.dtype == "float64")
    from fdc_jax.studies.config_reader import parse_study_config
    from fdc_jax.studies.sweep import run_sweep
    print(machine())
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    cfg = parse_study_config(config(args.n, args.duration, args.dtype, args.batch, args.k_scale, args.backend), "<bench>")
    t0 = time.perf_counter()
    path = run_sweep(cfg, out, progress=False)
    wall = time.perf_counter() - t0
    man = json.loads((out / "manifest.json").read_text())
    timing = man.get("last_run", {})
    rows = man["n_rows"]
    steps = rows * man["samples_per_trajectory"]
    import pandas as pd
    df = pd.read_parquet(path)
    print(f"sweep: {args.n} gain sets x 3 paths x {args.duration:g} s ({man['samples_per_trajectory']} steps), "
          f"{rows} rows, dtype {args.dtype}, batch {man['batch_rows']} rows")
    print(f"end to end {wall:.1f} s (compile {timing.get('compile_s', float('nan')):.1f} s, "
          f"run {timing.get('run_s', float('nan')):.1f} s): {rows / wall:,.0f} rows/s, {steps / wall:,.0f} steps/s "
          f"end to end, {steps / max(timing.get('run_s', wall), 1e-9):,.0f} steps/s compute")
    if args.export:
        keep = [c for c in df.columns if c in ("row_id", "gain_set", "trajectory", "f_cut", "b0", "a", "k_scale",
                                               "diverged", "device", "dtype") or c.startswith(
            ("pos_err", "rot_err", "qd_ratio", "qdd_ratio", "time_outside", "qd_violation", "qdd_violation"))]
        df[keep].to_parquet(args.export, compression="zstd")
    print(f"rows written {len(df)}, diverged {int(df['diverged'].sum())}, "
          f"within limits {int(((df.qd_ratio_max <= 1) & (df.qdd_ratio_max <= 1) & ~df.diverged).sum())}")


if __name__ == "__main__":
    main()
