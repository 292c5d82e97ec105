"""Seconds to write the animation of one rollout (`fdc_jax.paper.animation.animate_rollout`), as
`fdc-jax simulate --animate` does: the Indy7 on a Fig. 8 wrist path, JD+CFS, float64.

    python benchmarks/bench_animation.py [--steps 300] [--frames 120] [--repeats 3] [--format .gif]

The rollout is computed once; only the drawing and the writing are timed (median of the repeats).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from fdc_jax.common.benchmarking import machine, median_time  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.model.robot import load_robot  # noqa: E402
from fdc_jax.paper.animation import animate_rollout  # noqa: E402
from fdc_jax.sim import trajectories  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="control steps of the rollout (0.5 ms each)")
    ap.add_argument("--frames", type=int, default=120, help="frames drawn at most")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--format", default=".gif", choices=[".gif", ".mp4"])
    args = ap.parse_args(argv)
    print(machine())
    robot, limits = load_robot(), paper_limits()
    traj = trajectories.singular_paths(robot, duration=args.steps * 5e-4)["wrist"]
    t0 = time.perf_counter()
    _, log = jax.device_get(jax.jit(lambda g: simulate(robot, g, traj, mode("JD+CFS"), limits))(paper()))
    print(f"rollout of {args.steps} steps: {time.perf_counter() - t0:.1f} s (compile included, not timed below)")
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"anim{args.format}"
        med, times = median_time(lambda: animate_rollout(robot, traj, log, limits, path, frames=args.frames),
                                 args.repeats)
        size = path.stat().st_size
    print(f"animation {args.format}, {min(args.frames, args.steps)} frames: median {med:.2f} s "
          f"({', '.join(f'{t:.2f}' for t in times)}), {size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
