"""The `fdc-jax` command on bad input: exit code 2, one line on stderr naming the problem, no traceback.

The first case of each kind of bad input, and one of each command, runs the command as a subprocess
(what only a process shows: its stderr from import to exit, MuJoCo's own output, the exit code; each
pays for a JAX import, ~3 s; all of them fail before any rollout is compiled); the rest call
`cli.main` in this process. One subprocess runs a whole simulation towards a target 2 m outside the workspace.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fdc_jax import cli
from fdc_jax.studies.recommended import recommended_gains
from fdc_jax.studies.gains_file import gains_to_json

REPO = Path(__file__).resolve().parents[2]
CACHE = os.environ["FDC_JAX_CACHE_DIR"]  # set by conftest
DT = 0.0005  # [s]
T = 300  # samples of the test trajectories (0.15 s), as in test_reliability's extreme targets
HOME = np.deg2rad([0.0, 0.0, -90.0, 0.0, -90.0, 0.0])
HOME_P = np.array([0.35, -0.1865, 0.5215])  # [m] tcp at HOME
HOME_QUAT = np.array([0.0, 0.0, 1.0, 0.0])  # [w, x, y, z] tcp at HOME: 180 deg about y

_TWO_LINKS = """
<mujoco>
  <worldbody>
    <body name="a">
      <joint name="j0" type="hinge" axis="0 0 1"/>
      <geom type="sphere" size="0.1" mass="1"/>
      <body name="b" pos="0.5 0 0">
        <joint name="j1" type="hinge" axis="0 1 0"/>
        <geom type="sphere" size="0.1" mass="1"/>
        <site name="tcp" pos="0.5 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _hold(n: int = T) -> dict[str, np.ndarray]:
    """Fields of a trajectory file that holds the HOME pose, starting at HOME."""
    return {"t": DT * np.arange(n), "p": np.tile(HOME_P, (n, 1)), "quat": np.tile(HOME_QUAT, (n, 1)), "q0": HOME}


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """A folder with a valid trajectory, the recommended gains, a sweep and a tune config, a model."""
    d = tmp_path_factory.mktemp("cli")
    np.savez(d / "hold.npz", **_hold())
    gains_to_json(recommended_gains(), d / "gains.json")
    (d / "two_links.xml").write_text(_TWO_LINKS)
    (d / "blocker").write_text("a file where a directory is expected")
    (d / "sweep.toml").write_text(
        '[study]\nduration = 0.1\n[design]\nkind = "sobol"\nn = 2\n[vary.f_cut]\nrange = [20.0, 200.0]\n'
        '[trajectories]\nbuiltin = ["wrist"]\n')
    (d / "tune.toml").write_text(
        '[study]\nduration = 0.1\n[tune]\nepochs = 1\n[train]\nbuiltin = ["wrist"]\n[holdout]\nbuiltin = ["elbow"]\n')
    return d


def _gains(files: Path, name: str, **fields) -> Path:
    """The recommended gains with some fields replaced, as a file."""
    obj = json.loads((files / "gains.json").read_text())
    obj.update(fields)
    path = files / f"gains_{name}.json"
    path.write_text(json.dumps(obj))  # NaN and Infinity as Python's json writes them
    return path


def _trajectory(files: Path, name: str, edit) -> Path:
    path = files / f"traj_{name}.npz"
    np.savez(path, **edit(_hold()))
    return path


