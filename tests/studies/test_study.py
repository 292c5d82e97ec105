"""`fdc_jax.studies.study.run_study` and `fdc-jax study`: settings checked in one line, the pipeline
end to end on a tiny budget (a 6-joint and a 7-joint arm), the chosen point feasible on the training
paths and recorded as judged, and a resume after a kill between stages writing the same files."""

from __future__ import annotations

import json
import shutil

import jax
import numpy as np
import pandas as pd
import pytest

from fdc_jax.control.limits import load_limits, paper_limits
from fdc_jax.model.robot import load_robot
from fdc_jax.sim.metrics import within_limits
from fdc_jax.sim.rollout import simulate
from fdc_jax.studies.gains_file import controller_from_json, gains_from_json
from fdc_jax.studies.study import run_study, study_paths
from fdc_jax.studies.study_settings import StudySettings, make_settings, validate
from testlib import REPO

DETERMINISTIC = ("gains.json", "study.json", "report.md", "front.json")  # timings.json holds the wall times
TINY = dict(n_sweep=3, sweep_batch=2)  # with --quick: 4 gain sets in two batches (a kill can fall between)


@pytest.mark.parametrize("field,value,words", [
    ("n_sweep", 0, "n_sweep must be in [1"), ("span", 1.0, "span must be in (1.0"),
    ("duration", float("nan"), "duration must be finite"), ("seed", 1.5, "seed must be a whole number"),
    ("train_plant", "both", "train_plant must be one of nominal, real"), ("margin", True, "margin must be a number"),
])
def test_bad_settings_are_one_line(field, value, words):
    with pytest.raises(ValueError) as exc:
        make_settings(**{field: value})
    assert words in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="unknown study setting 'spam'"):
        make_settings(spam=1)
    with pytest.raises(ValueError, match="payload_lo_kg .* must be <= payload_hi_kg"):
        validate(StudySettings(payload_lo_kg=4.0))


def test_cli_bad_setting_exits_2_with_one_line(tmp_path, capsys):
    from fdc_jax import cli
    for argv, words in ((["--set", "n_sweep=-1"], "n_sweep must be in"), (["--set", "nope=1"], "expected NAME=VALUE"),
                        (["--set", "span=x"], "'x' is not a number")):
        rc = cli.main(["study", "--quick", "--out", str(tmp_path / "o"), *argv])
        err = capsys.readouterr().err
        assert rc == 2 and words in err and err.count("\n") == 1 and "Traceback" not in err
        assert not (tmp_path / "o").exists()  # refused before any model or folder


def _recorded_summary(out):
    """Per gain set of the stage records, computed here from the raw JSON: the inputs of
    `measure_front` (mean error and worst peak over the live paths, diverged count, feasible)."""
    rows = []
    sweep = json.loads((out / "stages" / "sweep.json").read_text())["content"]
    parts = [(sweep["theta"], sweep["metrics"])]
    if (out / "stages" / "refine.json").is_file():
        ref = json.loads((out / "stages" / "refine.json").read_text())["content"]
        parts.append(([ref["theta"]], ref["metrics"]))
    g = 0
    for thetas, m in parts:
        for i, th in enumerate(thetas):
            f = lambda k: np.array([np.nan if v is None else v for v in m[k][i]], float)
            div = np.asarray(m["diverged"][i], bool)
            qd, qdd, err = f("qd_ratio_max")[~div], f("qdd_ratio_max")[~div], f("pos_err_rms_mm")[~div]
            rows.append({"gain_set": g, "f_cut": np.exp(th[0]), "b0": np.exp(th[1]), "a": np.exp(th[2]),
                         "n_rows": len(div), "n_diverged": int(div.sum()), "pos_err_rms_mm_mean": err.mean(),
                         "qd_ratio_max_max": qd.max(), "qdd_ratio_max_max": qdd.max(),
                         "feasible": bool(not div.any() and max(qd.max(), qdd.max()) <= 1.0)})
            g += 1
    return pd.DataFrame(rows)


def _check_front(out):
    """front.json is `measure_front` of the rows the stages recorded (summarised here from the raw
    JSON), study.json and report.md carry it, and the chosen point is on the front or behind it."""
    from fdc_jax.studies.front_report import measure_front
    front = json.loads((out / "front.json").read_text())
    study = json.loads((out / "study.json").read_text())
    again = measure_front(_recorded_summary(out))
    np.testing.assert_allclose(front["hypervolume"], again.hypervolume, rtol=1e-12)
    np.testing.assert_allclose(front["ref"], again.ref, rtol=1e-12)
    assert front["objectives"] == ["error", "peak"] and front["ref_rule"] == again.ref_rule
    assert [r["gain_set"] for r in front["front"]] == again.front["gain_set"].tolist()
    assert study["front"]["hypervolume"] == front["hypervolume"] and study["front"]["front"] == front["front"]
    c = study["front"]["chosen"]
    pts = np.array([[r[col] for col in front["columns"]] for r in front["front"]])
    x = np.array([c["error"], c["peak"]])
    np.testing.assert_allclose(x, [study["chosen"]["train_err_mm"], study["chosen"]["train_peak_ratio"]], rtol=1e-12)
    on = np.all(np.isclose(pts, x, rtol=1e-12, atol=0), axis=1).any()
    dominated = (np.all(pts <= x, axis=1) & np.any(pts < x, axis=1)).any()
    assert on or dominated  # nothing the study judged lies beyond the front
    assert c["on_front"] == bool(on) and c["dominated_by"] == int((np.all(pts <= x, axis=1)
                                                                    & np.any(pts < x, axis=1)).sum())
    text = (out / "report.md").read_text()
    assert f"{front['hypervolume']:.6g}" in text and "Measured front" in text


