"""Robot-term evaluations per second inside a lax.scan, per backend, dtype and batch size.

    python benchmarks/bench_terms.py [--steps 2000] [--batch 1 64 256 1024] [--backend chain mjx]
                                     [--dtype float64 float32]

Each scan step evaluates every RobotTerms field at a (q, qdot) that depends on the previous step
(so XLA cannot hoist the work out of the loop). Compile time is reported separately.
"""

from __future__ import annotations

import argparse
import sys

import jax  # noqa: E402

# float64 needs x64; a float32-only run keeps it off so that no default-dtype constant promotes.
jax.config.update("jax_enable_x64", "float32" not in sys.argv or "float64" in sys.argv)
import jax.numpy as jnp  # noqa: E402

from fdc_jax.common.benchmarking import machine, median_time, timed_compile  # noqa: E402
from fdc_jax.model.terms import robot_terms  # noqa: E402
from fdc_jax.model.robot import load_robot  # noqa: E402


def make_scan(robot, backend, steps):
    def one(q, qd):
        t = robot_terms(robot, q, qd, backend=backend)
        s = (t.p.sum() + t.J.sum() + t.Jdot_qdot.sum() + t.M.sum() + t.coriolis.sum()
             + t.gravity.sum() + t.det_J + t.R.sum())
        return q + 1e-6 * jnp.tanh(s), qd

    def run(q0, qd0):
        def body(c, _):
            return jax.vmap(one)(*c), None
        (q, qd), _ = jax.lax.scan(body, (q0, qd0), None, length=steps)
        return q
    return jax.jit(run)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 64, 256, 1024])
    ap.add_argument("--backend", nargs="+", default=["chain", "mjx"])
    ap.add_argument("--dtype", nargs="+", default=["float64", "float32"])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(machine())
    print(f"{'backend':8s} {'dtype':8s} {'batch':>7s} {'compile_s':>10s} {'evals/s':>14s}")
    for dtype in args.dtype:
        dt = jnp.dtype(dtype)
        robot = load_robot(dtype=dt)
        for backend in args.backend:
            for b in args.batch:
                q0 = jnp.tile(jnp.array([0.1, 0.2, -1.5, 0.3, -1.4, 0.2], dt), (b, 1))
                qd0 = jnp.full((b, 6), 0.3, dt)
                run = make_scan(robot, backend, args.steps)
                compiled, tc = timed_compile(run, q0, qd0)
                compiled(q0, qd0).block_until_ready()
                med, _ = median_time(lambda: compiled(q0, qd0).block_until_ready(), args.repeats)
                print(f"{backend:8s} {dtype:8s} {b:7d} {tc:10.2f} {b * args.steps / med:14,.0f}", flush=True)


if __name__ == "__main__":
    main()
