"""Float32 against float64 on the paper's cases: the metrics each gives, and their differences.

    python benchmarks/precision.py [--quick]
    python benchmarks/precision.py --model M [--site S] [--limits L] [--paths N] [--quick]

Runs the Fig. 6 designs on the Fig. 5 path, FDC+SPD with NRIC on the non-singular path (Table I)
and JD+CFS with NRIC on the three Fig. 8 paths, once with every array in float64 and once in
float32 (same process, x64 enabled, inputs cast), and prints both and the differences. The
tolerances the library states for float32 (docs/design.md, Precision) come from this table.
With --model, another arm instead: its own singular crossings (`fdc_jax.studies.arm_paths`, as a study
draws them, 6 s), JD+CFS on the nominal model and with NRIC on its derived real plant, with the gains
derived for it and its limits (`fdc_jax.control.sizing`, rule only, as `fdc-jax gains --no-refine`).
--perturb E adds a float64 run from the start posture moved by E rad on every joint: how far a metric moves
under a perturbation of float32's size, the part of the float32 difference that float64 would show too.
"""

from __future__ import annotations

import argparse

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

from fdc_jax.common.benchmarking import machine  # noqa: E402
from fdc_jax.sim import trajectories# noqa: E402
from fdc_jax.control.config import mode  # noqa: E402
from fdc_jax.control.limits import paper_limits  # noqa: E402
from fdc_jax.studies.recommended import recommended_gains  # noqa: E402
from fdc_jax.model.robot import REAL_MODEL, load_robot  # noqa: E402
from fdc_jax.sim.rollout import simulate_jit  # noqa: E402

KEYS = ("pos_err_max_mm", "pos_err_mean_mm", "rot_err_max_deg", "rot_err_mean_deg", "qd_ratio_max",
        "qdd_ratio_max")


def cast(tree, dtype):
    return jax.tree_util.tree_map(
        lambda x: x.astype(dtype) if hasattr(x, "dtype") and jnp.issubdtype(x.dtype, jnp.floating) else x, tree)


def cases(quick: bool):
    nom = load_robot()
    d = 0.5 if quick else 1.0
    fig5 = trajectories.wrist_fig5(nom, duration=4.0 * d)
    ns = trajectories.nonsingular(nom, duration=6.0 * d)
    sp = trajectories.singular_paths(nom, duration=6.0 * d)
    out = [(f"fig6/{m}", fig5, mode(m)) for m in ("Simple", "JD", "JD+CFS")]
    out.append(("table1/FDC+SPD", ns, mode("JD+CFS", nric=True)))
    out += [(f"fig8/{k}", tr, mode("JD+CFS", nric=True)) for k, tr in sp.items()]
    return out


def indy7(args):
    """(robots {dtype: (nominal, real)}, gains, limits, cases) of the paper's cases."""
    robots = {dt: (load_robot(dtype=dt), load_robot(REAL_MODEL, dtype=dt)) for dt in (jnp.float64, jnp.float32)}
    return robots, recommended_gains(), paper_limits(), cases(args.quick)


def other_arm(args):
    """(robots, gains, limits, cases) of the arm of --model (module docstring)."""
    from fdc_jax.cli.arm import load_arm
    from fdc_jax.control.sizing import arm_sizing, sized_gains
    from fdc_jax.model.real_plant import real_plant_for
    from fdc_jax.studies.arm_paths import singular_kinds, study_path_set
    arms = {dt: load_arm(args, dtype=dt) for dt in (jnp.float64, jnp.float32)}
    robots = {dt: (a.nominal, real_plant_for(a.nominal, None, dtype=dt)[0]) for dt, a in arms.items()}
    nom, limits = robots[jnp.float64][0], arms[jnp.float64].limits
    trajs, names = study_path_set(nom, limits, args.paths, 0, 0, 3.0 if args.quick else 6.0,
                                  kinds=singular_kinds(nom, 0))
    one = lambda i: jax.tree_util.tree_map(lambda x: x[i], trajs)  # noqa: E731
    out = [(f"{n}", one(i), mode("JD+CFS")) for i, n in enumerate(names)]
    out += [(f"{n}/NRIC", one(i), mode("JD+CFS", nric=True)) for i, n in enumerate(names)]
    return robots, sized_gains(arm_sizing(nom, limits)), limits, out


def main(argv=None):
    from fdc_jax.cli.arm import add_arm_options
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    add_arm_options(ap)
    ap.add_argument("--paths", type=int, default=4, help="--model: crossings of the arm (default 4)")
    ap.add_argument("--perturb", type=float, default=0.0, metavar="E", help="a float64 run from q0 + E rad too")
    args = ap.parse_args(argv)
    print(machine())
    robots, gains, limits, todo = (other_arm if args.model else indy7)(args)
    if args.model:
        print(f"arm {args.model} ({robots[jnp.float64][0].nv} joints), limits {args.limits or 'beside the model'}")
    more = f" {'f64, q0+E':>12s} {'rel diff':>9s}" if args.perturb else ""
    print(f"{'case':24s} {'metric':16s} {'float64':>12s} {'float32':>12s} {'abs diff':>10s} {'rel diff':>9s}{more}")
    worst, moved = {}, {}
    for name, traj, cfg in todo:
        res = {}
        for dt, (nom, real) in robots.items():
            m, _ = simulate_jit(nom, cast(gains, dt), cast(traj, dt), cfg, cast(limits, dt),
                                real=real if cfg.nric else None, decimation=100)
            assert m.pos_err_max_mm.dtype == dt, m.pos_err_max_mm.dtype
            res[dt] = m
        if args.perturb:
            nom, real = robots[jnp.float64]
            res["q0+E"] = simulate_jit(nom, gains, traj._replace(q0=traj.q0 + args.perturb), cfg, limits,
                                       real=real if cfg.nric else None, decimation=100)[0]
        for k in KEYS:
            a, b = float(getattr(res[jnp.float64], k)), float(getattr(res[jnp.float32], k))
            rel = abs(a - b) / max(abs(a), 1e-12)
            worst[k] = max(worst.get(k, 0.0), rel)
            line = f"{name:24s} {k:16s} {a:12.5f} {b:12.5f} {abs(a - b):10.2e} {rel:9.2e}"
            if args.perturb:
                c = float(getattr(res["q0+E"], k))
                moved[k] = max(moved.get(k, 0.0), abs(a - c) / max(abs(a), 1e-12))
                line += f" {c:12.5f} {abs(a - c) / max(abs(a), 1e-12):9.2e}"
            print(line)
        div = [str(bool(res[dt].diverged)) for dt in (jnp.float64, jnp.float32)]
        print(f"{name:24s} {'diverged':16s} {div[0]:>12s} {div[1]:>12s}")
    print("worst relative difference per metric:", {k: f"{v:.1e}" for k, v in worst.items()})
    if args.perturb:
        print(f"worst relative move of float64 from q0 + {args.perturb:g} rad:",
              {k: f"{v:.1e}" for k, v in moved.items()})


if __name__ == "__main__":
    main()
