"""How long a sweep's paths take to build: a config's trajectories (`designs.load_trajectories`,
stacked as the sweep stacks them), built twice in one process.

    python benchmarks/bench_paths.py [CONFIG.toml] [--dtype float32] [--repeats 2]

The first build includes tracing and compiling the path builders' programs (JAX's persistent cache is
not used here); the later ones are the steady cost of a process that builds paths again. Prints the
seconds of each and the trajectory digest (equal digests: the same paths bit for bit).
Default config: studies/configs/frontier_10k.toml (32 paths of 6 s); `--dtype` replaces its study.dtype
(the GPU frontier runs in float32, whose model the paths' float64 inverse kinematics casts).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from fdc_jax.common.benchmarking import machine
from fdc_jax.studies.config_reader import as_config
from fdc_jax.studies.designs import load_trajectories, stack_trajectories, study_robot, trajectory_digest

CONFIG = Path(__file__).resolve().parents[1] / "studies/configs/frontier_10k.toml"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(CONFIG))
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--dtype", choices=["float32", "float64"], help="replaces the config's study.dtype")
    a = ap.parse_args(argv)
    print(machine(), flush=True)
    cfg = as_config(a.config, "sweep")
    st = dataclasses.replace(cfg.study, dtype=a.dtype) if a.dtype else cfg.study
    for i in range(a.repeats):
        t0 = time.perf_counter()
        trajs = load_trajectories(cfg.trajectories, st.dt, st.duration, study_robot(st))
        stacked = stack_trajectories(trajs, st.dt, np.dtype(st.dtype))
        print(f"build {i + 1} ({st.dtype}): {len(trajs)} paths of {st.duration:g} s in {time.perf_counter() - t0:.2f} s, "
              f"digest {trajectory_digest(stacked)[:16]}", flush=True)


if __name__ == "__main__":
    main()
