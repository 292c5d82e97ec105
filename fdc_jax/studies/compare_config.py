"""The tuner comparison's config (studies/compare_tuners.py): one flat TOML table, checked key by key.

Keys and units are documented in studies/configs/compare_tuners_small.toml; the gradient tuner's
keys carry the `[tune]` names of `fdc_jax.studies.config` where they share a meaning.
"""

from __future__ import annotations

from pathlib import Path

from fdc_jax.common.files import read_toml
from fdc_jax.studies.overrides import parse_overrides

METHODS = ("sobol", "optuna_tpe", "optuna_cmaes", "gradient", "sobol+gradient")  # "methods" picks some
# keys only the gradient tuner reads: runs that differ in them share the samplers' rows (and `methods`
# and `tuner_seed` pick what runs and which draws, not the study)
GRADIENT_ONLY_KEYS = {"methods", "grad_batch", "gradient_paths", "line_search", "line_search_paths",
                      "line_search_keep_inside", "constraint", "descent",
                      "select_iterates",
                      "learning_rate", "schedule", "chunk", "gradient_saturation", "clip_norm", "warm_start_fraction",
                      "warm_start_schedule", "warm_start_learning_rate", "tuner_seed"}


def load_config(path: Path, sets=()) -> dict:
    """The config of the TOML file `path`, the KEY=VALUE items `sets` (`--set`, TOML values) changing keys it gives.

    Raises:
      ValueError: one line naming the file: unreadable or not TOML, a bad `--set` item, a missing or bad key.
    """
    cfg = read_toml(path, "compare config")
    cfg.update(parse_overrides(sets, {k: type(v) for k, v in cfg.items()}, f"compare config {path}: --set"))
    need = {"duration", "n_train", "holdout_per_kind", "n_trials", "batch", "scales", "margin", "mu",
            "grad_batch", "learning_rate", "seed"}
    missing = need - set(cfg)
    if missing:
        raise ValueError(f"compare config {path}: missing keys {sorted(missing)}")
    unknown = set(cfg.get("methods", ())) - set(METHODS)
    if unknown:
        raise ValueError(f"compare config {path}: unknown methods {sorted(unknown)}, expected some of {list(METHODS)}")
    kg = cfg.get("payload_kg")
    if kg is not None and not (isinstance(kg, list) and len(kg) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in kg) and 0 <= kg[0] <= kg[1]):
        raise ValueError(f"compare config {path}: payload_kg must be [lo, hi] with 0 <= lo <= hi, got {kg!r}")
    if kg is not None and not cfg.get("nric"):
        raise ValueError(f"compare config {path}: payload_kg needs nric = true (the payload is the real plant's)")
    if cfg.get("constraint", "augmented_lagrangian") not in ("augmented_lagrangian", "penalty"):
        raise ValueError(f"compare config {path}: constraint must be \"augmented_lagrangian\" or \"penalty\", "
                         f"got {cfg['constraint']!r}")
    k = cfg.get("select_iterates", 0)
    if not isinstance(k, int) or isinstance(k, bool) or k < 0:
        raise ValueError(f"compare config {path}: select_iterates must be a whole number >= 0, got {k!r}")
    gp, n_shared = cfg.get("gradient_paths"), cfg["n_train"] + cfg.get("nonsingular_train", 0)
    if gp is not None and not (isinstance(gp, int) and not isinstance(gp, bool) and gp >= n_shared):
        raise ValueError(f"compare config {path}: gradient_paths must be a whole number >= the {n_shared} training "
                         f"paths, got {gp!r}")
    ts = cfg.get("tuner_seed", 0)
    if not (isinstance(ts, int) and not isinstance(ts, bool) and ts >= 0):
        raise ValueError(f"compare config {path}: tuner_seed must be a whole number >= 0, got {ts!r}")
    from fdc_jax.studies.config import LINE_SEARCH_PATHS
    lsp = cfg.get("line_search_paths", "batch")
    if lsp not in LINE_SEARCH_PATHS or (lsp == "next" and not cfg.get("line_search")):
        raise ValueError(f"compare config {path}: line_search_paths must be \"batch\" or \"next\" (with "
                         f"line_search >= 1), got {lsp!r}")
    ki = cfg.get("line_search_keep_inside", False)
    if not isinstance(ki, bool) or (ki and not cfg.get("line_search")):
        raise ValueError(f"compare config {path}: line_search_keep_inside must be true or false (true with "
                         f"line_search >= 1), got {ki!r}")
    cn = cfg.get("clip_norm")
    if cn is not None and not (isinstance(cn, (int, float)) and not isinstance(cn, bool) and cn > 0):
        raise ValueError(f"compare config {path}: clip_norm must be a number > 0, got {cn!r}")
    tm = cfg.get("train_margin", 0.0)
    if not (isinstance(tm, (int, float)) and not isinstance(tm, bool) and 0 <= tm < 1):
        raise ValueError(f"compare config {path}: train_margin must be a number in [0, 1), got {tm!r}")
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
    tf, tt = cfg.get("tail_fraction", 0.0), cfg.get("tail_target", 1.0)
    if not (number(tf) and 0 <= tf <= 1):
        raise ValueError(f"compare config {path}: tail_fraction must be a number in [0, 1], got {tf!r}")
    if tt == "reference" and not tf:
        raise ValueError(f'compare config {path}: tail_target = "reference" needs tail_fraction > 0')
    if tt != "reference" and not (number(tt) and tt > 0):
        raise ValueError(f'compare config {path}: tail_target must be a number > 0 or "reference", got {tt!r}')
    from fdc_jax.studies.config import DESCENTS
    de = cfg.get("descent", "joint")
    if de not in DESCENTS or (de == "common" and not tf):
        raise ValueError(f'compare config {path}: descent must be "joint" or "common" (with tail_fraction > 0), '
                         f'got {de!r}')
    return cfg
