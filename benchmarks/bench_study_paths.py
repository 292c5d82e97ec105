"""The paths stage of `fdc-jax study` (the training and held-out sets), each run in a fresh process.

    python benchmarks/bench_study_paths.py [--model models/panda.xml] [--runs built,read,read]
        [--set NAME=VALUE ...]

Each run is `fdc_jax.studies.study.run_study(..., until="paths")` on the arm as `fdc-jax study --model`
loads it (its `<model>_limits.json`; eq. (24) for the Indy7), float64, the default settings (or `--set`
ones; values as JSON), in a new Python process, with the compilation cache of `$FDC_JAX_CACHE_DIR` kept. `built` empties the path
cache first (`fdc_jax.studies.path_cache`), `read` keeps it. Prints the machine and, per run, the
stage's seconds and the process's wall time to exit.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fdc_jax.common.benchmarking import machine

ROOT = Path(__file__).resolve().parents[1]
RUN = """
import json, os, sys
from pathlib import Path
import jax
jax.config.update("jax_enable_x64", True)  # as fdc-jax study runs
jax.config.update("jax_compilation_cache_dir", os.environ["FDC_JAX_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
from fdc_jax.cli import build_parser
from fdc_jax.cli.arm import load_arm
from fdc_jax.studies.study import run_study
from fdc_jax.studies.study_settings import make_settings
model, out, sets = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
arm = load_arm(build_parser().parse_args(["study", "--model", model, "--out", out]))  # as fdc-jax study loads it
r = run_study(arm.nominal, arm.limits, Path(out), make_settings(**sets), progress=False, until="paths")
print(json.dumps(r.wall_s))
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(ROOT / "models" / "panda.xml"))
    ap.add_argument("--runs", default="built,read,read")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    a = ap.parse_args(argv)
    print(machine(), flush=True)
    sets = {k: json.loads(v) for k, v in (s.split("=", 1) for s in a.set)}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cache = Path(env.setdefault("FDC_JAX_CACHE_DIR", str(Path.home() / ".cache/fdc_jax/bench_study_paths")))
    with tempfile.TemporaryDirectory() as tmp:
        for i, kind in enumerate(a.runs.split(",")):
            if kind == "built":
                shutil.rmtree(cache / "fdc_paths", ignore_errors=True)
            t0 = time.perf_counter()
            p = subprocess.run([sys.executable, "-P", "-c", RUN, a.model, f"{tmp}/out{i}", json.dumps(sets)],
                               env=env, check=True, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            stage = json.loads(p.stdout.strip().splitlines()[-1])["paths"]
            print(f"run {i + 1} ({kind}): paths stage {stage:.2f} s, process {wall:.2f} s to exit", flush=True)


if __name__ == "__main__":
    main()
