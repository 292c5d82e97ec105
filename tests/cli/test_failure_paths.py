"""Bad input on the failure paths of the CLI: a bad `gains --limits` file and bad distributed flags
each give exit status 2 and one line naming what is wrong, before any work, and lose nothing (an
existing output file is left as it was)."""

from __future__ import annotations

import json

import pytest

from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG

_QD, _QDD = list(PAPER_QD_MAX_DEG), list(PAPER_QDD_MAX_DEG)
BAD_LIMITS = {  # file content -> words of the one-line error
    "missing key": (json.dumps({"qd_max_deg": _QD}), ("missing keys", "qdd_max_deg")),
    "short": (json.dumps({"qd_max_deg": _QD[:5], "qdd_max_deg": _QDD}), ("qd_max",)),
    "negative": (json.dumps({"qd_max_deg": _QD, "qdd_max_deg": _QDD[:4] + [-1.0] + _QDD[5:]}), ("qdd_max", "> 0")),
    "nan": (json.dumps({"qd_max_deg": _QD, "qdd_max_deg": _QDD}).replace(str(_QDD[2]), "NaN", 1), ("qdd_max", "finite")),
    "truncated": ('{"qd_max_deg": [100,', ("not valid JSON",)),
    "a string": (json.dumps({"qd_max_deg": "fast", "qdd_max_deg": _QDD}), ("qd_max",)),
}


def _one_line(rc, err, *words):
    assert rc == 2 and "Traceback" not in err, (rc, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), err


@pytest.mark.parametrize("case", list(BAD_LIMITS))
def test_gains_with_a_bad_limits_file_is_one_line_and_keeps_the_old_output(tmp_path, main, case):
    text, words = BAD_LIMITS[case]
    (tmp_path / "bad.json").write_text(text)
    out = tmp_path / "gains.json"
    out.write_text("the gains of an earlier run\n")
    rc, err = main("gains", "--limits", tmp_path / "bad.json", "--out", out)
    _one_line(rc, err, "bad.json", *words)
    assert out.read_text() == "the gains of an earlier run\n"


def test_gains_with_a_missing_limits_file(tmp_path, main):
    rc, err = main("gains", "--limits", tmp_path / "absent.json", "--out", tmp_path / "g.json")
    _one_line(rc, err, "absent.json", "not found")
    assert not (tmp_path / "g.json").exists()


@pytest.mark.parametrize("flags, words", [
    (["--coordinator", "127.0.0.1:1"], ("--coordinator needs --num-processes and --process-id",)),
    (["--num-processes", "2", "--process-id", "0"], ("need --coordinator",)),
    (["--process-id", "1"], ("need --coordinator",)),
    (["--coordinator", "nohost", "--num-processes", "1", "--process-id", "0"], ("HOST:PORT", "nohost")),
    (["--coordinator", "127.0.0.1:1", "--num-processes", "2", "--process-id", "2"], ("process_id", "num_processes")),
    (["--coordinator", "127.0.0.1:1", "--num-processes", "0", "--process-id", "0"], ("process_id", "num_processes")),
])
def test_bad_distributed_flags_are_one_line_before_any_work(tmp_path, main, flags, words):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text('[study]\nduration = 0.05\n[design]\nkind = "sobol"\nn = 2\n[vary.f_cut]\nrange = [20.0, 200.0]\n'
                   '[trajectories]\nbuiltin = ["wrist"]\n')
    rc, err = main("sweep", cfg, "--out", tmp_path / "out", "--no-progress", *flags)
    _one_line(rc, err, *words)
    assert not (tmp_path / "out").exists()


def test_gains_on_an_arm_whose_home_is_singular_takes_a_near_posture_and_says_so(tmp_path, main):
    """A model without a 'home' keyframe whose qpos0 is singular (the iiwa14 upright and stretched; a
    URDF cannot carry a keyframe): the gains are derived at the nearest well-conditioned posture
    (fdc_jax.model.home), and one note line names the posture and the keyframe that chooses another."""
    from fdc_jax.model.robot import MODELS_DIR
    text = (MODELS_DIR / "iiwa14.xml").read_text()
    start, end = text.index("<keyframe>"), text.index("</keyframe>") + len("</keyframe>")
    (tmp_path / "arm.xml").write_text(text[:start] + text[end:])
    (tmp_path / "arm_limits.json").write_text((MODELS_DIR / "iiwa14_limits.json").read_text())
    rc, err = main("gains", "--model", tmp_path / "arm.xml", "--no-refine", "--no-check",
                   "--out", tmp_path / "gains.json")
    assert rc == 0, err
    notes = [line for line in err.splitlines() if "note:" in line]
    assert len(notes) == 1 and "qpos0 [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0] deg is singular" in notes[0], err
    assert "keyframe 'home'" in notes[0]
    assert (tmp_path / "gains.json").exists()
