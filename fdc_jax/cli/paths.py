"""`fdc-jax paths`: an arm's singularity-crossing study paths as .npz files and an index.

    fdc-jax paths --model M --site S --limits L --out DIR [--seed N] [--per-kind N] [--duration T]

Writes DIR/<name>.npz (`fdc_jax.sim.trajectories.save_npz`, readable by `simulate --trajectory`)
and DIR/index.json: the arm's singular kinds (`fdc_jax.model.singularities`) and, per path, its
file, kind, family, q* [deg], seed, duration [s] and speed fraction.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fdc_jax.cli.arm import add_arm_options, load_arm


def add_paths_parser(sub) -> None:
    """Add the `paths` sub-command to the sub-parsers `sub`."""
    p = sub.add_parser("paths", help="write an arm's singularity-crossing study paths (.npz) and an index")
    add_arm_options(p)
    p.add_argument("--out", required=True, help="directory to write the .npz files and index.json into")
    p.add_argument("--seed", type=int, default=0, help="seed of the search and of every draw (default 0)")
    p.add_argument("--per-kind", type=int, default=1, help="paths per kind and family (default 1)")
    p.add_argument("--duration", type=float, default=2.0, help="length of every path [s] (default 2)")
    p.add_argument("--speed-fraction", type=float, default=0.5,
                   help="peak joint rate of the reference motion / the arm's limits, in (0, 1] (default 0.5)")
    p.add_argument("--max-kinds", type=int, default=4, help="singular kinds used, most often found first (default 4)")
    p.add_argument("--starts", type=int, default=256, help="starts of the singularity search (default 256)")
    p.add_argument("--dt", type=float, default=None, help="sample period [s] (default the control period)")
    p.set_defaults(fn=run_paths)


def _check(args) -> None:
    if args.per_kind < 1:
        raise ValueError(f"--per-kind must be >= 1, got {args.per_kind}")
    if not args.duration > 0:
        raise ValueError(f"--duration must be positive, got {args.duration}")
    if not 0 < args.speed_fraction <= 1:
        raise ValueError(f"--speed-fraction must be in (0, 1], got {args.speed_fraction}")
    if args.max_kinds < 1 or args.starts < 1:
        raise ValueError(f"--max-kinds and --starts must be >= 1, got {args.max_kinds}, {args.starts}")
    if args.dt is not None and not args.dt > 0:
        raise ValueError(f"--dt must be positive, got {args.dt}")


def run_paths(args: argparse.Namespace) -> int:
    """Find the kinds, build the families, write them (module docstring). Returns 0."""
    import numpy as np
    from fdc_jax.control.config import DT
    from fdc_jax.model.singularities import find_singularities
    from fdc_jax.sim.trajectories import arm_families, save_npz
    _check(args)
    arm = load_arm(args)
    dt = DT if args.dt is None else args.dt
    if args.duration < 10 * dt:
        raise ValueError(f"--duration must be at least 10 samples ({10 * dt} s), got {args.duration}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    kinds = find_singularities(arm.nominal, args.starts, args.seed)
    paths = arm_families(arm.nominal, arm.limits, seed=args.seed, kinds=kinds, per_kind=args.per_kind,
                         duration=args.duration, speed_fraction=args.speed_fraction, dt=dt,
                         max_kinds=args.max_kinds)
    deg = lambda q: np.degrees(np.asarray(q, float)).round(6).tolist()  # noqa: E731
    entries = []
    for p in paths:
        save_npz(p.traj, out / f"{p.name}.npz")
        entries.append({"name": p.name, "file": f"{p.name}.npz", "kind": p.kind, "family": p.family,
                        "q_star_deg": deg(p.q_star), "seed": p.seed, "duration": p.duration,
                        "speed_fraction": p.speed_fraction})
    index = {"model": arm.nominal.path, "site": args.site, "limits": arm.limits_source, "dt": dt,
             "seed": args.seed, "starts": args.starts,
             "kinds": [{"name": k.name, "note": k.note, "q_deg": deg(k.q), "sigma_min": k.sigma_min,
                        "rank_deficiency": k.rank_deficiency, "lost_ee": np.round(k.lost, 9).tolist(),
                        "count": k.count, "used": i < args.max_kinds} for i, k in enumerate(kinds)],
             "paths": entries}
    (out / "index.json").write_text(json.dumps(index, indent=1))
    print(f"wrote {len(entries)} paths of {min(len(kinds), args.max_kinds)} singular kinds "
          f"({len(kinds)} found) to {out}")
    return 0
