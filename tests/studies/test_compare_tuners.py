"""studies/compare_tuners.py's evaluator: the metrics of `simulate` for each gain set and path, on the
nominal plant or, with a real plant, through NRIC; and its objective's per-path terms."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import Limits, paper_limits
from fdc_jax.model.real_plant import PAYLOAD_KG, real_plant_for
from fdc_jax.model.robot import load_robot, with_payload
from fdc_jax.sim.rollout import simulate
from fdc_jax.sim.trajectories import random_singular
from fdc_jax.studies.designs import payload_bands
from testlib import load_study


@pytest.fixture(scope="module")
def ct():
    return load_study("compare_tuners")


def test_evaluator_drives_the_real_plant_through_nric(ct):
    nominal = load_robot()
    real = real_plant_for(nominal)[0]
    lim = paper_limits()
    limits = Limits(lim.qd_max * 0.5, lim.qdd_max * 0.5)
    trajs = jax.tree_util.tree_map(jnp.asarray, random_singular(5, 2, duration=0.1))
    thetas = np.log([[300.0, 50.0, 0.04], [2000.0, 5.0, 0.1]])
    config = mode("JD+CFS", saturation="continuous", governor="clip", margin=0.95, nric=True)
    m = ct.Evaluator(nominal, config, limits, real)(thetas, trajs)
    on_nominal = mode("JD+CFS", saturation="continuous", governor="clip", margin=0.95)
    m_nominal = ct.Evaluator(nominal, on_nominal, limits)(thetas, trajs)
    for i, th in enumerate(np.exp(thetas)):
        g = paper().replace(f_cut=th[0], b0=th[1], a=th[2])
        for k in range(2):
            tr = jax.tree_util.tree_map(lambda x: x[k], trajs)
            ref = simulate(nominal, g, tr, config, limits, real=real, decimation=tr.t.shape[0])[0]
            np.testing.assert_allclose(m.pos_err_rms_mm[i, k], ref.pos_err_rms_mm, rtol=1e-10)
            np.testing.assert_allclose(m.qdd_ratio_max[i, k], ref.qdd_ratio_max, rtol=1e-10)
    assert not np.allclose(m.qdd_ratio_max, m_nominal.qdd_ratio_max, rtol=1e-3)  # the plant matters
    # (trajectories, payloads): path k drives the real plant with payloads[k]; its own mass gives the bare rows
    loaded = ct.Evaluator(nominal, config, limits, real)(thetas, (trajs, jnp.asarray([PAYLOAD_KG, 3.0])))
    np.testing.assert_allclose(loaded.qdd_ratio_max[:, 0], m.qdd_ratio_max[:, 0], rtol=1e-12)
    tr = jax.tree_util.tree_map(lambda x: x[1], trajs)
    for i, th in enumerate(np.exp(thetas)):
        g = paper().replace(f_cut=th[0], b0=th[1], a=th[2])
        ref = simulate(nominal, g, tr, config, limits, real=with_payload(real, 3.0), decimation=tr.t.shape[0])[0]
        np.testing.assert_allclose(loaded.qdd_ratio_max[i, 1], ref.qdd_ratio_max, rtol=1e-10)
        np.testing.assert_allclose(loaded.pos_err_rms_mm[i, 1], ref.pos_err_rms_mm, rtol=1e-10)
    assert not np.allclose(loaded.qdd_ratio_max[:, 1], m.qdd_ratio_max[:, 1], rtol=1e-6)  # 3 kg is felt


def test_payload_bands_split_the_range_in_thirds():
    kg = np.array([0.0, 0.5, 1.0, 1.5, 2.9, 3.0])
    inside = np.array([True, False, True, True, False, True])
    bands = payload_bands(kg, inside, (0.0, 3.0))
    assert list(bands) == ["inside_0-1kg", "inside_1-2kg", "inside_2-3kg"]
    np.testing.assert_allclose(list(bands.values()), [0.5, 1.0, 0.5])  # 1 kg opens the middle band, 3 kg closes the last
    assert np.isnan(payload_bands(np.array([0.2]), np.array([True]), (0.0, 3.0))["inside_2-3kg"])


def test_objective_counts_every_path(ct):
    class M:  # two gain sets x three paths
        pos_err_rms_mm = np.array([[1.0, 2.0, 4.0], [1.0, 1.0, 1.0]])
        rot_err_rms_deg = np.ones((2, 3))
        qd_ratio_max = np.array([[0.5, 0.5, 0.5], [0.5, 1.5, 0.5]])
        qdd_ratio_max = np.array([[0.9, 0.9, 1.2], [0.5, 0.5, 0.5]])
        diverged = np.array([[False, False, False], [False, False, True]])
    J, worst = ct.objective(M, (1.0, 1.0), 10.0)
    np.testing.assert_allclose(J, [(7.0 / 3 + 1.0) + 10.0 * 0.2 / 3, (1.0 + 1.0 + 10.0 + 2.0) / 3 + 10.0 * (0.5 + 10.0) / 3])
    np.testing.assert_allclose(worst, [0.2, 10.0])
    # train_margin t: the excess over (1 - t) x the limits (0.9 / 0.8 - 1 on path 0 and 1, 1.2 / 0.8 - 1 on 2)
    J, worst = ct.study_J(M, (1.0, 1.0), {"mu": 10.0, "train_margin": 0.2})
    np.testing.assert_allclose(J[0], 7.0 / 3 + 1.0 + 10.0 * (0.125 + 0.125 + 0.5) / 3)
    np.testing.assert_allclose(worst[0], 0.5)
    # the tail term: mu (mean of the worst ceil(alpha n) peak ratios - target)+; alpha 0.5 of 3 paths: the
    # worst 2. Set 0: ratios 0.9, 0.9, 1.2 -> (1.2 + 0.9) / 2 - 0.95; set 1: 0.5, 1.5, 10 (diverged) -> 5.75 - 0.95
    J0, _ = ct.objective(M, (1.0, 1.0), 10.0)
    J, _ = ct.study_J(M, (1.0, 1.0), {"mu": 10.0, "tail_fraction": 0.5, "tail_target": 0.95})
    np.testing.assert_allclose(J - J0, 10.0 * np.array([1.05 - 0.95, 5.75 - 0.95]))
    J, _ = ct.objective(M, (1.0, 1.0), 10.0, tail_fraction=0.5, tail_target=2.0)  # under the target: free
    np.testing.assert_allclose(J[0], J0[0])
    # "reference": the target is the reference gains' own CVaR on the training paths (row 0 of M here)
    ref = ct.resolve_tail({"mu": 10.0, "tail_fraction": 0.5, "tail_target": "reference"},
                          type("R", (), {k: getattr(M, k)[:1] for k in ("qd_ratio_max", "qdd_ratio_max", "diverged")}))
    assert ref["tail_target"] == pytest.approx(1.05)
    assert ct.resolve_tail({"tail_target": 0.9}, None) == {"tail_target": 0.9}


def _run_dir(tmp_path, ends):
    """A gradient run's history.csv and summary.json: 2 steps per epoch, epoch e evaluated at ends[e-1]."""
    import json

    import pandas as pd
    start = [100.0, 10.0, 0.1]
    rows = []
    for e, th in enumerate([start] + ends[:-1]):
        for step in range(2):
            rows.append({"epoch": e, "step": 2 * e + step, "f_cut": th[0] * (1 + 0.01 * step), "b0": th[1], "a": th[2]})
    pd.DataFrame(rows).to_csv(tmp_path / "history.csv", index=False)
    (tmp_path / "summary.json").write_text(json.dumps({"tuned": dict(zip(("f_cut", "b0", "a"), ends[-1]))}))
    return tmp_path


