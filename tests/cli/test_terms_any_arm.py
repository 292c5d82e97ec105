"""`fdc-jax terms` looks at any arm, as docs/arms.md's step 1 says: an arm of 7 joints without a
limits file is shown (the limits are only printed there), where `gains`, `paths` and `simulate`,
which judge by the limits, still refuse it with one line."""

from __future__ import annotations

_AXES = ("0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1")


def _arm7(folder):
    inner = '<site name="tcp" pos="0 0 0.1"/>'
    for i in reversed(range(7)):
        inner = (f'<body name="l{i}" pos="0 0 {0.1 if i else 0.2}"><joint name="j{i}" axis="{_AXES[i]}" '
                 f'range="-2.5 2.5"/><geom type="capsule" size="0.03" fromto="0 0 0 0 0 0.1" mass="{2.0 - 0.25 * i}"/>'
                 f'{inner}</body>')
    path = folder / "arm7.xml"
    path.write_text(f"<mujoco><worldbody>{inner}</worldbody></mujoco>")
    return path


def test_terms_of_a_7_joint_arm_without_limits(tmp_path, main_out):
    rc, out, err = main_out("terms", "--model", _arm7(tmp_path))
    assert rc == 0, err
    assert "7 hinge joints" in out and "limits none given" in out, out
    assert "w = sqrt(det J J^T)" in out


def test_gains_of_a_7_joint_arm_without_limits_is_still_one_line(tmp_path, main_out):
    rc, out, err = main_out("gains", "--model", _arm7(tmp_path), "--no-check", "--no-refine")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--limits" in err, err


def test_a_site_before_the_last_joints_names_the_joints_it_leaves(tmp_path, main_out):
    """An end effector picked on the forearm leaves the wrist joints below it, locked as a tool's:
    the one line says which, not only that the arm has too few joints."""
    rc, out, err = main_out("terms", "--model", _arm7(tmp_path), "--site", "l3")
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "4 hinge joints move 'l3'" in err and "['j4', 'j5', 'j6']" in err, err