def _check_outputs(out, robot, limits, settings):
    """gains.json runs as recorded: the chosen point re-simulated directly (`simulate`, not the
    study's batched judge) on every training path is feasible and has the recorded peaks."""
    summary = json.loads((out / "study.json").read_text())
    g = gains_from_json(out / "gains.json", nv=robot.nv)
    ctrl = controller_from_json(out / "gains.json")
    assert ctrl["governor"] == "clip" and summary["controller"] == ctrl
    c = summary["chosen"]
    np.testing.assert_allclose([float(g.f_cut), float(g.b0), float(g.a)], [c["f_cut"], c["b0"], c["a"]], rtol=1e-12)
    assert "governor" in " ".join(summary["ours"]) and summary["paper"]
    from fdc_jax.control.config import mode
    config = mode(ctrl["mode"], saturation=ctrl["saturation"], governor=ctrl["governor"], margin=ctrl["margin"])
    lim = limits.scaled(settings.limit_scale)
    paths = study_paths(robot, lim, settings)
    assert summary["paths"]["train"] == paths.train_names
    run = jax.jit(jax.vmap(lambda gains, tr: simulate(robot, gains, tr, config, lim)[0], in_axes=(None, 0)))
    m = jax.device_get(run(g, paths.train))
    peaks = np.maximum(m.qd_ratio_max, m.qdd_ratio_max)
    inside = np.asarray(within_limits(m.diverged, m.qd_ratio_max, m.qdd_ratio_max))
    if summary["sweep"]["feasible"] > 0:  # a feasible set existed: the chosen one is feasible too
        assert inside.all(), peaks
    assert c["train_feasible"] == bool(inside.all())
    np.testing.assert_allclose(np.max(peaks), c["train_peak_ratio"], rtol=1e-9)  # recorded as judged
    assert set(summary["holdout"]) == {"derived", "chosen"}
    assert 0.0 <= summary["holdout"]["chosen"]["inside"] <= 1.0
    assert (out / "report.md").read_text().count("![") == 2 and (out / "frontier.png").stat().st_size > 1000
    _check_front(out)
    return summary


@pytest.mark.slow
def test_indy7_study_end_to_end_and_resume(tmp_path):
    robot, limits = load_robot(), paper_limits()
    s = make_settings(quick=True, **TINY)
    full = tmp_path / "full"
    run_study(robot, limits, full, s, progress=False)
    _check_outputs(full, robot, limits, s)
    # a kill between the sweep's two batches: the first batch recorded, nothing after it
    killed = tmp_path / "killed"
    run_study(robot, limits, killed, s, progress=False, until="sweep")
    (killed / "stages" / "sweep.json").unlink()
    (killed / "stages" / "sweep_00001.json").unlink()
    run_study(robot, limits, killed, s, progress=False, until="refine", resume=True)  # and one after refine
    run_study(robot, limits, killed, s, progress=False, resume=True)
    for name in DETERMINISTIC:
        assert (killed / name).read_bytes() == (full / name).read_bytes(), name
    with pytest.raises(ValueError, match="another config"):  # other settings never read these stages
        run_study(robot, limits, killed, make_settings(quick=True, **{**TINY, "seed": 1}), progress=False,
                  resume=True)


@pytest.mark.slow
def test_panda_study_through_the_cli(tmp_path):
    from fdc_jax import cli
    out = tmp_path / "panda"
    argv = ["study", "--model", REPO / "models" / "panda.xml", "--out", out, "--quick", "--no-progress",
            "--set", "n_sweep=3", "--set", "sweep_batch=4", "--set", "refine_epochs=0"]
    assert cli.main([str(a) for a in argv]) == 0
    robot = load_robot(REPO / "models" / "panda.xml")
    summary = _check_outputs(out, robot, load_limits(REPO / "models" / "panda_limits.json", 7),
                             make_settings(quick=True, n_sweep=3, sweep_batch=4, refine_epochs=0))
    assert summary["arm"]["nv"] == 7 and summary["refine"] is None
    assert summary["real_plant"]["source"] == "derived from the nominal model"
    shutil.rmtree(out / "paths")  # --resume rewrites the paths and repeats nothing else
    assert cli.main([str(a) for a in argv + ["--resume"]]) == 0
    assert json.loads((out / "study.json").read_text()) == summary
