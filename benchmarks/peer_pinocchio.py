"""The Pinocchio peer of the FDC step (`fdc_jax.sim.pinocchio_peer`) from the command line.

    python benchmarks/peer_pinocchio.py [--steps 4000] [--repeats 3]

Prints the largest difference of any robot term against MuJoCo C, then times the NumPy step over
Pinocchio's terms on a regulation step of (5, 5, 5) cm from home. Without Pinocchio (the optional
`bench` extra) or the reference URDF it prints one line and exits 0.
"""

from __future__ import annotations

import argparse

from fdc_jax.common.benchmarking import machine, median_time
from fdc_jax.sim import numpy_peer, pinocchio_peer


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--f-cut", type=float, default=100.0, help="[N]")
    args = ap.parse_args(argv)
    if pinocchio_peer.unavailable():
        print(pinocchio_peer.unavailable())
        return
    print(machine(), f"pinocchio={pinocchio_peer.pin.__version__}")
    worst = pinocchio_peer.check_against_mujoco()
    print(f"largest term difference Pinocchio vs MuJoCo C over 20 states: {worst:.2e}")
    run = numpy_peer.regulation_run(pinocchio_peer.PinocchioTerms(), args.steps, args.f_cut)
    med, _ = median_time(run, args.repeats)
    print(f"peer numpy+pinocchio  SPD+JD+CFS(continuous, f_cut={args.f_cut:g} N)  steps={args.steps}  "
          f"median={med:.3f}s  steps/s={args.steps / med:,.0f}")


if __name__ == "__main__":
    main()
