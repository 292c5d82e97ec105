"""The tuner comparison's config (studies/compare_tuners.py): one flat TOML table, validated by its schema.

`CompareKeys` declares every key once, with its type and bounds; the gradient tuner's keys take the type of
the `[tune]` key of `fdc_jax.studies.config.TuneSettings` whose meaning they share (its name where it is the
same). pydantic checks a file against it and every error is one line naming the key, the value and what is
allowed (`config_reader.Reader`). Units and meanings: studies/configs/compare_tuners_small.toml. A key not
given keeps the comparison's own default (`fdc_jax.studies.compare_run`), so `load_config` returns the keys
given, as given.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Literal, get_type_hints

from pydantic import Field

from fdc_jax.common.files import read_toml
from fdc_jax.control.config import Governor, Saturation
from fdc_jax.studies.config import Flag, NonNegative, Payload, Positive, PositiveInt, Real, Say, Seed, TuneSettings
from fdc_jax.studies.config_reader import Reader
from fdc_jax.studies.overrides import kind_of, parse_overrides

METHODS = ("sobol", "optuna_tpe", "optuna_cmaes", "gradient", "sobol+gradient")  # "methods" picks some
# keys only the gradient tuner reads: runs that differ in them share the samplers' rows (and `methods`
# and `tuner_seed` pick what runs and which draws, not the study)
GRADIENT_ONLY_KEYS = {"methods", "grad_batch", "gradient_paths", "line_search", "line_search_paths",
                      "line_search_keep_inside", "constraint", "descent",
                      "select_iterates",
                      "learning_rate", "schedule", "chunk", "gradient_saturation", "clip_norm", "warm_start_fraction",
                      "warm_start_schedule", "warm_start_learning_rate", "tuner_seed"}
_TUNE = get_type_hints(TuneSettings, include_extras=True)  # the [tune] keys' types
Target = Annotated[Positive | Literal["reference"], Say('must be a number > 0 or "reference"')]
Methods = Annotated[tuple[Literal[METHODS], ...], Say(f"must be a list of some of {', '.join(METHODS)}")]


@dataclasses.dataclass(frozen=True)
class CompareKeys:
    """Every key of a comparison config: the required ones first, then the optional ones (None: not given)."""

    seed: Seed
    duration: Positive  # [s] per path
    n_train: PositiveInt  # random singular crossings every tuner sees
    holdout_per_kind: PositiveInt  # held-out crossings per singularity type
    n_trials: PositiveInt  # the budget in gain sets
    batch: PositiveInt  # trials per ask-and-tell batch
    scales: Annotated[tuple[Positive, ...], Field(min_length=1)]  # limit scales vs eq. (24)
    margin: Positive  # the governor and constraint saturations keep margin x the limits
    mu: NonNegative  # weight of the per-path excess in J
    grad_batch: PositiveInt  # paths per gradient step ([tune] batch_size)
    learning_rate: _TUNE["learning_rate"]
    nric: Flag | None = None
    payload_kg: Payload | None = None  # needs nric
    nonsingular_train: Seed | None = None
    nonsingular_duration: Positive | None = None
    holdout_nonsingular: Seed | None = None
    saturation: Saturation | None = None
    governor: Governor | None = None
    tracking: _TUNE["tracking"] | None = None
    methods: Methods | None = None
    tuner_seed: Seed | None = None
    gradient_paths: PositiveInt | None = None  # >= the training paths
    train_margin: _TUNE["margin"] | None = None  # [tune] margin
    schedule: _TUNE["schedule"] | None = None
    chunk: _TUNE["chunk"] | None = None
    constraint: _TUNE["constraint"] | None = None
    gradient_saturation: _TUNE["gradient_saturation"] | None = None
    line_search: _TUNE["line_search"] | None = None
    line_search_paths: _TUNE["line_search_paths"] | None = None
    line_search_keep_inside: _TUNE["line_search_keep_inside"] | None = None
    clip_norm: _TUNE["clip_norm"] | None = None
    tail_fraction: _TUNE["tail_fraction"] | None = None
    tail_target: Target | None = None  # "reference": the paper's gains' CVaR at each scale
    descent: _TUNE["descent"] | None = None
    select_iterates: Seed | None = None
    warm_start_fraction: Annotated[Real, Field(ge=0, lt=1)] | None = None  # sobol+gradient's share on Sobol
    warm_start_schedule: _TUNE["schedule"] | None = None
    warm_start_learning_rate: Positive | None = None


KINDS = {k: kind_of(h) for k, h in get_type_hints(CompareKeys, include_extras=True).items()}  # for --set


def load_config(path: Path, sets=()) -> dict:
    """The keys of the TOML file `path`, the KEY=VALUE items `sets` (`--set`, TOML values) changing or adding keys
    of `CompareKeys`.

    Raises:
      ValueError: one line naming the file: unreadable or not TOML, a bad `--set` item, an unknown, missing or bad
        key, or keys that do not go together.
    """
    cfg = read_toml(path, "compare config")
    cfg.update(parse_overrides(sets, KINDS, f"compare config {path}: --set"))
    r = Reader(cfg, str(path), Path(path).parent, what="compare config")
    c = r.read(CompareKeys, cfg, "")
    shared = c.n_train + (c.nonsingular_train or 0)
    ls = bool(c.line_search)
    for when, key, msg in (
            (c.payload_kg is not None and not c.nric, "payload_kg", "needs nric = true (the payload is the real plant's)"),
            (c.gradient_paths is not None and c.gradient_paths < shared, "gradient_paths",
             f"must be >= the {shared} training paths, got {c.gradient_paths}"),
            (c.line_search_paths == "next" and not ls, "line_search_paths", '"next" needs line_search >= 1'),
            (c.line_search_keep_inside and not ls, "line_search_keep_inside", "needs line_search >= 1"),
            (c.tail_target == "reference" and not c.tail_fraction, "tail_target",
             '"reference" needs tail_fraction > 0'),
            (c.descent == "common" and not c.tail_fraction, "descent", '"common" needs tail_fraction > 0')):
        r.fail(key, msg, when)
    return cfg
