"""`fdc-jax frontier`: a sweep's Pareto set, hypervolume and IGD+ as JSON, and its chart."""

from __future__ import annotations

import json
import math
from pathlib import Path


def add_frontier_command(sub) -> None:
    """The `frontier` sub-command's parser, added to `sub` (argparse sub-parsers)."""
    from fdc_jax.studies.front_report import DEFAULT_OBJECTIVES, OBJECTIVES, REF_RULE
    f = sub.add_parser("frontier", help="measure a sweep's trade-off front: Pareto set, hypervolume, IGD+")
    f.add_argument("sweep", help="a sweep's result folder (its results.parquet), a results .parquet or a summary .csv")
    f.add_argument("--out", required=True, help="folder for front.json and front.png")
    f.add_argument("--objectives", default=",".join(DEFAULT_OBJECTIVES),
                   help=f"2 or 3 of {', '.join(OBJECTIVES)}, comma-separated (default {','.join(DEFAULT_OBJECTIVES)})")
    f.add_argument("--ref", help=f"reference point, one number per objective, comma-separated (default: {REF_RULE})")
    f.add_argument("--reference-front", help="front.json of another front (same objectives): IGD+ against it")
    f.add_argument("--title", default="")
    f.set_defaults(fn=run_frontier)


def _numbers(text: str, what: str) -> list[float]:
    try:
        xs = [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(x) for x in xs):
        raise ValueError(f"{what} must be finite, got {text!r}")
    return xs


def _read_table(path: Path):
    import pandas as pd
    if path.is_dir():
        path = path / "results.parquet"
    if not path.is_file():
        raise ValueError(f"sweep {path} does not exist (give a sweep folder with results.parquet, a .parquet or a .csv)")
    try:
        return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as exc:  # not a table: one line
        raise ValueError(f"cannot read {path}: {exc}") from None


def run_frontier(args) -> int:
    """Run `fdc-jax frontier`; writes OUT/front.json and OUT/front.png, prints the figures.

    Raises:
      ValueError: for bad input (caught by `main`: one stderr line, exit code 2).
    """
    from fdc_jax.common.figures import save_figure
    from fdc_jax.common.files import ensure_writable_dir
    from fdc_jax.studies.front_report import measure_front, parse_objectives, plot_front, write_front
    objectives = parse_objectives(args.objectives)
    ref = None if args.ref is None else _numbers(args.ref, "--ref")
    if ref is not None and len(ref) != len(objectives):
        raise ValueError(f"--ref needs {len(objectives)} numbers (one per objective), got {len(ref)}")
    ref_front = None
    if args.reference_front:
        try:
            other = json.loads(Path(args.reference_front).read_text())
            ref_front = [[r[c] for c in other["columns"]] for r in other["front"]]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"--reference-front {args.reference_front} is not a front.json: {exc}") from None
        if list(other["objectives"]) != list(objectives):
            raise ValueError(f"--reference-front has objectives {other['objectives']}, this front {list(objectives)}")
    table = _read_table(Path(args.sweep))
    out = ensure_writable_dir(args.out)
    report = measure_front(table, objectives, ref, ref_front)
    write_front(out, report, args.sweep, args.reference_front)
    save_figure(plot_front(table, report, args.title), out / "front.png")
    igd = "" if report.igd_plus is None else f", IGD+ {report.igd_plus:.4g}"
    print(f"front: {len(report.front)} of {report.n_sets} gain sets ({int(report.front['feasible'].sum())} feasible), "
          f"hypervolume {report.hypervolume:.6g} against ref {list(report.ref)}{igd}; wrote {out / 'front.json'}")
    return 0
