"""Fidelity study: where Table I's error comes from, NRIC gains by the H-infinity PID rule, and
eq. (16)'s joint damping taken explicitly. docs/design.md and the Table I budget of docs/paper.md cite it.

    python studies/fidelity.py [--out studies/results/fidelity] [--quick]

1. Error budget of Table I (non-singular path, FDC+SPD and H-infinity PID, real plant started held):
   the nominal plant alone; the real plant's inertia without friction or payload; + Coulomb friction
   and joint damping; + the 1 kg payload (the committed real plant); the same started at rest
   instead of held (the step-0 release of the gravity mismatch).
2. NRIC gains by the rule of the H-infinity PID ([13], [22]): Ki = Kp^2 / 4 (a critically damped
   error, inside the stability condition Kp^2 > 2 Ki), and Ka = w M_real(home) (one velocity-loop
   bandwidth w on every joint) with Kp = w / 10, for w = 200, 400, 800 1/s; Table I and the Fig. 8
   lines with them. The H-infinity PID is run with K = the same Ka.
3. Eq. (16) explicit (-b qdot, as printed) against implicit (-b (qdot + dt qddot)) on the Fig. 5
   and Fig. 8 paths at b0 = 50 and 166 N m s/rad, with the frozen-coefficient stability measure
   lambda_max(dt Mbar^-1 (J^T (D + dt K) J + b I)) of the explicit velocity update (stable < 2).

Writes OUT/summary.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

from fdc_jax.common.files import ensure_writable_dir, write_json  # noqa: E402
from fdc_jax.control.config import DT  # noqa: E402
from fdc_jax.model.robot import REAL_MODEL, load_robot  # noqa: E402
from fdc_jax.paper.fidelity_study import budget, damping_forms, nric_rule  # noqa: E402
from fdc_jax.sim import trajectories  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="studies/results/fidelity")
    ap.add_argument("--quick", action="store_true", help="short paths (a smoke run, not the results)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    ensure_writable_dir(out)
    nominal, real = load_robot(), load_robot(REAL_MODEL)
    d = 0.25 if args.quick else 1.0
    ns = trajectories.nonsingular(nominal, duration=6.0 * d)
    sp = trajectories.singular_paths(nominal, duration=6.0 * d)
    summary = {"settings": {"quick": args.quick, "dt": DT, "device": str(jax.devices()[0]), "x64": True,
                            "real_plant_start": "held (fdc_jax.control.nric.held_integral)"}}
    print("Table I error budget", flush=True)
    summary["table1_budget"] = budget(nominal, real, ns)
    print("NRIC gains by the rule", flush=True)
    summary["nric_rule"] = nric_rule(nominal, real, ns, sp)
    print("eq. (16) implicit vs explicit", flush=True)
    paths = {"fig5": (trajectories.wrist_fig5(nominal, duration=4.0 * d), None)}
    paths |= {f"fig8/{n}": (tr, real) for n, tr in sp.items()}
    summary["joint_damping_forms"] = damping_forms(nominal, real, paths)
    write_json(out / "summary.json", summary)
    print(f"wrote {out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