def test_epoch_iterates_are_the_epoch_ends(ct, tmp_path):
    """Epoch e ends at the iterate the first step of epoch e + 1 evaluated; the last is the final
    iterate; k of them are spaced evenly back from the last."""
    ends = [[200.0 + e, 20.0, 0.2] for e in range(5)]
    run = _run_dir(tmp_path, ends)
    th, idx = ct.epoch_iterates(run, 5)
    assert idx == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(np.exp(th), ends, rtol=1e-12)
    th, idx = ct.epoch_iterates(run, 2)
    assert idx == [2, 4]
    np.testing.assert_allclose(np.exp(th), [ends[2], ends[4]], rtol=1e-12)
    assert ct.epoch_iterates(run, 1)[1] == [4] and ct.epoch_iterates(run, 9)[1] == [0, 1, 2, 3, 4]


class _FixedEvaluator:
    """An evaluator whose metrics are those of a table keyed by f_cut (one path)."""

    def __init__(self, err_of):
        self.err_of, self.row_steps = err_of, 0

    def __call__(self, thetas, trajs):
        f = np.round(np.exp(np.asarray(thetas)[:, 0]))
        self.row_steps += len(f) * 10

        class M:
            pos_err_rms_mm = np.array([[self.err_of[x]] for x in f])
            rot_err_rms_deg = np.ones((len(f), 1))
            qd_ratio_max = np.full((len(f), 1), 0.5)
            qdd_ratio_max = np.full((len(f), 1), 0.5)
            diverged = np.zeros((len(f), 1), bool)
        return M


