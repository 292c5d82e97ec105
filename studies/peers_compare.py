"""FDC (governor) beside its peers on random singular crossings of the Indy7, UR5e and Panda.

    python studies/peers_compare.py [--paths 1] [--arms indy7,ur5e,panda] [--kinds wrist,elbow,shoulder]
                                    [--plant nominal|real] [--out DIR] [--resume]

Per arm, kind and speed (one pass of 1.0, 0.6 or 0.3 s in 1.2 s), `--paths` `singular_line`s through
singular postures of the models' comments (Indy7: its random family's), at 0.5x and 1x the arm's
limits, on the nominal plant or (`--plant real`) on the arm's real plant (`real_plant_for`: the Indy7's
models/indy7_real.xml, a derived one elsewhere) driven through NRIC toward each controller's joint
reference (FDC's: its nominal robot). FDC: `recommendation` for the limits (JD+CFS, governor "clip",
margin 0.95); QP peers: 0.95 x the same limits, on the real plant FDC's NRIC gains (`qp_peer_gains`);
the other peers their documented gains for the plant. Wall per path: a vmapped batch / its size,
compile apart; Pink and Drake path by path (Python loop plus replay).

Your own arm: give its MJCF or URDF in `--arms` (with `<model>_limits.json` beside it): `--paths`
crossings of each singular kind found in its model, at 0.3, 0.6 and 0.9 of its limits. Each arm's rows are
recorded in DIR/stages/ as it ends; `--resume` after a kill keeps them and runs the other arms."""

import argparse
import json
from pathlib import Path

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)
from fdc_jax.control import baselines as B  # noqa: E402
from fdc_jax.sim.trajectories import KINDS  # noqa: E402
from fdc_jax.studies.peers_study import arm_model, run_arm  # noqa: E402
from fdc_jax.studies.stages import Stages  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for flag, default in (("--paths", 1), ("--seed", 0), ("--arms", "indy7,ur5e,panda"), ("--out", "studies/results/peers"),
                          ("--kinds", "wrist,elbow,shoulder"),  # "none": away from singularities
                          ("--plant", "nominal"),  # "real": the arm's real plant through NRIC
                          ("--controllers", "fdc+governor,qp,pink,dls,dls_adaptive,jt,hinf")):
        ap.add_argument(flag, type=type(default), default=default)
    ap.add_argument("--resume", action="store_true", help="after a kill: keep the arms DIR/stages/ recorded")
    a = ap.parse_args(argv)
    if a.plant not in B.PLANTS:
        ap.error(f"--plant must be one of {', '.join(B.PLANTS)}, got {a.plant!r}")
    if a.paths < 1 or set(a.kinds.split(",")) - {"none", *KINDS}:
        ap.error(f"need --paths >= 1 and --kinds among none, {', '.join(KINDS)}; got {a.paths}, {a.kinds!r}")
    if lost := [m for m in a.arms.split(",") if not arm_model(m).is_file()]:
        ap.error(f"--arms: no model for {lost[0]!r} (a name of models/ or an MJCF / URDF path)")
    (out := Path(a.out)).mkdir(parents=True, exist_ok=True)
    stages, rows = Stages(out, {k: v for k, v in vars(a).items() if k not in ("out", "resume")}, a.resume), []
    for arm in a.arms.split(","):  # one stream per arm: --arms X alone draws the same paths for X
        if (done := stages.get(f"arm {arm}")) is None:  # each arm recorded as it ends: --resume skips it
            rng = np.random.default_rng([a.seed, sum(map(ord, arm))])
            stages.put(f"arm {arm}", done := run_arm(arm, a.paths, rng, a.controllers.split(","),
                                                     a.kinds.split(","), a.plant))
        rows += done
        (out / "rows.json").write_text(json.dumps(rows, indent=1) + "\n")  # after each arm: partial results survive
    print(f"wrote {out / 'rows.json'}: {len(rows)} rows")


if __name__ == "__main__":
    main()
