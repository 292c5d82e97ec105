"""Throughput of the rolled-out FDC step, the gradient of a long rollout, and the Python peers.

    python benchmarks/bench_rollout.py [--steps 2000] [--batch 1 1024] [--dtype float64 float32]
        [--backend auto] [--devices 2] [--grad-batch 64] [--grad-steps 20000] [--peer-steps 2000]
        [--skip-grad] [--skip-lapack]

Prints the machine line and the load, then one row per (variant, dtype, batch): compile seconds,
steps/s (batch x steps / median wall time, compilation excluded), the ratio to the MuJoCo C peer,
and the achieved GFLOP/s (XLA's cost-analysis FLOPs of one step x steps/s) beside the CPU's
nominal peak. Variants: "nominal" is FDC+SPD+JD+CFS on the nominal plant (the paper's
simulations); "nric" adds the NRIC loop and the real plant; "nominal-lapack" is the nominal step
with the LAPACK solve and det that `fdc_jax.model.linalg` replaces (the baseline of the kernels);
with `--devices N` (N host devices, `fdc_jax.common.devices.set_cpu_devices`, one per core)
"nominal/Nd" shards the batch over them. The peers (`fdc_jax.sim.numpy_peer` over MuJoCo C,
`fdc_jax.sim.pinocchio_peer` over Pinocchio, skipped if it is not installed) run in the same
process as the baselines of the ratios. The gradient row is d(loss)/d(f_cut, b0, a, K scale) through a
checkpointed rollout (chunks of 100 steps), with its time, the forward time and XLA's memory
estimate. The problem (circle, batched gains, loss, LAPACK baseline) is `fdc_jax.sim.benchmark_problem`'s.
"""

from __future__ import annotations

import argparse
import sys

if "--devices" in sys.argv:  # host devices must be set before JAX starts
    from fdc_jax.common.devices import set_cpu_devices
    set_cpu_devices(sys.argv[sys.argv.index("--devices") + 1])

import jax  # noqa: E402

# float64 needs x64; a float32-only run keeps it off so that no default-dtype constant promotes.
jax.config.update("jax_enable_x64", "float32" not in sys.argv or "float64" in sys.argv)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from fdc_jax.common.benchmarking import (cpu_peak_gflops, load_line, machine, median_time,  # noqa: E402
                                         timed_compile)
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.model.robot import load_robot  # noqa: E402
from fdc_jax.sim import numpy_peer  # noqa: E402
from fdc_jax.sim.benchmark_problem import (batch_gains, circle, lapack_reference, problem_models,  # noqa: E402
                                           scaled_gains_loss)
from fdc_jax.sim.rollout import simulate  # noqa: E402


def bench_forward(variant, dtype, B, steps, backend, repeats, dec=100, devices=1):
    """(compile s, steps/s, metrics, FLOPs per step) of `variant` at batch B over `devices`."""
    dt_ = jnp.dtype(dtype)
    nom, real, lim = problem_models(dt_)
    traj = circle(nom, steps)
    cfg = mode("JD+CFS", nric=(variant == "nric"), backend=backend)
    f = jax.jit(jax.vmap(lambda g: simulate(nom, g, traj, cfg, lim, real=real, decimation=dec)[0]))
    gb = batch_gains(paper(), B, dt_)
    if devices > 1:
        mesh = jax.sharding.Mesh(np.array(jax.devices()[:devices]), ("batch",))
        gb = jax.device_put(gb, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch")))
    compiled, tc = timed_compile(f, gb)
    jax.block_until_ready(compiled(gb))
    med, _ = median_time(lambda: jax.block_until_ready(compiled(gb)), repeats)
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, (list, tuple)) else ca
    # The scan body is counted once: its FLOPs over the (per-device) batch are those of one step.
    flops = ca.get("flops", 0.0) / (B / devices)
    return tc, B * steps / med, compiled(gb), flops


def bench_grad(dtype, B, steps, backend, dec=100):
    dt_ = jnp.dtype(dtype)
    nom, _, lim = problem_models(dt_)
    traj = circle(nom, steps)
    cfg = mode("JD+CFS", saturation="smooth", backend=backend)
    loss = scaled_gains_loss(nom, batch_gains(paper(), B, dt_), traj, cfg, lim, dec)
    theta = jnp.zeros(4, dt_)
    fwd, tcf = timed_compile(jax.jit(loss), theta)
    grad, tcg = timed_compile(jax.jit(jax.grad(loss)), theta)
    jax.block_until_ready(fwd(theta))
    jax.block_until_ready(grad(theta))
    tf, _ = median_time(lambda: jax.block_until_ready(fwd(theta)), 3)
    tg, _ = median_time(lambda: jax.block_until_ready(grad(theta)), 3)
    mem = None
    try:
        ma = grad.memory_analysis()
        mem = (ma.temp_size_in_bytes + ma.argument_size_in_bytes + ma.output_size_in_bytes) / 2**30
    except Exception:  # not every backend reports it
        pass
    return tcf, tcg, tf, tg, mem