def test_select_iterate_returns_the_best_judged_and_charges_it(ct, tmp_path):
    ends = [[200.0, 20.0, 0.2], [300.0, 20.0, 0.2], [400.0, 20.0, 0.2]]
    run = _run_dir(tmp_path, ends)
    cfg = {"mu": 1.0, "tracking": "ratio", "select_iterates": 2}
    start = (np.log([100.0, 10.0, 0.1]), 5.0, 0.0)
    ev = _FixedEvaluator({200.0: 1.0, 300.0: 0.5, 400.0: 2.0})
    sel = ct.select_iterate(ev, None, (1.0, 1.0), cfg, run, start)
    assert sel["pick"] == "epoch 2" and sel["select_row_steps"] == 20  # epochs 2 and 3 judged, 2 rows
    np.testing.assert_allclose(np.exp(sel["theta"]), ends[1])
    assert sel["train_J"] == 1.5 and sel["candidates_J"] == {"start": 5.0, "epoch 2": 1.5, "last": 3.0}
    sel = ct.select_iterate(ev, None, (1.0, 1.0), cfg, run, (start[0], 1.0, 0.0))  # a start no iterate beats
    assert sel["pick"] == "start" and sel["train_J"] == 1.0
    sel = ct.select_iterate(ev, None, (1.0, 1.0), {**cfg, "select_iterates": 0}, run, start)
    assert sel["pick"] == "last" and sel["select_row_steps"] == 0  # the final iterate, judged uncharged
    np.testing.assert_allclose(np.exp(sel["theta"]), ends[2])


