"""A trial, measured and not kept: J^T D J of the stable PD as a fused product and sum.

    python benchmarks/fused_products_trial.py [--variant nominal nric] [--batch 1024] [--steps 500]
        [--rounds 2]

`stable_pd_mass` (eq. 12) forms M + dt J^T D J with `(J.T * D) @ J`, which a vmapped batch runs
as a batch of 6 x 6 dots. Written as `sum(J[:, :, None] * (D J)[:, None, :], axis=0)`, the same
product is one elementwise fusion and a reduction. This script times the FDC rollout of
`bench_rollout.py` (circle, JD+CFS, gains batched over f_cut, float64) with each form in one
process, alternating them `--rounds` times, and prints the ratios (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_rollout as br  # noqa: E402
from _common import machine  # noqa: E402
import fdc_jax.control.impedance as impedance  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.model.robot import REAL_MODEL, load_robot  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402

LIBRARY = impedance.stable_pd_mass


def fused_mass(terms, D, b, dt, implicit_damping=True):
    """`stable_pd_mass` with J^T D J as an elementwise product and a sum over the task axis."""
    J = terms.J
    Mbar = terms.M + dt * jnp.sum(J[:, :, None] * (D[:, None] * J)[:, None, :], axis=0)
    return Mbar + dt * b * jnp.eye(J.shape[1], dtype=J.dtype) if implicit_damping else Mbar


def rate(variant, B, steps, mass):
    """(steps/s, metrics) of the rollout with `stable_pd_mass` replaced by `mass` while tracing."""
    nom, real = load_robot(), load_robot(REAL_MODEL)
    traj = br.circle(nom, steps)
    cfg = mode("JD+CFS", nric=(variant == "nric"), backend="chain")
    gb = br.batch_gains(paper(), B, jnp.float64)
    impedance.stable_pd_mass = mass
    try:
        f = jax.jit(jax.vmap(lambda g: simulate(nom, g, traj, cfg, paper_limits(), real=real,
                                                decimation=100)[0])).lower(gb).compile()
    finally:
        impedance.stable_pd_mass = LIBRARY
    out = jax.block_until_ready(f(gb))
    ts = []
    for _ in range(5):
        t = time.perf_counter()
        jax.block_until_ready(f(gb))
        ts.append(time.perf_counter() - t)
    return B * steps / float(np.median(ts)), out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", nargs="+", default=["nominal", "nric"])
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args(argv)
    print(machine(), flush=True)
    print(f"{'variant':8s} {'round':>5s} {'dot steps/s':>12s} {'fused steps/s':>14s} {'ratio':>6s} {'max rel diff':>12s}")
    for variant in a.variant:
        for k in range(a.rounds):
            (r0, m0), (r1, m1) = rate(variant, a.batch, a.steps, LIBRARY), rate(variant, a.batch, a.steps, fused_mass)
            diff = max(float(np.max(np.abs(np.asarray(x, float) - np.asarray(y, float))
                                    / (1e-300 + np.abs(np.asarray(x, float)) + np.abs(np.asarray(y, float)))))
                       for x, y in zip(jax.tree_util.tree_leaves(m0), jax.tree_util.tree_leaves(m1)))
            print(f"{variant:8s} {k + 1:5d} {r0:12,.0f} {r1:14,.0f} {r1 / r0:6.2f} {diff:12.1e}", flush=True)


if __name__ == "__main__":
    main()
