"""Every tuner's pick of every compare_tuners study that shares one held-out set, on the bar of docs/studies.md.

    python studies/heldout_picks.py --scale 0.5 --out DIR ROOT [ROOT ...]

Each ROOT is a compare_tuners.py result folder or a folder above several. Writes DIR/picks.csv,
DIR/summary.md and DIR/picks.png; which folders are accepted, and what the files hold, is described
in `fdc_jax.studies.heldout_picks`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fdc_jax.studies.heldout_picks import find_studies, read_picks, write


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("roots", nargs="+", type=Path, help="compare_tuners result folders, or folders above them")
    ap.add_argument("--scale", type=float, default=0.5, help="the limit scale of the rows compared")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args(argv)
    try:
        folders = find_studies(args.roots)
        picks, ref = read_picks(folders, args.scale)
    except ValueError as e:
        print(f"heldout_picks: error: {e}", file=sys.stderr)
        return 2
    print(write(args.out, folders, picks, ref, args.scale))
    return 0


if __name__ == "__main__":
    sys.exit(main())