def bench_peer(steps, kind="mujoco"):
    """Steps/s of a Python peer loop (kind "mujoco" or "pinocchio"); None if Pinocchio is absent."""
    if kind == "pinocchio":
        from fdc_jax.sim import pinocchio_peer
        if pinocchio_peer.unavailable():
            print(pinocchio_peer.unavailable())
            return None
        terms = pinocchio_peer.PinocchioTerms()
    else:
        terms = numpy_peer.MujocoTerms()
    nom = load_robot()
    traj = circle(nom, steps)
    g = paper()
    args = (np.asarray(traj.q0), np.asarray(traj.p), np.asarray(traj.R), np.asarray(traj.v),
            np.asarray(traj.w), np.asarray(g.K), np.asarray(g.D), 50.0, 0.04, 100.0)
    med, _ = median_time(lambda: numpy_peer.peer_rollout(*args, saturation="continuous", terms=terms), 3)
    return steps / med


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 1024])
    ap.add_argument("--dtype", nargs="+", default=["float64", "float32"])
    ap.add_argument("--variant", nargs="+", default=["nominal", "nric"])
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--devices", type=int, default=1, help="also shard the largest batch over N host devices")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--grad-batch", type=int, default=64)
    ap.add_argument("--grad-steps", type=int, default=20000)
    ap.add_argument("--skip-grad", action="store_true")
    ap.add_argument("--skip-lapack", action="store_true", help="skip the nominal-lapack baseline row")
    ap.add_argument("--peer-steps", type=int, default=2000)
    ap.add_argument("--compile-steps", type=int, default=20000,
                    help="also report the compile time of a rollout this long (nric, batch 256)")
    args = ap.parse_args(argv)
    print(machine(), f"backend={args.backend}", load_line())
    for dtype in args.dtype:
        peak, how = cpu_peak_gflops(dtype)
        print(f"nominal CPU peak {dtype}: {peak:,.0f} GFLOP/s ({how})")
    peer = bench_peer(args.peer_steps) if args.peer_steps else None
    if peer:
        print(f"peer NumPy + MuJoCo C loop (float64, one trajectory): {peer:,.0f} steps/s")
    pin_peer = bench_peer(args.peer_steps, "pinocchio") if args.peer_steps else None
    if pin_peer:
        print(f"peer NumPy + Pinocchio loop (float64, one trajectory): {pin_peer:,.0f} steps/s")
    print(f"{'variant':15s} {'dtype':8s} {'batch':>7s} {'compile_s':>9s} {'steps/s':>14s} {'x mujoco':>8s} "
          f"{'x pin':>8s} {'kFLOP/step':>10s} {'GFLOP/s':>8s} {'% peak':>7s}", flush=True)

    def row(name, dtype, B, devices=1, lapack=False):
        if lapack:
            with lapack_reference():
                tc, sps, _, flops = bench_forward("nominal", dtype, B, args.steps, args.backend, args.repeats)
        else:
            variant = name.split("/")[0]
            tc, sps, _, flops = bench_forward(variant, dtype, B, args.steps, args.backend, args.repeats,
                                              devices=devices)
        gf = flops * sps / 1e9
        r1 = f"{sps / peer:8.1f}" if peer else f"{'':8s}"
        r2 = f"{sps / pin_peer:8.1f}" if pin_peer else f"{'':8s}"
        print(f"{name:15s} {dtype:8s} {B:7d} {tc:9.2f} {sps:14,.0f} {r1} {r2} {flops / 1e3:10.1f} {gf:8.2f} "
              f"{100 * gf / cpu_peak_gflops(dtype)[0]:6.2f}%", flush=True)

    for dtype in args.dtype:
        for variant in args.variant:
            for B in args.batch:
                row(variant, dtype, B)
            if args.devices > 1:
                row(f"{variant}/{args.devices}d", dtype, max(args.batch), devices=args.devices)
        if not args.skip_lapack and "nominal" in args.variant:
            row("nominal-lapack", dtype, max(args.batch), lapack=True)
    if args.compile_steps:
        tc, _, _, _ = bench_forward("nric", args.dtype[0], 256, args.compile_steps, args.backend, 1)
        print(f"compile of a {args.compile_steps}-step rollout (nric, {args.dtype[0]}, batch 256): {tc:.2f} s",
              flush=True)
    if not args.skip_grad:
        for dtype in args.dtype:
            tcf, tcg, tf, tg, mem = bench_grad(dtype, args.grad_batch, args.grad_steps, args.backend)
            memtxt = f"{mem:.2f} GiB" if mem is not None else "n/a"
            print(f"gradient {dtype} batch={args.grad_batch} steps={args.grad_steps}: forward {tf:.3f} s, "
                  f"gradient {tg:.3f} s ({tg / tf:.1f}x forward), compile fwd {tcf:.1f} s grad {tcg:.1f} s, "
                  f"memory {memtxt}", flush=True)
    print(load_line())


if __name__ == "__main__":
    main()
