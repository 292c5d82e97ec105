"""The study-config schema: one-line messages for bad values, hashes of committed results, enums.

The messages are those of the reader before the schema moved to pydantic (each string below is
what it printed); the hashes are the ones committed results were written under.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pandas as pd
import pytest

from fdc_jax.control.config import Governor, ModeName, Saturation, mode
from fdc_jax.model.terms import Backend
from fdc_jax.studies.config import BaseGains, Study, TuneSettings
from fdc_jax.studies.config_reader import load_study_config, parse_study_config

REPO = Path(__file__).resolve().parents[2]
SWEEP = {"study": {"duration": 0.1}, "design": {"kind": "sobol", "n": 4},
         "vary": {"f_cut": {"range": [20.0, 2000.0], "scale": "log"}}, "trajectories": {"builtin": ["wrist"]}}
TUNE = {"study": {"duration": 0.1}, "tune": {"epochs": 2}, "train": {"builtin": ["wrist"]},
        "holdout": {"builtin": ["elbow"]}}


def _with(base: dict, path: str, value) -> dict:
    cfg = copy.deepcopy(base)
    *head, last = path.split(".")
    t = cfg
    for k in head:
        t = t.setdefault(k, {})
    t[last] = value
    return cfg


def _keys(cls) -> str:
    return ", ".join(cls.__dataclass_fields__)


MESSAGES = [  # (base, key path, value, the message after "study config a.toml: ")
    (SWEEP, "study.dt", "fast", "key 'study.dt' must be a number, got 'fast'"),
    (SWEEP, "study.dt", -1, "key 'study.dt' must be > 0, got -1"),
    (SWEEP, "study.jerk_time", float("inf"), "key 'study.jerk_time' must be finite, got inf"),
    (SWEEP, "study.nric", 1, "key 'study.nric' must be true or false, got 1"),
    (SWEEP, "study.seed", 1.5, "key 'study.seed' must be an integer, got 1.5"),
    (SWEEP, "study.mode", "PD", "key 'study.mode' must be one of Simple, JD, JD+CFS, FDC, got 'PD'"),
    (SWEEP, "study.governor", 5, "key 'study.governor' must be a string, got 5"),
    (SWEEP, "study.speed", 2, f"key 'study.speed' is unknown (expected one of: {_keys(Study)})"),
    (SWEEP, "study.nv", 7, "key 'study.nv' is read from the nominal model, not given"),
    (SWEEP, "study.real_model", 2, "key 'study.real_model' must be a file path (a non-empty string), got 2"),
    (SWEEP, "base.K", [1.0, 2.0], "key 'base.K' must have 6 entries, got 2"),
    (SWEEP, "base.Ka", ["wrist"], "key 'base.Ka' must be a list of numbers, got ['wrist']"),
    (SWEEP, "base.D", [-1.0] * 6, "key 'base.D' must be > 0, got [-1.0, -1.0, -1.0, -1.0, -1.0, -1.0]"),
    (SWEEP, "base.bogus", 1, f"key 'base.bogus' is unknown (expected one of: {_keys(BaseGains)})"),
    (SWEEP, "vary.f_cut.range", [200.0, 20.0], "key 'vary.f_cut.range' must have lo < hi, got [200.0, 20.0]"),
    (SWEEP, "vary.f_cut.range", [], "key 'vary.f_cut.range' must be [lo, hi], got []"),
    (SWEEP, "vary.f_cut.scale", "cubic", "key 'vary.f_cut.scale' must be one of linear, log, got 'cubic'"),
    (SWEEP, "vary.damping_ratio", 1.0, "key 'vary.damping_ratio' must be a table, got float"),
    (SWEEP, "design.kind", "latin", "key 'design.kind' must be one of grid, uniform, sobol, got 'latin'"),
    (SWEEP, "design.n", 0, "key 'design.n' must be > 0, got 0"),
    (SWEEP, "trajectories.builtin", ["wrist", "knee"],
     "key 'trajectories.builtin' must be a list of wrist, elbow, shoulder, got ['wrist', 'knee']"),
    (SWEEP, "trajectories.builtin", ["wrist", "wrist"],
     "key 'trajectories.builtin' lists a path twice: ['wrist', 'wrist']"),
    (SWEEP, "trajectories.files", [0.0, 1.0],
     "key 'trajectories.files' must be a list of file paths, got [0.0, 1.0]"),
    (SWEEP, "trajectories.random", {"seed": 1},
     "key 'trajectories.random.n' is required (number of random singular paths)"),
    (SWEEP, "models.payload_kg", [], "key 'models.payload_kg' must not be empty"),
    (SWEEP, "models.apply_to", "real", "key 'models.apply_to' = 'real' needs study.nric = true (without NRIC the real "
                                       "plant is not simulated)"),
    (SWEEP, "sweep.batch_size", 0, "key 'sweep.batch_size' must be > 0, got 0"),
    (TUNE, "tune.params", ["f_cut", "q"], "key 'tune.params' must be a non-empty list of f_cut, b0, a, k_scale, "
                                          "damping_ratio, got ['f_cut', 'q']"),
    (TUNE, "tune.params", ["a", "a"], "key 'tune.params' lists a parameter twice: ['a', 'a']"),
    (TUNE, "tune.epochs", 0, "key 'tune.epochs' must be > 0, got 0"),
    (TUNE, "tune.sharpness", 0.5, "key 'tune.sharpness' must be >= 1, got 0.5"),
    (TUNE, "tune.margin", 1.5, "key 'tune.margin' must be < 1 (limits shrink to (1 - margin) x eq. (3)), got 1.5"),
    (TUNE, "tune.constraint", "barrier",
     "key 'tune.constraint' must be one of penalty, augmented_lagrangian, got 'barrier'"),
    (TUNE, "tune.line_search_keep_inside", "next",
     "key 'tune.line_search_keep_inside' must be true or false, got 'next'"),
    (TUNE, "tune.bogus", 1, f"key 'tune.bogus' is unknown (expected one of: {_keys(TuneSettings)})"),
    (TUNE, "holdout.payload_kg", [2.0, 1.0],
     "key 'holdout.payload_kg' must be [lo, hi] with 0 <= lo <= hi [kg], got [2.0, 1.0]"),
    (TUNE, "train.payload_kg", [0.0, 1.0],
     "key 'train.payload_kg' needs study.nric = true (the payload is the real plant's)"),
]


@pytest.mark.parametrize("base, path, value, message", MESSAGES, ids=[f"{m[1]}={m[2]!r}" for m in MESSAGES])
def test_a_bad_value_gets_its_one_line_message(base, path, value, message):
    with pytest.raises(ValueError) as info:
        parse_study_config(_with(base, path, value), source="a.toml")
    assert str(info.value) == f"study config a.toml: {message}"


def test_toml_values_are_taken_strictly_and_vectors_broadcast():
    cfg = parse_study_config(_with(_with(SWEEP, "base.Ka", 100), "study.duration", 1))  # ints are numbers
    assert cfg.base.Ka == (100.0,) * 6 and type(cfg.study.duration) is float and cfg.study.duration == 1.0
    for path, value in (("study.dt", "0.001"), ("study.seed", True), ("study.nric", "true"), ("study.name", 3)):
        with pytest.raises(ValueError, match=f"key '{path}'"):
            parse_study_config(_with(SWEEP, path, value))


def test_modes_are_enums_equal_to_their_strings():
    cfg = parse_study_config(_with(_with(SWEEP, "study.mode", "FDC"), "study.governor", "clip"))
    assert cfg.study.mode is ModeName.FDC and cfg.study.mode == "FDC" and cfg.study.governor is Governor.CLIP
    c = cfg.study.controller()
    assert c.governor is Governor.CLIP and c.saturation is Saturation.NONE and c.backend is Backend.AUTO
    assert mode("JD+CFS", saturation="paper").saturation is Saturation.PAPER  # strings become members, once
    assert mode("JD+CFS", saturation="paper") == mode("JD+CFS", saturation=Saturation.PAPER)
    assert json.loads(json.dumps(cfg.to_dict()))["study"]["mode"] == "FDC"
    with pytest.raises(ValueError, match="unknown governor 'clamp': expected one of none, clip, scale, smooth, jerk"):
        mode("JD", governor="clamp")


def test_committed_results_keep_their_config_hash():
    """A resumed or re-verified study compares these hashes: the schema must not move them."""
    governor = json.loads((REPO / "studies" / "results" / "tune_governor" / "summary.json").read_text())
    assert load_study_config(REPO / "studies" / "configs" / "tune_governor.toml").hash() == governor["config_hash"]
    rows = pd.read_parquet(REPO / "studies" / "results" / "frontier_cpu" / "results.parquet", columns=["config_hash"])
    assert load_study_config(REPO / "studies" / "configs" / "frontier_cpu.toml").hash() == rows.config_hash.iloc[0]
