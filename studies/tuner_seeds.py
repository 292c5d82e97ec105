"""One compare_tuners study repeated with other tuner seeds: each tuner's spread, and how often one beats another.

    python studies/tuner_seeds.py --seed 0=[LABEL:]DIR[,...] --seed 1=[LABEL:]DIR ... [--tails CSV] --out DIR

Each `--seed N=DIRS` names the result folders (`studies/compare_tuners.py --tuner-seed N`) of tuner
seed N. Writes DIR/seeds.csv and DIR/summary.md: what they hold, and how folders of one seed are
gathered and checked, is described in `fdc_jax.studies.tuner_seeds`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fdc_jax.studies.tuner_seeds import gather, seed_arg, write


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=seed_arg, action="append", required=True, metavar="N=[LABEL:]DIR[,...]")
    ap.add_argument("--tails", help="a peak_tails.csv whose training rows add the picks' tail columns (`with_tails`)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    seeds = [s for s, _ in args.seed]
    if len(set(seeds)) != len(seeds):
        ap.error(f"--seed: a seed is named twice: {seeds}")
    try:
        rows, steps = gather(args.seed, args.tails)
    except ValueError as exc:
        ap.error(str(exc))
    out = Path(args.out)
    write(out, rows, steps, seeds)
    print(f"wrote {out}/seeds.csv, summary.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
