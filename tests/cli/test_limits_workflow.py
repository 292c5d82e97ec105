"""A user's limits workflow end to end: `fdc-jax gains --limits L --out G`, then `fdc-jax simulate
--gains G --limits L`: the gains file carries the controller it was chosen for (the governor), and
the motion that the paper's default controller takes outside the limits stays inside them."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import pytest

from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG
from fdc_jax.sim.trajectories import save_npz
from fdc_jax.studies.gains_file import gains_to_json
from fdc_jax.studies.recommended import recommended_gains


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from testlib import wrist_line
    d = tmp_path_factory.mktemp("limits")
    save_npz(jax.tree_util.tree_map(jnp.asarray, wrist_line(T=300, q5_end_deg=-60.0)), d / "line.npz")
    (d / "tight.json").write_text(json.dumps({"qd_max_deg": [0.75 * x for x in PAPER_QD_MAX_DEG],
                                              "qdd_max_deg": [0.75 * x for x in PAPER_QDD_MAX_DEG]}))
    return d


def test_gains_for_limits_then_simulate_within_them(files, main):
    rc, err = main("gains", "--no-check", "--limits", files / "tight.json", "--out", files / "g.json")
    assert rc == 0, err
    saved = json.loads((files / "g.json").read_text())
    assert saved["controller"]["governor"] == "clip" and 0 < saved["controller"]["margin"] < 1
    assert "governor clip" in err
    runs = {}
    for name, extra in (("default", []), ("recommended", ["--gains", files / "g.json"])):
        rc, err = main("simulate", "--trajectory", files / "line.npz", "--limits", files / "tight.json",
                       "--out", files / f"{name}.json", *extra)
        assert rc == 0, err
        runs[name] = json.loads((files / f"{name}.json").read_text())
    d, r = runs["default"], runs["recommended"]
    m = saved["controller"]["margin"]
    for run in (d, r):  # without --gains, simulate runs what `fdc-jax gains` recommends: the same
        assert max(run["qd_ratio_max"], run["qdd_ratio_max"]) <= m * (1 + 1e-12)
        assert "governor clip" in run["controller"]
    assert "what `fdc-jax gains` recommends" in d["gains"] and "paper's gains" in d["gains"]  # the Indy7 keeps them
    assert d["pos_err_mean_mm"] == pytest.approx(r["pos_err_mean_mm"], rel=1e-9)


def test_governor_flag_and_bad_controller_object(files, main):
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--controller", "dls", "--governor", "clip")
    assert rc == 2 and "--governor applies to --controller fdc only" in err and len(err.splitlines()) == 1
    bad = {**json.loads(gains_to_json(recommended_gains())), "controller": {"govenor": "clip"}}
    (files / "bad.json").write_text(json.dumps(bad))
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--gains", files / "bad.json")
    assert rc == 2 and "'controller' must be an object with keys among" in err and "govenor" in err
    assert len(err.splitlines()) == 1


def test_jerk_governor_from_the_command_line(files, main):
    out = files / "jerk.json"
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--limits", files / "tight.json",
                   "--governor", "jerk", "--jerk-time", "0.02", "--out", out)
    assert rc == 0, err
    r = json.loads(out.read_text())
    assert "governor jerk" in r["controller"]
    assert max(r["qd_ratio_max"], r["qdd_ratio_max"]) <= 0.95 * (1 + 1e-12)  # the default margin
    assert r["governed_time_s"] > 0 and r["governed_share_max"] > 0  # it acted on this fast line
    saved = {**json.loads(gains_to_json(recommended_gains())), "controller": {"governor": "jerk", "jerk_time": 0.02}}
    (files / "jerk_gains.json").write_text(json.dumps(saved))  # a gains file carries the jerk governor too
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--limits", files / "tight.json",
                   "--gains", files / "jerk_gains.json", "--out", files / "jerk2.json")
    assert rc == 0, err
    r2 = json.loads((files / "jerk2.json").read_text())
    assert r2["governed_time_s"] == r["governed_time_s"] and r2["pos_err_rms_mm"] == r["pos_err_rms_mm"]
    rc, err = main("simulate", "--trajectory", files / "line.npz", "--limits", files / "tight.json",
                   "--governor", "jerk", "--jerk-time", "-1")
    assert rc == 2 and "jerk_time must be a finite number of seconds > 0" in err and len(err.splitlines()) == 1
