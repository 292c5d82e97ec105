"""The NumPy + MuJoCo C peer of the FDC step (`fdc_jax.sim.numpy_peer`) from the command line.

    python benchmarks/peer_numpy.py [--steps 4000] [--repeats 3] [--gain-sweep]

Times the peer on a regulation step of (5, 5, 5) cm from home with the gains of eq. (23) and prints
its metrics; `--gain-sweep` also runs the Fig. 4 sweep of SPD against explicit PD.
"""

from __future__ import annotations

import argparse

import numpy as np

from fdc_jax.common.benchmarking import machine, median_time
from fdc_jax.sim import numpy_peer as peer


def _gain_sweep(steps: int, terms: peer.MujocoTerms) -> None:
    """Final error of SPD and explicit PD for K = k I, D = 10 dt K (the experiment of Fig. 4).

    `diverged` means the state went non-finite; a qd_ratio far above 1 means it is on its way.
    """
    q0 = peer.home_q()
    tgt = peer.regulation_targets(q0, (0.05, 0.05, 0.05), steps, terms)
    print(f"regulation {steps * peer.DT:.3f} s, K = k I, D = 10 dt K, no damping/saturation")
    print(f"{'k':>10s} {'impedance':>9s} {'final_mm':>12s} {'qd_ratio':>10s} {'qdd_ratio':>10s} diverged")
    for k in (100.0, 500.0, 1e3, 1e4, 1e6):
        for imp in peer.IMPEDANCES:
            K = k * np.ones(6)
            r = peer.peer_rollout(q0, **tgt, K=K, D=10 * peer.DT * K, b0=0.0, a=1.0, f_cut=np.inf,
                             impedance=imp, joint_damping=False, terms=terms)["metrics"]
            print(f"{k:10.0f} {imp:>9s} {r['pos_err_final_mm']:12.4g} {r['qd_ratio_max']:10.3g} "
                  f"{r['qdd_ratio_max']:10.3g} {r['diverged']}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--f-cut", type=float, default=100.0, help="[N]")
    ap.add_argument("--gain-sweep", action="store_true", help="also run the Fig. 4 gain sweep")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        raise ValueError("--steps and --repeats must be positive")
    print(machine())
    terms = peer.MujocoTerms()
    run, out = peer.regulation_run(terms, args.steps, args.f_cut), {}
    med, _ = median_time(lambda: out.update(log=run()), args.repeats)
    mt = out["log"]["metrics"]
    print(f"peer numpy+mujoco-C  SPD+JD+CFS(continuous, f_cut={args.f_cut:g} N)  "
          f"steps={args.steps}  median={med:.3f}s  steps/s={args.steps / med:,.0f}")
    print("metrics " + " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                for k, v in mt.items()))
    if args.gain_sweep:
        _gain_sweep(400, terms)


if __name__ == "__main__":
    main()
