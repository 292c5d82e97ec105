"""A sweep's stages from process start to results.parquet, each run in a fresh `fdc-jax sweep` process.

    python benchmarks/bench_sweep_stages.py [CONFIG.toml] [--duration 0.005] [--dtype float32]
        [--vector-width 327680] [--runs built,read,read] [--code DIR]

The config (default studies/configs/frontier_10k.toml: 327,680 rows) is copied with study.duration,
study.dtype, study.backend = "chain" and sweep.vector_width replaced; a short duration keeps the rows
and the host-side work (paths, Parquet) of the frontier while the rollouts shrink. `--runs` lists the
runs in order: `built` empties the path cache first (`fdc_jax.studies.path_cache`), `read` keeps it.
`--code DIR` runs the package found in DIR instead of this checkout's (an earlier commit's
`git worktree`, for a baseline in the same job; its manifest may lack the newer stages). Prints the
machine and, per run, the wall time to exit and the manifest's `last_run` stages.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fdc_jax.common.benchmarking import machine

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("started_s", "backend_s", "paths_s", "paths_cached", "compile_s", "run_s", "write_s", "setup_s",
          "total_s")


def _copy(config: Path, out: Path, duration: float, dtype: str, width: int) -> Path:
    text = config.read_text()
    for key, value in (("duration", duration), ("dtype", f'"{dtype}"'), ("backend", '"chain"'),
                       ("vector_width", width)):
        text, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, flags=re.M)
        if n != 1:
            raise SystemExit(f"{config}: expected one line '{key} = ...', found {n}")
    (out / config.name).write_text(text)
    return out / config.name


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "studies/configs/frontier_10k.toml"))
    ap.add_argument("--duration", type=float, default=0.005)
    ap.add_argument("--dtype", default="float32")
    ap.add_argument("--vector-width", type=int, default=327680)
    ap.add_argument("--runs", default="built,read,read")
    ap.add_argument("--code", help="the folder whose fdc_jax package the runs import (default: this checkout)")
    a = ap.parse_args(argv)
    print(machine(), flush=True)
    env = dict(os.environ, PYTHONPATH=str(Path(a.code or ROOT).resolve()))
    cache = Path(env.setdefault("FDC_JAX_CACHE_DIR", str(Path.home() / ".cache/fdc_jax/bench_sweep_stages")))
    with tempfile.TemporaryDirectory() as tmp:
        cfg = _copy(Path(a.config), Path(tmp), a.duration, a.dtype, a.vector_width)
        for i, kind in enumerate(a.runs.split(",")):
            if kind == "built":
                shutil.rmtree(cache / "fdc_paths", ignore_errors=True)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-P", "-m", "fdc_jax.cli", "sweep", str(cfg), "--out", f"{tmp}/out",
                            "--overwrite", "--no-progress"], env=env, check=True, capture_output=True)
            wall = time.perf_counter() - t0
            last = json.loads(Path(f"{tmp}/out/manifest.json").read_text())["last_run"]
            stages = "  ".join(f"{k} {last[k]:.2f}" if isinstance(last[k], float) else f"{k} {last[k]}"
                               for k in STAGES if k in last)
            print(f"run {i + 1} ({kind}, code {a.code or 'this checkout'}): exit {wall:.2f} s  {stages}  "
                  f"rows {last['rows_run']}", flush=True)


if __name__ == "__main__":
    main()
