"""`fdc-jax simulate` with an arm's joint ranges and torque limits (issue 33): a limits file's
q_min_deg, q_max_deg and tau_max reach the metrics and `--governor-range-torque`; bad values are one
line; the `real_plant` block appears only when the real plant was used (`--nric`)."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG
from fdc_jax.sim.trajectories import save_npz

_INF = 1e9  # "no limit" in a JSON file [deg, N m]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from testlib import wrist_line
    d = tmp_path_factory.mktemp("arm_limits")
    save_npz(jax.tree_util.tree_map(jnp.asarray, wrist_line(T=300, q5_end_deg=-60.0)), d / "line.npz")
    base = {"qd_max_deg": [0.5 * x for x in PAPER_QD_MAX_DEG], "qdd_max_deg": [0.5 * x for x in PAPER_QDD_MAX_DEG]}
    q_max = [_INF] * 6
    q_max[4] = -85.0  # joint 5 moves from -90 deg toward -60 deg on this line
    (d / "range.json").write_text(json.dumps({**base, "q_max_deg": q_max, "tau_max": [_INF] * 6,
                                              "note": "joint 5 ends at -85 deg"}))
    (d / "tau.json").write_text(json.dumps({**base, "tau_max": [1.0] * 6, "note": "far below gravity's torque"}))
    (d / "bad_range.json").write_text(json.dumps({**base, "q_min_deg": 10.0, "q_max_deg": 5.0}))
    (d / "bad_tau.json").write_text(json.dumps({**base, "tau_max": [10.0, 0.0, 1, 1, 1, 1]}))
    return d


def _simulate(files, main, name, *extra):
    out = files / f"{name}.json"
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--limits", files / "range.json",
                   "--governor", "clip", "--out", out, *extra)
    assert rc == 0, err
    return json.loads(out.read_text()) | {"stderr": err}


def test_range_from_the_limits_file_is_reported_and_kept(files, main):
    off = _simulate(files, main, "off")
    on = _simulate(files, main, "on", "--governor-range-torque")
    assert off["q_range_margin_min_deg"] < -1.0 and on["q_range_margin_min_deg"] >= 0.0
    warning = [line for line in off["stderr"].splitlines() if "leaves its range" in line]  # said, with the way out
    assert warning == [f"fdc-jax simulate: warning: joint 5 leaves its range by {-off['q_range_margin_min_deg']:.3g} "
                       f"deg (q_range_margin_deg); --governor-range-torque (ours) keeps the nominal robot inside them"]
    assert "leaves its range" not in on["stderr"] and "x tau_max" not in on["stderr"] + off["stderr"]
    assert "ours" in on["controller"] and "ours" not in off["controller"]
    assert off["det_J_abs_min"] > 0 and off["tau_ratio_max"] > 0
    assert "real_plant" not in off  # the real plant was not used


def test_a_torque_beyond_tau_max_is_said(files, main):
    out = files / "tau_run.json"
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--limits", files / "tau.json", "--out", out)
    ratio = json.loads(out.read_text())["tau_ratio_max"]
    assert rc == 0 and ratio > 1, err
    assert f"warning: the torque reaches {ratio:.3g} x tau_max (tau_ratio_max); --governor-range-torque" in err


def test_held_start_holds_the_real_plant_at_q0(files, main):
    """--start held (ours): the real plant's NRIC integral starts where it holds q0 against the real gravity and
    payload, so the step-0 release (the payload dropping) is gone; --start without --nric is refused."""
    runs = {}
    for start in ("rest", "held"):
        out, trace = files / f"start_{start}.json", files / f"start_{start}.npz"
        rc, err = main("simulate", "--trajectory", files / "line.npz", "--nric", "--start", start, "--out", out,
                       "--trace", trace)
        assert rc == 0, err
        runs[start] = (json.loads(out.read_text()), np.load(trace))
    assert "held start (ours)" in runs["held"][0]["controller"] and "held" not in runs["rest"][0]["controller"]
    # the real plant's first acceleration on the joints the nominal robot keeps still (all but joint 5): the
    # release from rest, the inertia mismatch alone when held
    still = np.abs(runs["rest"][1]["qdd_n"][0]) < 0.1
    rest, held = (np.abs(runs[k][1]["qdd"][0][still]).max() for k in ("rest", "held"))
    assert still.sum() == 5 and rest > 1.0 and held < 0.05, (rest, held)
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--start", "held")
    assert rc == 2 and "--start applies with --nric only" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("name, words", [("bad_range", "'q_min_deg' >= 'q_max_deg'"),
                                         ("bad_tau", "'tau_max' has values out of bounds")])
def test_bad_joint_limits_are_one_line(files, main, name, words):
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--limits", files / f"{name}.json")
    assert rc == 2 and words in err and len(err.strip().splitlines()) == 1, err


def test_real_plant_block_only_with_nric(files, main):
    out = files / "dls.json"
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--controller", "dls", "--out", out)
    assert rc == 0, err
    assert "real_plant" not in json.loads(out.read_text())
