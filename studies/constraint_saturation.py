"""Where the constraint saturation guarantees eq. (3) on the nominal plant, and where it cannot.

    python studies/constraint_saturation.py [--duration 3] [--scale 0.5] [--margin 0.98] [--out DIR]

For the three Fig. 8 lines and the paper's gains (eq. 23, f_cut = 300 N as the cap), runs JD+CFS
with the continuous saturation, "constraint" and "constraint_smooth" against scale x eq. (24), and
re-derives at every step of each constraint rollout whether the interval of spring scales was
non-empty (`fdc_jax.control.constraint`), and how large the damping part q_0 alone was. Writes
DIR/constraint_saturation.csv and prints it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--margin", type=float, default=0.98)
    ap.add_argument("--out", default="out/constraint_saturation")
    args = ap.parse_args(argv)
    if not (args.duration > 0 and 0 < args.scale and 0 < args.margin <= 1):
        ap.error(f"need --duration > 0, --scale > 0, 0 < --margin <= 1; got {args.duration}, {args.scale}, "
                 f"{args.margin}")
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np
    import pandas as pd
    from fdc_jax.control.config import mode
    from fdc_jax.control.constraint import joint_limit_rows, scale_interval
    from fdc_jax.control.fdc import fdc
    from fdc_jax.control.gains import paper
    from fdc_jax.control.impedance import pose_error, stable_pd_affine
    from fdc_jax.control.limits import Limits, paper_limits
    from fdc_jax.control.reshaping import joint_damping
    from fdc_jax.model.robot import load_robot
    from fdc_jax.model.terms import robot_terms
    from fdc_jax.sim.rollout import simulate
    from fdc_jax.sim.trajectories import singular_paths

    nominal, gains = load_robot(), paper()
    lim = paper_limits()
    limits = Limits(lim.qd_max * args.scale, lim.qdd_max * args.scale)

    @jax.jit
    def interval(q, qd, target):
        tn = robot_terms(nominal, q, qd)
        e, edot = pose_error(target, tn, qd)
        b = joint_damping(tn.det_J, gains.b0, gains.a)
        q0, q1 = stable_pd_affine(tn, qd, gains.K, e, gains.D, edot, b, 0.0005)
        ke = jnp.linalg.norm(gains.K * e)
        cap = jnp.minimum(1.0, gains.f_cut / jnp.maximum(ke, 1e-300))
        lo_j, hi_j = scale_interval(*joint_limit_rows(q0, q1, qd, limits.qd_max, limits.qdd_max, 0.0005, args.margin))
        return (jnp.maximum(0.0, jnp.max(lo_j)) <= jnp.minimum(cap, jnp.min(hi_j)),
                jnp.max(jnp.abs(q0) / limits.qdd_max))

    rows = []
    for name, tr in singular_paths(duration=args.duration).items():
        tr = jax.tree_util.tree_map(jnp.asarray, tr)
        for sat in ("continuous", "constraint", "constraint_smooth"):
            cfg = mode("JD+CFS", saturation=sat, margin=args.margin)
            m, log = jax.jit(lambda g, t: simulate(fdc(nominal, None, g, cfg, limits), t, limits))(gains, tr)
            ok, q0_peak = jax.vmap(interval)(log.q, log.qd, jax.tree_util.tree_map(lambda x: x, tr.samples()))
            rows.append({"path": name, "saturation": sat, "pos_err_rms_mm": float(m.pos_err_rms_mm),
                         "qd_ratio_max": float(m.qd_ratio_max), "qdd_ratio_max": float(m.qdd_ratio_max),
                         "steps_guaranteed": float(np.mean(np.asarray(ok))),
                         "damping_alone_qdd_ratio_max": float(np.max(np.asarray(q0_peak)))})
            print(rows[-1], flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame(rows)
    df.to_csv(out / "constraint_saturation.csv", index=False)
    print(df.to_string(index=False))


if __name__ == "__main__":
    sys.exit(main())