def test_committed_configs_load_and_bad_selection_is_refused(ct, tmp_path):
    from testlib import REPO
    for path in sorted((REPO / "studies" / "configs").glob("compare_tuners*.toml")):
        ct.load_config(path)
    good = (REPO / "studies" / "configs" / "compare_tuners_nric_select.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(good.replace("select_iterates = 4", "select_iterates = -1"))
    with pytest.raises(ValueError, match="key 'select_iterates' must be >= 0, got -1"):
        ct.load_config(bad)
    loaded = (REPO / "studies" / "configs" / "compare_tuners_nric_payload.toml").read_text()
    assert ct.load_config(REPO / "studies" / "configs" / "compare_tuners_nric_payload.toml")["payload_kg"] == [0.0, 3.0]
    for text, msg in [(loaded.replace("nric = true", "nric = false"), "'payload_kg' needs nric = true"),
                      (loaded.replace("payload_kg = [0.0, 3.0]", "payload_kg = [3.0, 1.0]"),
                       r"'payload_kg' must be \[lo, hi\] with 0 <= lo <= hi \[kg\], got \[3.0, 1.0\]"),
                      (loaded.replace("payload_kg = [0.0, 3.0]", "payload_kg = 2.0"), "'payload_kg' must be a list"),
                      (loaded + 'constraint = "barrier"\n', "'constraint' must be one of penalty, augmented_lagrangian"),
                      (loaded + "train_margin = 1.0\n", "'train_margin' must be < 1 .*, got 1.0"),
                      (loaded + "gradient_paths = 63\n", "'gradient_paths' must be >= the 64 training paths, got 63"),
                      (loaded + 'train_margin = "5 %"\n', "'train_margin' must be a number, got '5 %'"),
                      (loaded + "tuner_seed = -3\n", "'tuner_seed' must be >= 0, got -3"),
                      (loaded + "tuner_seed = 1.5\n", "'tuner_seed' must be an integer, got 1.5"),
                      (loaded + 'line_search_paths = "all"\n', "'line_search_paths' must be one of batch, next"),
                      (loaded + "line_search_keep_inside = 1\n", "'line_search_keep_inside' must be true or false"),
                      (loaded + "tail_fraction = 1.5\n", "'tail_fraction' must be <= 1"),
                      (loaded + "tail_target = 0\n", "'tail_target' must be a number > 0 or \"reference\", got 0"),
                      (loaded + 'tail_target = "reference"\n', "'tail_target' \"reference\" needs tail_fraction > 0"),
                      (loaded + 'descent = "common"\n', "'descent' \"common\" needs tail_fraction > 0"),
                      (loaded + 'tail_fraction = 0.5\ndescent = "both"\n', "'descent' must be one of joint, common"),
                      (loaded + "clip_nrom = 1.0\n", "'clip_nrom' is unknown \\(expected one of: seed, duration"),
                      (loaded.replace("n_trials = 32", ""), "'n_trials' is required"),
                      (loaded + 'methods = ["sobol", "grid"]\n', "'methods' must be a list of some of sobol")]:
        bad.write_text(text)
        with pytest.raises(ValueError, match=f"^compare config {bad}: key {msg}") as exc:
            ct.load_config(bad)
        assert "\n" not in str(exc.value)
    # a budget that buys less than one epoch of the gradient tuner's paths is refused before it runs
    cfg = {**ct.load_config(REPO / "studies" / "configs" / "compare_tuners_nric_payload_fresh.toml"), "n_trials": 16}
    with pytest.raises(ValueError, match="buys 3 steps of 64 paths, less than one epoch of its 384"):
        ct.run_gradient({f"p{i}": None for i in range(384)}, 0.5, cfg, tmp_path, (1.0, 1.0), 100, budget_paths=64)
    with pytest.raises(SystemExit) as e:  # --methods names only known methods, before any compute
        ct.main(["--config", str(REPO / "studies" / "configs" / "compare_tuners_nric_payload.toml"),
                 "--out", str(tmp_path / "o"), "--methods", "sobol,grid"])
    assert e.value.code == 2 and not (tmp_path / "o").exists()
    with pytest.raises(SystemExit) as e:
        ct.main(["--config", str(REPO / "studies" / "configs" / "compare_tuners_nric_payload.toml"),
                 "--out", str(tmp_path / "o"), "--tuner-seed", "-1"])
    assert e.value.code == 2 and not (tmp_path / "o").exists()


def test_resume_continues_the_checkpoint_a_killed_study_left(ct, tmp_path, monkeypatch):
    """`--resume` hands a gradient run's checkpoint to `run_tune` untouched; a fresh run, or a resume
    that finds no checkpoint (killed before the first save), starts from an empty folder. The
    gradient's budget never exceeds the sweep's (run_tune itself is tested with kill -9 in
    test_tune_checkpoint.py)."""
    seen, given = [], []

    def fake_run_tune(tune_cfg, run_dir, *, progress, train, holdout, resume):
        seen.append((resume, sorted(p.name for p in run_dir.iterdir()) if run_dir.exists() else None,
                     tune_cfg["tune"]["epochs"], tune_cfg["tune"].get("line_search_paths", "batch"),
                     tune_cfg["tune"].get("line_search_keep_inside", False)))
        given.append(tune_cfg["tune"])
        run_dir.mkdir(parents=True, exist_ok=True)
        return run_dir / "gains.json"

    monkeypatch.setattr("fdc_jax.studies.tune_run.run_tune", fake_run_tune)
    cfg = {"n_trials": 4, "grad_batch": 1, "seed": 0, "duration": 0.005, "learning_rate": 0.1, "mu": 10.0}
    train, T = {"a": None, "b": None}, 10
    run_dir = tmp_path / "gradient_s0.5"
    run_dir.mkdir()
    (run_dir / "checkpoint.npz").write_bytes(b"saved")
    (run_dir / "history.csv").write_text("step\n0\n")
    info = ct.run_gradient(train, 0.5, cfg, tmp_path, (1.0, 1.0), T, resume=True)
    assert seen[-1][:2] == (True, ["checkpoint.npz", "history.csv"])
    assert info["run_dir"] == run_dir and info["row_steps"] <= cfg["n_trials"] * len(train) * T
    assert info["steps"] == cfg["n_trials"] * len(train) * T // (3 * cfg["grad_batch"] * T)
    ct.run_gradient(train, 0.5, cfg, tmp_path, (1.0, 1.0), T, resume=False)
    assert seen[-1][:2] == (False, None)  # a new study clears an old run's folder
    ct.run_gradient(train, 0.5, cfg, tmp_path, (1.0, 1.0), T, resume=True)
    assert seen[-1][:2] == (False, None)  # no checkpoint to continue from: afresh
    # line_search = k: each step is charged k more rollouts, so the budget buys fewer steps
    info = ct.run_gradient(train, 0.5, {**cfg, "n_trials": 8}, tmp_path, (1.0, 1.0), T)
    assert info["steps"] == 4 and info["row_steps"] == 3 * 4 * T  # 160 budget rows: 5 steps of 30, whole epochs
    info = ct.run_gradient(train, 0.5, {**cfg, "n_trials": 8, "line_search": 2}, tmp_path, (1.0, 1.0), T)
    assert info["steps"] == 2 and info["row_steps"] == 5 * 2 * T  # 3 steps of 50: one epoch of 2
    assert seen[-1][2] == 1
    # line_search_paths = "next": the step's start judged on the next step's paths, one rollout more
    info = ct.run_gradient(train, 0.5, {**cfg, "n_trials": 12, "line_search": 2, "line_search_paths": "next"},
                           tmp_path, (1.0, 1.0), T)
    assert info["steps"] == 4 and info["row_steps"] == 6 * 4 * T  # 240 rows buy 4 steps of 60 (5 at 50 before)
    assert seen[-1][3] == "next" and seen[-1][4] is False
    ct.run_gradient(train, 0.5, {**cfg, "n_trials": 12, "line_search": 2, "line_search_keep_inside": True},
                    tmp_path, (1.0, 1.0), T)
    assert seen[-1][3:] == ("batch", True)  # no rollout more: the trials' own paths are counted
    # descent = "common": a second backward pass per step (the tail's cotangent), one rollout more
    info = ct.run_gradient(train, 0.5, {**cfg, "n_trials": 14, "line_search": 2, "line_search_paths": "next",
                                        "tail_fraction": 0.5, "descent": "common"}, tmp_path, (1.0, 1.0), T)
    assert info["steps"] == 4 and info["row_steps"] == 7 * 4 * T  # 280 rows buy 4 steps of 70
    assert given[-1]["descent"] == "common" and "descent" not in given[-2]


TINY = """seed = 0
duration = 0.1
n_train = 2
holdout_per_kind = 1
n_trials = 2
batch = 2
scales = [0.5]
margin = 0.95
mu = 10.0
grad_batch = 1
learning_rate = 0.1
nonsingular_duration = 0.1
saturation = "continuous"
methods = ["sobol"]
"""


def test_resume_skips_finished_stages_and_refuses_another_configs(ct, tmp_path, monkeypatch):
    """Each method's pick and each judged row is saved as it ends (--out/stages): a study killed
    after the sweep and one judged row resumes without tuning again, judges only what was left,
    and writes the results of an uninterrupted run. Stages of another config are refused."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    ct.main(["--config", str(cfg), "--out", str(out)])
    full = (out / "results.csv").read_text()
    names = sorted(p.name for p in (out / "stages").iterdir())
    assert names == ["pick_s0.5_sobol.json", "row_s0.5_paper__JD+CFS_.json",
                     "row_s0.5_paper__study_controller_.json", "row_s0.5_sobol.json"]
    (out / "stages" / "row_s0.5_sobol.json").unlink()  # killed while judging the sweep's pick
    (out / "results.csv").unlink()

    def no_sweep(*a, **k):
        raise AssertionError("a finished stage ran again")

    monkeypatch.setattr("fdc_jax.studies.compare_run.run_sobol", no_sweep)  # the study, in the package
    judged = []
    from fdc_jax.studies import judge
    real_judge = judge.objective  # study_J's J, in the package
    monkeypatch.setattr(judge, "objective", lambda *a, **k: judged.append(1) or real_judge(*a, **k))
    ct.main(["--config", str(cfg), "--out", str(out), "--resume"])
    assert (out / "results.csv").read_text() == full
    assert (out / "stages" / "row_s0.5_sobol.json").is_file()
    assert len(judged) == 1 + 3  # the refs on the training paths, then one row on its 3 held-out kinds
    cfg.write_text(TINY.replace("mu = 10.0", "mu = 20.0"))
    with pytest.raises(ValueError, match="written by another config"):
        ct.main(["--config", str(cfg), "--out", str(out), "--resume"])


def test_watchdog_ends_a_stalled_evaluation(tmp_path):
    """--watchdog S: an evaluation running past S seconds ends the process (status 1) with every
    thread's traceback, instead of stalling the study; a bad value exits 2."""
    import subprocess
    import sys
    from testlib import REPO
    code = ("import time; from fdc_jax.studies import judge\n"
            "judge.set_watchdog(0.5)\nwith judge.watched():\n    time.sleep(0.1)\nprint('fast one passed', flush=True)\n"
            "with judge.watched():\n    time.sleep(30)\nprint('not reached')\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "fast one passed" in r.stdout and "not reached" not in r.stdout
    assert "Timeout" in r.stderr and '<string>", line 7' in r.stderr  # the traceback names the stalled line
    r = subprocess.run([sys.executable, "studies/compare_tuners.py", "--watchdog", "0", "--out", str(tmp_path / "o")],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--watchdog must be > 0" in r.stderr and not (tmp_path / "o").exists()


@pytest.mark.parametrize("text, says", [
    (None, "No such file"),  # no file at the path
    ("seed = [\n", "compare config"),  # not TOML
    ("seed = 0\n", "key 'duration' is required"),
])
def test_a_bad_config_is_one_line_and_exit_2(ct, tmp_path, capsys, text, says):
    path = tmp_path / "c.toml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(SystemExit) as e:
        ct.main(["--config", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "Traceback" not in err and says in err.splitlines()[-1]


def test_set_changes_or_adds_a_key_of_the_schema(ct, tmp_path, capsys):
    from testlib import REPO
    small = REPO / "studies" / "configs" / "compare_tuners_small.toml"
    cfg = ct.load_config(small, ["n_trials=4", "scales=[0.5]"])
    assert cfg["n_trials"] == 4 and cfg["scales"] == [0.5] and ct.load_config(small)["n_trials"] != 4
    assert "clip_norm" not in ct.load_config(small)  # a key the file does not give: the comparison's default
    added = ct.load_config(small, ["clip_norm=1", "tail_fraction=0.25", "tail_target=reference"])
    assert added["clip_norm"] == 1.0 and added["tail_target"] == "reference"
    assert ct.load_config(small, ["tail_fraction=0.25", "tail_target=0.9"])["tail_target"] == 0.9
    for item, says in [("n_trials=1.5", "is not a whole number"), ("nope=1", "expected NAME=VALUE"),
                       ("clip_norm=0", "key 'clip_norm' must be > 0, got 0"),
                       ("tail_target=reference", "key 'tail_target' \"reference\" needs tail_fraction > 0")]:
        with pytest.raises(SystemExit) as e:
            ct.main(["--config", str(small), "--set", item, "--out", str(tmp_path / "out")])
        assert e.value.code == 2 and says in capsys.readouterr().err
