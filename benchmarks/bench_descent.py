"""What one gradient step of the tuner costs, in forward rollouts, with tune.descent "joint" and "common".

    python benchmarks/bench_descent.py [--duration 1.0] [--batch 8] [--repeats 5] [--nric]

compare_tuners.py charges a checkpointed gradient step 3 rollouts a path (forward, recomputed
forward, backward) and descent "common" one more (the tail's cotangent beside the tracking
term's, in one vmapped backward pass). This measures both against a forward rollout of the same
batch (`TuneProblem.metrics`, jitted), in one process, median of `repeats` after compiling: the
ratios are what the budget's constants claim. No line search (its trials are forward rollouts).
"""

from __future__ import annotations

import argparse
import sys

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

from fdc_jax.common.benchmarking import machine, median_time, timed_compile  # noqa: E402
from fdc_jax.sim.trajectories import random_singular  # noqa: E402
from fdc_jax.studies.config_reader import parse_study_config  # noqa: E402
from fdc_jax.studies.tune import _optimizer, make_problem  # noqa: E402
from fdc_jax.studies.tune_step import make_step  # noqa: E402
from fdc_jax.studies.tune_objective import initial_multipliers  # noqa: E402


def config(duration: float, batch: int, nric: bool, descent: str):
    return parse_study_config({
        "study": {"name": "bench", "duration": duration, "mode": "JD+CFS", "saturation": "continuous",
                  "governor": "clip", "nric": nric},
        "tune": {"params": ["f_cut", "b0", "a"], "batch_size": batch, "chunk": 200, "constraint": "penalty",
                 "penalty": 100.0, "aggregate": "per_path", "tracking": "log", "gradient_saturation": "exact",
                 "pos_ref_mm": 1.0, "rot_ref_deg": 1.0, "tail_fraction": 0.5, "descent": descent},
        "train": {"builtin": ["wrist"]}, "holdout": {"builtin": ["wrist"]}})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1.0, help="[s] per path")
    ap.add_argument("--batch", type=int, default=8, help="paths per step")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--nric", action="store_true", help="the real plant through NRIC (as the studies run)")
    args = ap.parse_args(argv)
    print(machine())
    cfgs = {d: config(args.duration, args.batch, args.nric, d) for d in ("joint", "common")}
    problem = make_problem(cfgs["joint"])
    trajs = jax.tree_util.tree_map(jnp.asarray, random_singular(0, args.batch, duration=args.duration))
    kg = jnp.full(args.batch, 1.5) if args.nric else None
    theta, refs = problem.theta0(), jnp.ones(2)
    fwd, c_s = timed_compile(jax.jit(lambda th: problem.metrics(th, trajs, kg, checkpoint=False)), theta)
    t_fwd, _ = median_time(lambda: jax.block_until_ready(fwd(theta)), args.repeats)
    print(f"forward rollout of {args.batch} paths x {trajs.t.shape[1]} steps: {t_fwd * 1e3:.1f} ms "
          f"(median of {args.repeats}; compile {c_s:.1f} s)")
    for d, cfg in cfgs.items():
        p, opt = make_problem(cfg), _optimizer(cfg)
        state, mult = opt.init(theta), initial_multipliers(cfg, args.batch)
        step, c_s = timed_compile(make_step(p, opt), theta, state, mult, trajs, refs, kg)
        t, _ = median_time(lambda: jax.block_until_ready(step(theta, state, mult, trajs, refs, kg)), args.repeats)
        print(f"gradient step, descent {d!r}: {t * 1e3:.1f} ms = {t / t_fwd:.2f} forward rollouts "
              f"(compile {c_s:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
