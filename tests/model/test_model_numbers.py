"""A model whose numbers would make FDC's dynamics NaN or indefinite is refused at load with one
line (fdc_jax.model.model_numbers): MuJoCo compiles each of these files, only warning on the
terminal and in a MUJOCO_LOG.TXT in the working directory, or not at all."""

from __future__ import annotations

import mujoco
import pytest

from fdc_jax import cli
from fdc_jax.model.model_numbers import mujoco_warnings
from fdc_jax.model.robot import load_robot

_AXES = ("0 0 1", "0 1 0", "0 1 0", "0 0 1", "0 1 0", "0 0 1")


def _arm(folder, name: str, joint: str = "", body: str = 'pos="0 0 0.2"', mass: str = "1.5"):
    """A 6-joint chain; `joint` and `body` attributes go to the third joint and its body."""
    inner = '<site name="tcp" pos="0 0 0.1"/>'
    for i in reversed(range(6)):
        extra, pos, m = (joint, body, mass) if i == 2 else ("", 'pos="0 0 0.2"', "1.5")
        inner = (f'<body name="l{i}" {pos}><joint name="j{i}" axis="{_AXES[i]}" {extra}/>'
                 f'<inertial pos="0 0 0.05" mass="{m}" diaginertia="0.01 0.01 0.005"/>{inner}</body>')
    path = folder / name
    path.write_text(f'<mujoco><default><joint damping="0.5" armature="0.1"/></default>'
                    f"<worldbody>{inner}</worldbody></mujoco>")
    return path


BAD = [
    ("damping_nan", dict(joint='damping="nan"'), "joint 'j2' has damping nan"),
    ("armature_negative", dict(joint='armature="-0.2"'), "joint 'j2' has armature -0.2"),
    ("friction_negative", dict(joint='frictionloss="-1"'), "joint 'j2' has frictionloss -1.0"),
    ("pos_nan", dict(body='pos="0 nan 0.2"'), "body 'l2' has pos"),
    ("mass_inf", dict(mass="inf"), "body 'l2' has mass inf"),
    ("range_reversed", dict(joint='range="1.5 -1.5"'), "joint 'j2' has range [1.5, -1.5], lower above upper"),
]


@pytest.mark.parametrize("name, attrs, words", BAD, ids=[b[0] for b in BAD])
def test_bad_numbers_are_refused_in_one_line(tmp_path, monkeypatch, capfd, name, attrs, words):
    path = _arm(tmp_path, f"{name}.xml", **attrs)
    monkeypatch.chdir(tmp_path)
    with mujoco_warnings():  # (quiet here: the check below is that load_robot keeps it quiet)
        mujoco.MjModel.from_xml_path(str(path))  # MuJoCo takes it
    capfd.readouterr()
    with pytest.raises(ValueError) as exc:
        load_robot(path)
    msg = str(exc.value)
    assert words in msg and ("must be" in msg or "lower upper" in msg) and "\n" not in msg, msg
    out, err = capfd.readouterr()
    assert "NaN" not in out + err, out + err  # MuJoCo's warning is kept off the terminal
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_a_sound_model_loads_without_a_note(tmp_path):
    assert load_robot(_arm(tmp_path, "good.xml")).notes == ()


def test_cli_bad_numbers_exit_2_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "_setup_jax", lambda dtype: None)
    monkeypatch.chdir(tmp_path)
    rc = cli.main(["terms", "--model", str(_arm(tmp_path, "cli_nan.xml", joint='damping="nan"'))])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "damping nan" in err, err


def test_a_urdf_link_without_inertial_says_so(tmp_path):
    """ROS-Industrial's xacro-expanded URDFs (the ABB IRB 2400) state no <inertial>: MuJoCo names
    the body; the line says what is missing."""
    path = tmp_path / "no_inertial.urdf"
    joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                     f'<origin xyz="0 0 0.2"/><axis xyz="0 {i % 2} {1 - i % 2}"/>'
                     f'<limit effort="0" lower="-3" upper="3" velocity="2"/></joint>' for i in range(6))
    path.write_text(f'<robot name="r">{"".join(f"<link name={chr(34)}l{i}{chr(34)}/>" for i in range(7))}'
                    f'{joints}</robot>')
    with pytest.raises(ValueError) as exc:
        load_robot(path, site="l6")
    assert "'l1'" in str(exc.value) and "without <inertial>" in str(exc.value), str(exc.value)
