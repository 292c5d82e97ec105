"""The Indy7's governor held-out check of the derived gains (our sizing rule), on a small held-out set.

    python studies/sizing_indy7.py [--out DIR] [--per-kind 3] [--seed 20261215]

As studies/holdout.py (config holdout.toml: its held-out seeds, payloads 0-3 kg, the real plant
models/indy7_real.xml through NRIC, the clip governor at margin 0.95) but `per_kind` random
crossings of 4 s per singularity type and the Fig. 7 path (6 s, 1 kg): the share of paths inside
s x eq. (24) and the mean RMS position error, for the paper's gains and the derived ones, s = 0.5, 0.75.
Writes DIR/indy7_heldout.json.
"""

from __future__ import annotations

import argparse
import functools
import json
import subprocess
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from fdc_jax.control import sizing  # noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.gains import paper  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.model.robot import load_robot, with_payload  # noqa: E402
from fdc_jax.sim import trajectories as tj  # noqa: E402
from fdc_jax.sim.rollout import simulate  # noqa: E402
from fdc_jax.studies.recommended import recommendation  # noqa: E402


@functools.partial(jax.jit, static_argnames="cfg")
def real_batch(robot, real, g, trajs, kg, lim, cfg):
    one = lambda tr, m: simulate(robot, g, tr, cfg, lim, real=with_payload(real, m), decimation=tr.t.shape[0])[0]
    return jax.vmap(one)(trajs, kg)


def cmd_indy7(args):
    """The Indy7's governor held-out check on a small set: real plant through NRIC, payloads 0-3 kg."""
    robot, real = load_robot("models/indy7.xml"), load_robot("models/indy7_real.xml")
    rng, rows = np.random.default_rng(args.seed), []
    constants = sizing.FITTED
    if args.constants:  # the constants of a sizing_fit.py run (its fit on all arms)
        c = json.loads(Path(args.constants).read_text())["folds"]["all"]
        constants = constants._replace(a_scale=c["a_scale"], b0_scale=c["b0_scale"], f_cut_scale=c["f_cut_scale"])
    sets = [tj.random_singular(args.seed + 1000 + k, args.per_kind, duration=4.0, kinds=(kind,))
            for k, kind in enumerate(("wrist", "elbow", "shoulder"))]
    held = {"crossings": jax.tree_util.tree_map(lambda *x: jnp.concatenate([jnp.asarray(v) for v in x]), *sets),
            "nonsingular": tj.stack([tj.nonsingular(robot, duration=6.0)])}
    kg = {"crossings": rng.uniform(0, 3, 3 * args.per_kind), "nonsingular": np.ones(1)}
    for sc in (0.5, 0.75):
        lim = paper_limits().scaled(sc)
        cfg = mode("JD+CFS", nric=True, governor="clip", margin=0.95)
        derived, pg = recommendation(lim, robot=robot, constants=constants).gains, paper()
        for name, g in (("paper+governor", pg), ("derived", derived),  # and each half of the derived set:
                        ("derived reshaping, eq. (25) NRIC", derived.replace(Ka=pg.Ka, Kp=pg.Kp, Ki=pg.Ki)),
                        ("paper reshaping, derived NRIC", pg.replace(Ka=derived.Ka, Kp=derived.Kp, Ki=derived.Ki))):
            for part, trajs in held.items():
                m = jax.device_get(real_batch(robot, real, g, trajs, jnp.asarray(kg[part]), lim, cfg))
                inside = (~m.diverged) & (m.qd_ratio_max <= 1) & (m.qdd_ratio_max <= 1)
                rows.append({"scale": sc, "gains": name, "paths": part, "n": int(inside.size),
                             "inside": float(inside.mean()), "pos_err_rms_mm": float(np.mean(m.pos_err_rms_mm))})
                print(rows[-1], flush=True)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    (Path(args.out) / "indy7_heldout.json").write_text(json.dumps({"seed": args.seed, "per_kind": args.per_kind,
                                                                  "commit": commit, "constants": constants._asdict(), "rows": rows}, indent=1))


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--out", default="studies/results/sizing_fit")
    p.add_argument("--seed", type=int, default=20261215)  # studies/configs/holdout.toml's held-out seeds
    p.add_argument("--per-kind", type=int, default=3)
    p.add_argument("--constants", help="fit.json of studies/sizing_fit.py (default: sizing.FITTED)")
    args = p.parse_args()
    if args.per_kind < 1 or (args.constants and not Path(args.constants).is_file()):
        p.error(f"need --per-kind >= 1 and an existing --constants file; got {args.per_kind}, {args.constants!r}")
    cmd_indy7(args)
