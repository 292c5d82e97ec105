"""The rules that join fields and tables of a study config: one line each, naming the key.

The messages are those the reader printed before its tables and rules were folded into one module.
test_config_schema pins the messages of single bad values; these are the rules across fields.
"""

from __future__ import annotations

import copy

import pytest

from fdc_jax.studies.config_reader import parse_study_config

SWEEP = {"study": {"duration": 0.1}, "design": {"kind": "sobol", "n": 4},
         "vary": {"f_cut": {"range": [20.0, 2000.0], "scale": "log"}}, "trajectories": {"builtin": ["wrist"]}}
TUNE = {"study": {"duration": 0.1}, "tune": {"epochs": 2}, "train": {"builtin": ["wrist"]},
        "holdout": {"builtin": ["elbow"]}}


def _edit(base: dict, edits: dict) -> dict:
    """`base` with each dotted key set to its value (None: removed)."""
    cfg = copy.deepcopy(base)
    for path, value in edits.items():
        *head, last = path.split(".")
        t = cfg
        for k in head:
            t = t.setdefault(k, {})
        t.pop(last) if value is None else t.__setitem__(last, value)
    return cfg


RULES = [  # (base, edits, the message after "study config a.toml: ")
    (SWEEP, {'study.duration': 0.0005},
     "key 'study.duration' must span at least two control periods (0.001 s), got 0.0005"),
    (SWEEP, {'study.margin': 1.5},
     "key 'study' gives an invalid controller: margin must be in (0, 1], got 1.5"),
    (SWEEP, {'base.D': [1.0, 1.0, 1.0, 1.0, 1.0, 1.0], 'base.damping_ratio': 2.0},
     "key 'base.D' and 'base.damping_ratio' are exclusive: give one"),
    (SWEEP, {'base.damping_ratio': 0.5},
     "key 'base' gives invalid gains: gain 'D' must exceed dt*K for the stable PD (D > 0.0005*K), got D/(dt K) = "
     "[0.5, 0.5, 0.5, 0.5, 0.5, 0.5]"),
    (SWEEP, {'limits.file': 'x.json', 'limits.qd_max_deg': 100.0},
     "key 'limits.file' excludes qd_max_deg and qdd_max_deg: give one or the other"),
    (SWEEP, {'vary.knee': {'range': [1.0, 2.0]}},
     "key 'vary.knee' is not a gain that can vary (expected one of: k_scale, damping_ratio, b0, a, f_cut, ka_scale, "
     "kp_scale, ki_scale)"),
    (SWEEP, {'vary.f_cut.range': [0.0, 10.0]},
     "key 'vary.f_cut.range' must be > 0, got [0.0, 10.0]"),
    (SWEEP, {'vary.b0': {'range': [0.0, 10.0], 'scale': 'log'}},
     "key 'vary.b0.range' must be > 0, got [0.0, 10.0]"),
    (SWEEP, {'vary.damping_ratio': {'range': [0.5, 10.0]}},
     "key 'vary.damping_ratio.range' must have lo > 1 for the stable PD (D > dt K), got [0.5, 10.0]"),
    (SWEEP, {'vary.f_cut.points': 3},
     "key 'vary.f_cut.points' applies only to design.kind = 'grid', not 'sobol'"),
    (SWEEP, {'vary': {}},
     "key 'vary' must be a non-empty table of [vary.<gain>] sections"),
    (SWEEP, {'design.kind': 'grid'},
     "key 'design.n' does not apply to a grid (its size is the product of the points)"),
    (SWEEP, {'design.kind': 'grid', 'design.n': None},
     "key 'design.points' is required for the grid axes ['f_cut'] (or give vary.<gain>.points)"),
    (SWEEP, {'design.n': None},
     "key 'design.n' is required for a sobol design (number of gain sets)"),
    (SWEEP, {'design.points': 3},
     "key 'design.points' applies only to kind = 'grid', not 'sobol'"),
    (SWEEP, {'trajectories.builtin': []},
     "key 'trajectories' selects no trajectory: give builtin, files or random"),
    (SWEEP, {'trajectories': None},
     "key 'trajectories' is required"),
    (SWEEP, {'tune': {}},
     "key 'tune' cannot be combined with [design]/[vary]: a file is either a sweep or a tuning study"),
    (SWEEP, {'design': None},
     "key 'design' is required (a sweep), or give [tune] (a tuning study)"),
    (SWEEP, {'train': {}},
     "key 'train' is unknown (expected one of: study, base, limits, design, vary, trajectories, models, sweep)"),
    (TUNE, {'holdout': None},
     "key 'holdout' is required: the trajectories to train on / to judge on"),
    (TUNE, {'study.mode': 'JD', 'tune.params': ['f_cut']},
     "key 'tune.params' includes f_cut but mode 'JD' has no spring-force saturation"),
    (TUNE, {'study.mode': 'Simple', 'tune.params': ['b0']},
     "key 'tune.params' includes b0/a but mode 'Simple' has no selective joint damping"),
    (TUNE, {'tune.line_search_paths': 'next'},
     "key 'tune.line_search_paths' 'next' needs tune.line_search >= 1 (trials to judge)"),
    (TUNE, {'tune.line_search_keep_inside': True},
     "key 'tune.line_search_keep_inside' needs tune.line_search >= 1 (trials to judge)"),
    (TUNE, {'tune.descent': 'common'},
     'key \'tune.descent\' "common" descends the tracking term and the tail together: it needs tune.tail_fraction > 0'),
    (TUNE, {'tune.tail_fraction': 1.5},
     "key 'tune.tail_fraction' must be <= 1 (the share of paths in the tail), got 1.5"),
]


@pytest.mark.parametrize("base, edits, message", RULES, ids=[str(r[1]) for r in RULES])
def test_a_broken_rule_gets_its_one_line_message(base, edits, message):
    with pytest.raises(ValueError) as info:
        parse_study_config(_edit(base, edits), source="a.toml")
    assert str(info.value) == f"study config a.toml: {message}"


def test_an_unusable_arm_names_the_site_and_the_model():
    with pytest.raises(ValueError, match=r"key 'study.site' is not a usable arm: model .*indy7.xml: no end-effector "
                                         r"site or body named 'nowhere'"):
        parse_study_config(_edit(SWEEP, {"study.site": "nowhere"}), source="a.toml")


@pytest.mark.parametrize("edits", [{"study.nominal_model": "a\nb.xml"}, {"limits.file": "a\nb.json"}])
def test_a_path_with_a_line_break_gets_a_one_line_error(tmp_path, edits):
    with pytest.raises(ValueError) as info:
        parse_study_config(_edit(SWEEP, edits), source="a.toml", base_dir=tmp_path)
    assert "\n" not in str(info.value) and "a\\nb" in str(info.value)


def test_an_unusable_limits_file_name_is_a_one_line_value_error(tmp_path):
    """The file name is longer than the file system allows: an OSError of the limits reader, said at the key."""
    with pytest.raises(ValueError, match=r"^study config a.toml: key 'limits.file' .*x{200}") as info:
        parse_study_config(_edit(SWEEP, {"limits.file": "x" * 300 + ".json"}), source="a.toml", base_dir=tmp_path)
    assert "\n" not in str(info.value)
