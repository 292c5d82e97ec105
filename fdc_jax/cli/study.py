"""`fdc-jax study`: the whole gain study of an arm in one command (`fdc_jax.studies.study`).

    fdc-jax study --model M --site S --limits L --out DIR [--quick] [--seed N] [--set NAME=VALUE ...] [--resume]

Writes DIR/gains.json (for `fdc-jax simulate --gains`), DIR/report.md with its figures, DIR/study.json
and DIR/timings.json; DIR/stages/ holds what `--resume` skips after a kill.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fdc_jax.cli.arm import add_arm_options


def add_study_parser(sub) -> None:
    """Add the `study` sub-command to the fdc-jax sub-parsers `sub`."""
    from fdc_jax.studies.study_settings import field_docs
    p = sub.add_parser("study", help="the whole gain study of an arm: paths, sweep, refinement, held-out check",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="settings (--set NAME=VALUE):\n" + "\n".join(
                           f"  {k:15s} {v}" for k, v in field_docs().items()))
    add_arm_options(p, real=True)
    p.add_argument("--out", required=True, help="result directory")
    p.add_argument("--quick", action="store_true", help="a budget of seconds (tests); --set still applies")
    p.add_argument("--seed", type=int, help="the study's seed (every draw; default 0)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override one setting")
    p.add_argument("--resume", action="store_true", help="after a kill: skip the stages finished in --out")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(fn=run_study_command)


def _overrides(items, seed) -> dict:
    import dataclasses
    from typing import get_type_hints
    from fdc_jax.studies.overrides import parse_overrides
    from fdc_jax.studies.study_settings import StudySettings
    hints = get_type_hints(StudySettings)
    kinds = {f.name: hints[f.name] for f in dataclasses.fields(StudySettings)}
    return {**({} if seed is None else {"seed": seed}), **parse_overrides(items, kinds)}


def run_study_command(args) -> int:
    """Run `fdc-jax study`; a bad setting or arm raises a one-line ValueError (exit 2 in `main`)."""
    from fdc_jax.common.devices import set_cpu_devices
    from fdc_jax.studies.study_settings import make_settings
    settings = make_settings(quick=args.quick, **_overrides(args.set, args.seed))  # before any model loads
    set_cpu_devices()  # one device per core on a CPU (a GPU is the default device where there is one)
    from fdc_jax.cli.arm import load_arm
    from fdc_jax.studies.study import run_study
    arm = load_arm(args)
    res = run_study(arm.nominal, arm.limits, Path(args.out), settings, resume=args.resume,
                    real_model=getattr(args, "real_model", None), progress=not args.no_progress)
    c, h = res.summary["chosen"], res.summary["holdout"]["chosen"]
    h = {k: float("nan") if v is None else v for k, v in h.items()}
    print(f"chosen ({c['source']}): f_cut {c['f_cut']:.4g} N, b0 {c['b0']:.4g} N m s/rad, a {c['a']:.4g}, "
          f"K x {c['k_scale']:.3g}; held-out inside {h['inside']:.3f}, crossing error {h['err_mm_crossings']:.3g} mm "
          f"({res.wall_s['total']:.0f} s)", file=sys.stderr)
    print(f"wrote {res.out_dir}/gains.json, report.md, study.json")
    return 0
