"""What the compiled robot terms and FDC step are made of: HLO op counts, fusions, custom calls.

    python benchmarks/profile_terms.py [--batch 64] [--step-batch 1024] [--skip-mjx]

Part 1 lowers `vmap(robot_terms)` for each backend, compiles it, and counts the optimised HLO's
instructions by opcode (gathers, scatters, dynamic slices, loops, fusions, custom calls, dots),
plus the time of one batched evaluation. Gathers and scatters with computed indices (MJX's
`scan.body_tree` indexes bodies, joints and dofs through `take`/`.at[]` on the model's id arrays)
become scalar loops on the CPU backend once vmapped; the serial-chain backend unrolls the 6 links
in Python, so every index is static and XLA fuses the arithmetic across the batch.

Part 2 compiles one vmapped nominal FDC step (SPD + JD + CFS, chain backend, float64) twice: with
the unrolled kernels of `fdc_jax.model.linalg` (the library) and with the LAPACK solve and det
they replace (`jax.scipy.linalg.cho_solve`, `jnp.linalg.det`), and prints the same counts and
XLA's cost-analysis FLOPs per step. A LAPACK custom call runs once per batch member.
"""

from __future__ import annotations

import argparse
import time

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

from fdc_jax.common.benchmarking import hlo_counts, load_line, machine  # noqa: E402
from fdc_jax.sim.benchmark_problem import lapack_reference  # noqa: E402
from fdc_jax.model.terms import robot_terms  # noqa: E402
from fdc_jax.model.robot import load_robot  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.fdc import fdc_step, init_state  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.control.targets import TargetSample  # noqa: E402

WATCH = ("gather", "scatter", "dynamic-slice", "dynamic-update-slice", "while", "fusion", "custom-call",
         "dot", "sort")


def _row(name, ops, extra=""):
    return f"{name:8s} {sum(ops.values()):12d} " + " ".join(f"{ops.get(w, 0):8d}" for w in WATCH) + extra


def profile_terms(robot, batch, backends):
    q = jnp.tile(jnp.array([0.1, 0.2, -1.5, 0.3, -1.4, 0.2]), (batch, 1))
    qd = jnp.full((batch, 6), 0.3)
    print(f"robot terms, vmapped over {batch} states")
    print(f"{'backend':8s} {'instructions':>12s} " + " ".join(f"{w:>8s}" for w in WATCH) + f" {'us/batch':>10s}")
    for backend in backends:
        f = jax.jit(jax.vmap(lambda a, b: robot_terms(robot, a, b, backend=backend)))
        compiled = f.lower(q, qd).compile()
        jax.block_until_ready(compiled(q, qd))
        t0 = time.perf_counter()
        for _ in range(20):
            jax.block_until_ready(compiled(q, qd))
        us = (time.perf_counter() - t0) / 20 * 1e6
        print(_row(backend, hlo_counts(compiled), f" {us:10.0f}"))


def step_program(robot, batch):
    """The compiled vmapped nominal FDC step (SPD + JD + CFS) at `batch` states, and its inputs."""
    cfg = mode("JD+CFS", backend="chain")
    g = paper()
    state = init_state(jnp.array([0.1, 0.2, -1.5, 0.3, -1.4, 0.2]))
    z = jnp.zeros(3)
    target = TargetSample(p=jnp.array([0.3, 0.1, 0.6]), R=jnp.eye(3), v=z, w=z, a=z, dw=z)
    states = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), state)
    f = jax.jit(jax.vmap(lambda s: fdc_step(robot, None, g, cfg, s, target)))
    return f.lower(states).compile()


def profile_step(robot, batch):
    print(f"nominal FDC step (SPD + JD + CFS, chain, float64), vmapped over {batch} states")
    print(f"{'solve':8s} {'instructions':>12s} " + " ".join(f"{w:>8s}" for w in WATCH) + f" {'kFLOP/step':>10s}")
    for name in ("kernels", "lapack"):
        if name == "lapack":
            with lapack_reference():
                compiled = step_program(robot, batch)
        else:
            compiled = step_program(robot, batch)
        ca = compiled.cost_analysis()
        ca = ca[0] if isinstance(ca, (list, tuple)) else ca
        print(_row(name, hlo_counts(compiled), f" {ca.get('flops', 0.0) / batch / 1e3:10.1f}"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--step-batch", type=int, default=1024)
    ap.add_argument("--skip-mjx", action="store_true")
    args = ap.parse_args(argv)
    print(machine(), load_line())
    robot = load_robot()
    profile_terms(robot, args.batch, ("chain",) if args.skip_mjx else ("chain", "mjx"))
    profile_step(robot, args.step_batch)


if __name__ == "__main__":
    main()
