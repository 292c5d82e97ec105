"""Fig. 8 paths (6 s, FDC JD+CFS with NRIC on the real plant, recommended gains), float64.

    JAX_PLATFORMS=cpu python benchmarks/gpu/fig8.py cpu DIR   builds the paths, writes DIR/traj.npz, runs,
                                                              writes DIR/cpu.npz
    python benchmarks/gpu/fig8.py gpu DIR                     reads DIR/traj.npz, runs on the GPU, compares
                                                              with DIR/cpu.npz

The two roles run at the same time (phase1.sh starts the CPU one in the background); the GPU one waits
for the CPU one's files. chain: the three paths vmapped; mjx: the wrist path alone. Relative difference
per metric. $FIG8_DURATION (path length of the CPU role, default 6.0 s) and $FIG8_BACKENDS (default
"chain mjx") shorten a run.
"""
import contextlib
import os
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from fdc_jax.common.benchmarking import compile_iter, gpu_lock, seconds_left  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.control.targets import Trajectory  # noqa: E402
from fdc_jax.model.robot import REAL_MODEL, load_robot  # noqa: E402
from fdc_jax.sim.metrics import Metrics  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402
from fdc_jax.sim.trajectories import singular_paths  # noqa: E402
from fdc_jax.studies.recommended import recommended_gains  # noqa: E402

role, d = sys.argv[1], Path(sys.argv[2])
d.mkdir(parents=True, exist_ok=True)
NAMES = ("wrist", "elbow", "shoulder")
print(role, jax.devices(), flush=True)
nominal, real = load_robot(), load_robot(REAL_MODEL)


def wait_for(path):
    while not path.exists():
        if seconds_left() < 5:
            raise SystemExit(f"{path} did not appear before the deadline")
        time.sleep(1)


def save(path, arrays):
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


if role == "cpu":
    t0 = time.perf_counter()
    sp = singular_paths(nominal, duration=float(os.environ.get("FIG8_DURATION", "6.0")))
    save(d / "traj.npz", {f"{n}/{f}": np.asarray(getattr(sp[n], f)) for n in NAMES for f in Trajectory._fields})
    print(f"paths built in {time.perf_counter() - t0:.1f} s", flush=True)
else:
    wait_for(d / "traj.npz")
z = np.load(d / "traj.npz")
stacked = Trajectory(*[jnp.stack([jnp.asarray(z[f"{n}/{f}"]) for n in NAMES]) for f in Trajectory._fields])
wrist = jax.tree_util.tree_map(lambda x: x[0], stacked)
T = stacked.t.shape[1]
g, lim = recommended_gains(), paper_limits()


def sim(backend):
    cfg = mode("JD+CFS", nric=True, backend=backend)
    return lambda tr: simulate(nominal, g, tr, cfg, lim, real=real, decimation=T)[0]


builders = {"chain": lambda: jax.jit(jax.vmap(sim("chain"))).lower(stacked),
            "mjx": lambda: jax.jit(sim("mjx")).lower(wrist)}
builders = {k: v for k, v in builders.items() if k in os.environ.get("FIG8_BACKENDS", "chain mjx").split()}
res = {}
for k, c, csec in compile_iter(builders, workers=2):
    if c is None:
        continue
    arg = stacked if k == "chain" else wrist
    with (gpu_lock(f"fig8 {role}") if role == "gpu" else contextlib.nullcontext()):
        t0 = time.perf_counter()
        m = jax.block_until_ready(c(arg))
    print(f"{k}: compile {csec:.1f} s, run {time.perf_counter() - t0:.2f} s", flush=True)
    for f in Metrics._fields:
        res[f"{k}/{f}"] = np.asarray(getattr(m, f))
    save(d / f"{role}.npz", res)  # after each backend, so that the other side can compare what exists
for k in [k for k in ("chain", "mjx") if f"{k}/diverged" in res]:
    print(k, {f: np.round(res[f"{k}/{f}"].astype(np.float64), 6).tolist() for f in ("pos_err_max_mm", "rot_err_max_deg", "qd_ratio_max",
                                                            "qdd_ratio_max", "time_outside_s", "diverged")})
if role == "gpu":
    wait_for(d / "cpu.npz")
    while any(f"{k}/diverged" not in np.load(d / "cpu.npz").files for k in builders) and seconds_left() > 15:
        time.sleep(1)
    cpu = np.load(d / "cpu.npz")
    worst = 0.0
    print(f"\nGPU vs CPU, float64, max relative difference per metric (chain: {', '.join(NAMES)}; mjx: wrist)")
    for k in builders:  # the backends of $FIG8_BACKENDS
        if f"{k}/diverged" not in res or f"{k}/diverged" not in cpu.files:
            print(f"  {k}: not run on both sides")
            worst = float("inf")
            continue
        for f in Metrics._fields:
            a, b = res[f"{k}/{f}"].astype(np.float64), cpu[f"{k}/{f}"].astype(np.float64)
            both_nan = np.isnan(a) & np.isnan(b)
            den = np.where(np.abs(b) > 0, np.abs(b), 1.0)
            rel = np.where(both_nan, 0.0, np.abs(a - b) / den)
            r = float(np.max(rel))
            worst = max(worst, r)
            print(f"  {k:5s} {f:18s} {r:.3e}   gpu {np.round(a, 9).tolist()}  cpu {np.round(b, 9).tolist()}")
    print(f"fig8 GPU vs CPU worst relative difference {worst:.3e}: {'PASS' if worst <= 1e-9 else 'FAIL'} (1e-9)")
    cw = {} if "mjx/diverged" not in res else {f: float(np.max(np.abs(res[f'chain/{f}'][0] - res[f'mjx/{f}']) / np.maximum(np.abs(res[f'mjx/{f}']), 1e-300)))
          for f in ("pos_err_max_mm", "pos_err_rms_mm", "rot_err_max_deg", "qd_ratio_max", "qdd_ratio_max")}
    print("GPU chain vs GPU mjx (wrist), relative:", {k: f"{v:.2e}" for k, v in cw.items()})