def _run(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "FDC_JAX_CACHE_DIR": CACHE}
    return subprocess.run([sys.executable, "-m", "fdc_jax.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def _one_line(rc: int, stderr: str, *words: str) -> str:
    """Assert exit code 2 and a single stderr line, without traceback, containing every word."""
    assert "Traceback" not in stderr, stderr
    assert rc == 2, (rc, stderr)
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _usage_error(proc: subprocess.CompletedProcess, *words: str) -> str:
    return _one_line(proc.returncode, proc.stderr, *words)


# ------------------------------------------------------------------------------------------------
# Each kind of bad input: its first case as a subprocess, the others in process
# ------------------------------------------------------------------------------------------------

def _cli(files: Path, main, monkeypatch, subprocess_: bool, *args) -> tuple[int, str]:
    """`fdc-jax ARGS` run in `files`: as a subprocess, or `cli.main` in this process -> (exit code, stderr)."""
    if subprocess_:
        proc = _run(files, *args)
        return proc.returncode, proc.stderr
    monkeypatch.chdir(files)
    return main(*args)


def _first_in_a_subprocess(cases) -> list:
    """pytest params (case, subprocess_): the first case of a kind runs as a subprocess, the others in process."""
    return [pytest.param(c, i == 0, id=f"{c}-{'subprocess' if i == 0 else 'in_process'}") for i, c in enumerate(cases)]


GAINS_FILES = {  # name: (fields replaced, words the message must contain)
    "nan": ({"f_cut": math.nan}, ("gain 'f_cut'", "finite")),
    "wrong_shape": ({"K": [1e6] * 5}, ("gain 'K'", "shape")),
    "d_below_dt_k": ({"D": [1.0] * 6}, ("gain 'D'", "dt*K")),
}


@pytest.mark.parametrize("case, subprocess_", _first_in_a_subprocess(GAINS_FILES))
def test_bad_gains_file(files, main, monkeypatch, case, subprocess_):
    fields, words = GAINS_FILES[case]
    path = _gains(files, case, **fields)
    _one_line(*_cli(files, main, monkeypatch, subprocess_, "simulate", "--trajectory", "hold.npz", "--gains", path),
              "fdc-jax simulate: error:", *words)


TRAJECTORY_FILES = {  # name: (edit of a valid file, words the message must contain)
    "missing_key": (lambda f: {k: v for k, v in f.items() if k != "p"}, ("missing key 'p'",)),
    "time_not_increasing": (lambda f: {**f, "t": f["t"][::-1]}, ("not strictly increasing",)),
    "time_step_1ms": (lambda f: {**f, "t": 2 * f["t"]}, ("time step 0.001", "dt = 0.0005")),
}


@pytest.mark.parametrize("case, subprocess_", _first_in_a_subprocess(TRAJECTORY_FILES))
def test_bad_trajectory_file(files, main, monkeypatch, case, subprocess_):
    edit, words = TRAJECTORY_FILES[case]
    path = _trajectory(files, case, edit)
    _one_line(*_cli(files, main, monkeypatch, subprocess_, "simulate", "--trajectory", path.name),
              f"load_npz {path.name}", *words)


def test_missing_trajectory_file(files, main, monkeypatch):
    _one_line(*_cli(files, main, monkeypatch, False, "simulate", "--trajectory", "absent.npz"), "absent.npz",
              "file not found")


@pytest.mark.parametrize("option, value, words, subprocess_", [
    ("--mode", "PD", ("unknown mode 'PD'", "JD+CFS"), True),
    ("--controller", "pid", ("--controller", "'pid'"), False),
])
def test_unknown_choice(files, main, monkeypatch, option, value, words, subprocess_):
    _one_line(*_cli(files, main, monkeypatch, subprocess_, "simulate", "--trajectory", "hold.npz", option, value),
              *words)


@pytest.mark.parametrize("model, text, words, subprocess_", [
    ("malformed.xml", _TWO_LINKS.replace("</worldbody>", ""), ("malformed.xml", "could not be loaded"), True),
    ("absent.xml", None, ("model file not found", "absent.xml"), False),
])
def test_bad_model_file(files, main, monkeypatch, model, text, words, subprocess_):
    if text is not None:
        (files / model).write_text(text)
    _one_line(*_cli(files, main, monkeypatch, subprocess_, "simulate", "--trajectory", "hold.npz", "--model", model),
              *words)


def test_unwritable_simulate_output(files, main, monkeypatch):
    _one_line(*_cli(files, main, monkeypatch, False, "simulate", "--trajectory", "hold.npz", "--out",
                    "blocker/metrics.json"), "--out", "blocker")


def test_unwritable_sweep_output(files, main, monkeypatch):
    """Checked before the trajectories are built or anything is compiled."""
    _one_line(*_cli(files, main, monkeypatch, False, "sweep", "sweep.toml", "--out", "blocker/out", "--no-progress"),
              "fdc-jax sweep: error:", "blocker", "not writable")


SWEEP_CONFIGS = {  # name: (TOML text replacing part of sweep.toml, key named in the message)
    "unknown_key": (("[study]\n", "[study]\nspeed = 2\n"), "study.speed"),
    "wrong_type": (("duration = 0.1", 'duration = "short"'), "study.duration"),
    "empty_range": (("range = [20.0, 200.0]", "range = []"), "vary.f_cut.range"),
}


@pytest.mark.parametrize("case, subprocess_", _first_in_a_subprocess(SWEEP_CONFIGS))
def test_bad_sweep_config(files, main, monkeypatch, case, subprocess_):
    (old, new), key = SWEEP_CONFIGS[case]
    text = (files / "sweep.toml").read_text()
    assert old in text
    (files / f"{case}.toml").write_text(text.replace(old, new))
    _one_line(*_cli(files, main, monkeypatch, subprocess_, "sweep", f"{case}.toml", "--out", f"out_{case}"),
              f"{case}.toml", f"key '{key}'")
    assert not (files / f"out_{case}").exists()  # nothing written for a config that does not parse


def test_bad_tune_config(files):
    (files / "bad_tune.toml").write_text((files / "tune.toml").read_text().replace("epochs = 1", "epochs = 0"))
    _usage_error(_run(files, "tune", "bad_tune.toml"), "fdc-jax tune: error:", "key 'tune.epochs'")


def test_target_outside_the_workspace_runs_to_the_end(files):
    """A file whose target jumps 2 m out of reach in one sample: exit 0, every step in the trace,
    finite metrics, and the divergence flagged at the jump. (The velocity np.gradient gives there is
    2 m / 2 dt = 2 km/s: eq. (18) bounds the spring force, not the damping's feed-forward.)"""
    f = _hold()
    f["p"] = f["p"].copy()
    f["p"][10:, 0] += 2.0
    np.savez(files / "far.npz", **f)
    proc = _run(files, "simulate", "--trajectory", "far.npz", "--out", "far.json", "--trace", "far_trace.npz")
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    result = json.loads((files / "far.json").read_text())
    assert result["steps"] == T and result["diverged"] is True
    assert 8 * DT <= result["diverged_at_s"] <= 11 * DT  # at the jump (sample 10), not before or later
    for key, value in result.items():
        if key in ("controller", "trajectory", "diverged", "model", "site", "limits", "gains") or (
                key == "diverged_at_s" and not result["diverged"]):
            continue
        assert np.all(np.isfinite(value)), (key, value)
    with np.load(files / "far_trace.npz") as trace:
        assert trace["q"].shape == (T, 6) and np.all(np.isfinite(trace["q"]))


# ------------------------------------------------------------------------------------------------
# In process: the other kinds
# ------------------------------------------------------------------------------------------------

IN_PROCESS_GAINS = {
    "negative": ({"b0": -1.0}, ("gain 'b0'", ">= 0")),
    "infinite": ({"K": [math.inf] * 6}, ("gain 'K'", "finite")),
    "f_cut_zero": ({"f_cut": 0.0}, ("gain 'f_cut'", "> 0")),
    "f_cut_negative": ({"f_cut": -300.0}, ("gain 'f_cut'", "> 0")),
    "null": ({"a": None}, ("gain 'a'",)),
    "unknown_field": ({"Kd": 1.0}, ("unknown fields", "Kd")),
    "not_an_object": (None, ("must be an object",)),
}


@pytest.mark.parametrize("case", list(IN_PROCESS_GAINS))
def test_bad_gains_in_process(files, main, case):
    fields, words = IN_PROCESS_GAINS[case]
    if fields is None:
        path = files / "gains_list.json"
        path.write_text("[1, 2, 3]")
    else:
        path = _gains(files, case, **fields)
    _one_line(*main("simulate", "--trajectory", files / "hold.npz", "--gains", path), *words)


def test_gains_text_that_is_not_json(files, main):
    _one_line(*main("simulate", "--trajectory", files / "hold.npz", "--gains", '{"K": [1,'), "gains JSON is not valid")
    _one_line(*main("simulate", "--trajectory", files / "hold.npz", "--gains", files / "absent.json"),
              "gains file not found")


def test_gains_with_a_baseline_controller(files, main):
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--controller", "dls", "--gains",
                   files / "gains.json")
    _one_line(rc, err, "--gains applies to --controller fdc only")


def test_gain_given_as_an_object(files, main):
    path = _gains(files, "object", K={"x": 1e6})
    _one_line(*main("simulate", "--trajectory", files / "hold.npz", "--gains", path), "gain 'K'")


@pytest.mark.parametrize("value", ["1e6 N/m", [[1e6, 1e6], [1e6]]])
def test_gain_given_as_text_names_the_gain(files, main, value):
    path = _gains(files, "text", K=value)
    _one_line(*main("simulate", "--trajectory", files / "hold.npz", "--gains", path), "gain 'K'")


def test_unknown_saturation(files, main):
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--saturation", "hard")
    _one_line(rc, err, "unknown saturation 'hard'", "continuous")


IN_PROCESS_TRAJECTORIES = {
    "wrong_shape": (lambda f: {**f, "quat": f["quat"][:, :3]}, "key 'quat' has shape"),
    "nan": (lambda f: {**f, "p": np.where(np.arange(T)[:, None] == 7, np.nan, f["p"])}, "key 'p' contains NaN"),
    "non_unit_quaternion": (lambda f: {**f, "quat": 1.01 * f["quat"]}, "quaternion at sample 0 has norm"),
    "not_an_archive": (None, "unreadable file"),
}


@pytest.mark.parametrize("case", list(IN_PROCESS_TRAJECTORIES))
def test_bad_trajectory_in_process(files, main, case):
    edit, words = IN_PROCESS_TRAJECTORIES[case]
    if edit is None:
        path = files / "text.npz"
        path.write_text("t,p,quat\n0,0,0\n")
    else:
        path = _trajectory(files, case, edit)
    _one_line(*main("simulate", "--trajectory", path), "load_npz", words)


def test_model_without_the_site(files, main):
    (files / "no_tcp.xml").write_text(_TWO_LINKS.replace('name="tcp"', 'name="flange"'))
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--model", files / "no_tcp.xml")
    _one_line(rc, err, "no_tcp.xml", "no end-effector site or body named 'tcp'")


@pytest.mark.parametrize("command", ["simulate", "terms"])
def test_model_that_is_not_six_dof(files, main, command):
    args = ["--trajectory", files / "hold.npz"] if command == "simulate" else []
    rc, err = main(command, *args, "--model", files / "two_links.xml")
    line = _one_line(rc, err, "two_links.xml")
    assert "6" in line.split("two_links.xml")[-1]


def test_output_directory_that_does_not_exist(files, main):
    for flag in ("--out", "--trace", "--plot"):
        rc, err = main("simulate", "--trajectory", files / "hold.npz", flag, files / "absent" / "x")
        _one_line(rc, err, flag, "does not exist")


def test_config_of_the_wrong_kind(files, main, tmp_path):
    _one_line(*main("sweep", files / "tune.toml", "--out", tmp_path / "a"), "expected a sweep study config")
    _one_line(*main("tune", files / "sweep.toml", "--out", tmp_path / "b"), "expected a tune study config")
    (tmp_path / "bad.toml").write_text("[study\nmode = 1")
    _one_line(*main("sweep", tmp_path / "bad.toml"), "bad.toml", "not valid TOML")
    _one_line(*main("tune", tmp_path / "absent.toml"), "study config not found")


def test_bad_cpu_devices(files, main, monkeypatch):
    _one_line(*main("sweep", files / "sweep.toml", "--cpu-devices", "0"), "fdc-jax sweep: error:", "got '0'")
    _one_line(*main("sweep", files / "sweep.toml", "--cpu-devices", "99"), "cannot use 99 CPU devices")
    monkeypatch.setenv("FDC_JAX_CPU_DEVICES", "many")
    _one_line(*main("terms"), "fdc-jax terms: error:", "positive integer or 'auto', got 'many'")


def test_unwritable_tune_output(files, main):
    _one_line(*main("tune", files / "tune.toml", "--out", files / "blocker" / "out", "--no-progress"),
              "fdc-jax tune: error:", "not writable")


def test_simulate_writes_strict_json(files, main):
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--out", files / "hold.json")
    assert rc == 0, err
    result = json.loads((files / "hold.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert result["diverged"] is False


# ------------------------------------------------------------------------------------------------
# Any arm (issue 13): the arm options, bad arms and limits files, a q0 off the path
# ------------------------------------------------------------------------------------------------

MODELS = REPO / "models"
_SLIDER = _TWO_LINKS.replace('name="j1" type="hinge"', 'name="j1" type="slide"')


def _limits_file(files: Path, name: str, obj) -> Path:
    path = files / f"limits_{name}.json"
    path.write_text(json.dumps(obj))
    return path


BAD_LIMITS = {  # name: (file content, words of the message)
    "wrong_length": ({"qd_max_deg": [180.0] * 7, "qdd_max_deg": 1000.0}, ("qd_max_deg", "7 values", "6 joints")),
    "non_positive": ({"qd_max_deg": 180.0, "qdd_max_deg": [1000.0] * 5 + [0.0]}, ("qdd_max", "> 0")),
    "missing_key": ({"qd_max_deg": 180.0}, ("missing keys ['qdd_max_deg']",)),
    "not_numbers": ({"qd_max_deg": "fast", "qdd_max_deg": 1000.0}, ("qd_max_deg", "number")),
}


@pytest.mark.parametrize("case", list(BAD_LIMITS))
def test_bad_limits_file(files, main, case):
    obj, words = BAD_LIMITS[case]
    path = _limits_file(files, case, obj)
    out = files / f"never_{case}.json"
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--model", MODELS / "ur5e.xml",
                   "--limits", path, "--out", out)
    _one_line(rc, err, f"limits_{case}.json", *words)
    assert not out.exists()


def test_model_that_is_not_a_hinge_chain(files, main):
    (files / "slider.xml").write_text(_SLIDER)
    rc, err = main("gains", "--model", files / "slider.xml")
    _one_line(rc, err, "slider.xml", "not hinges")


def test_arm_without_limits_of_its_own_needs_them(files, main):
    (files / "panda_copy.xml").write_text((MODELS / "panda.xml").read_text())
    rc, err = main("gains", "--model", files / "panda_copy.xml")
    _one_line(rc, err, "panda_copy.xml", "7 joints", "--limits")


def test_gains_follow_the_arm(files, main):
    for name, nv in (("ur5e", 6), ("panda", 7)):
        out = files / f"gains_{name}_arm.json"
        rc, _ = main("gains", "--no-check", "--no-refine", "--model", MODELS / f"{name}.xml", "--out", out)
        obj = json.loads(out.read_text())
        assert rc == 0 and len(obj["Ka"]) == len(obj["Kp"]) == len(obj["Ki"]) == nv and len(obj["K"]) == 6


def _panda_hold(files: Path) -> Path:
    """A trajectory file holding the Panda's home pose (its keyframe), from MuJoCo C."""
    import mujoco
    m = mujoco.MjModel.from_xml_path(str(MODELS / "panda.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, d.site_xmat[0])
    path = files / "panda_hold.npz"
    np.savez(path, t=DT * np.arange(T), p=np.tile(d.site_xpos[0], (T, 1)), quat=np.tile(quat, (T, 1)),
             q0=d.qpos.copy())
    return path


def test_trajectory_and_gains_must_fit_the_arm(files, main):
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--model", MODELS / "panda.xml")
    _one_line(rc, err, "hold.npz", "key 'q0' has shape (6,), expected (7,)")
    rc, err = main("simulate", "--trajectory", _panda_hold(files), "--model", MODELS / "panda.xml",
                   "--gains", files / "gains.json")
    _one_line(rc, err, "gain 'Ka'", "(7,)")


def test_q0_off_the_first_pose_is_a_case(files, main):
    path = _trajectory(files, "q0_off", lambda f: {**f, "q0": HOME + np.deg2rad([0, 2, 0, 0, 0, 0])})
    out = files / "q0_off.json"
    rc, err = main("simulate", "--trajectory", path, "--out", out)
    assert rc == 0 and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and "warning" in lines[0] and "off the first pose" in lines[0], err
    obj = json.loads(out.read_text())
    assert obj["initial_offset_m"] > 1e-3 and obj["initial_offset_rad"] > 1e-3
    assert not obj["diverged"]


def test_animation_is_written_headless(files, main):
    out = files / "hold.gif"
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--animate", out, "--out", files / "anim.json")
    assert rc == 0, err
    from PIL import Image
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames > 10
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert first.shape == last.shape and (first != last).any(axis=-1).mean() > 1e-3  # the cursors moved
    rc, err = main("simulate", "--trajectory", files / "hold.npz", "--animate", files / "hold.avi")
    _one_line(rc, err, "--animate", ".gif or .mp4")
    assert not (files / "hold.avi").exists()


def test_terms_of_another_arm(monkeypatch, capsys):
    monkeypatch.setattr(cli, "_setup_jax", lambda dtype: None)
    rc = cli.main(["terms", "--model", str(MODELS / "panda.xml")])
    text = capsys.readouterr().out
    assert rc == 0
    assert "7 hinge joints" in text and "w = sqrt(det J J^T)" in text and "panda_limits.json" in text


# ------------------------------------------------------------------------------------------------
# reproduce, gains and --dtype on bad input (in process; each fails before any compilation)
# ------------------------------------------------------------------------------------------------

def test_reproduce_into_a_file(files, main):
    target = files / "not_a_dir"
    target.write_text("x")
    _one_line(*main("reproduce", "--quick", "--out", target, "--no-progress"), "fdc-jax reproduce: error", str(target))


def test_reproduce_unknown_option(main):
    _one_line(*main("reproduce", "--fast"), "unrecognized arguments", "--fast")


def test_gains_into_a_missing_folder(files, main):
    _one_line(*main("gains", "--out", files / "no" / "such" / "gains.json"), "fdc-jax gains: error", "gains.json")


@pytest.mark.parametrize("value", ["float16", "double", ""])
def test_unknown_dtype(main, value):
    _one_line(*main("--dtype", value, "gains"), "--dtype", "invalid choice")


def test_a_urdf_without_limits_is_told_the_velocities_it_states(shared_dir, capsys):
    """No --limits for a 6-joint URDF: judged by eq. (24), with one warning line quoting the URDF's own
    joint velocity limits in the limits file's form (a URDF states no accelerations)."""
    import argparse
    from fdc_jax.cli.arm import load_arm
    urdf = shared_dir / "reference" / "indy7" / "indy7_nomesh.urdf"
    arm = load_arm(argparse.Namespace(model=str(urdf), site="tcp", limits=None))
    err = capsys.readouterr().err
    assert arm.limits_source == "eq. (24)" and err.count("\n") == 1
    assert "judging it by the Indy7's eq. (24)" in err and '{"qd_max_deg": [150.0, 150.0, 150.0, 180.0' in err
