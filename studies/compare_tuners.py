"""Gradient tuning against a Sobol sweep, Optuna TPE and Optuna CMA-ES at equal rollout-step budget.

    python studies/compare_tuners.py [--config studies/configs/compare_tuners_small.toml] [--out DIR]
                                     [--set KEY=VALUE ...]

The study, its objective J, budgets and outputs (DIR/results.csv, results.md, picks.json, trials.csv;
judge.json with --judge-only) are described in `fdc_jax.studies.compare_run`; this driver reads the
command line and runs it.
"""

from __future__ import annotations

import sys
from pathlib import Path

# the names the study is built from, importable here as before (tests/studies/test_compare_tuners.py)
from fdc_jax.studies.compare_config import METHODS, load_config  # noqa: F401
from fdc_jax.studies.compare_gradient import epoch_iterates, run_gradient, select_iterate  # noqa: F401
from fdc_jax.studies.compare_run import config_of, parser, run
from fdc_jax.studies.judge import Evaluator, objective, resolve_tail, study_J  # noqa: F401
from fdc_jax.studies.path_sets import study_paths  # noqa: F401


def main(argv=None):
    ap = parser(__doc__.splitlines()[0], str(Path(__file__).parent / "configs" / "compare_tuners_small.toml"))
    args = ap.parse_args(argv)
    run(args, config_of(ap, args))


if __name__ == "__main__":
    sys.exit(main())
