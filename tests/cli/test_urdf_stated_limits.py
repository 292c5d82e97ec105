"""A URDF written for Drake states joint accelerations too (``<limit drake:acceleration>``, as in
Drake's iiwa14 files): an arm of 7 joints given without --limits is refused with one line quoting
both, in the limits file's form, instead of saying the file states no accelerations."""

from __future__ import annotations

import numpy as np

from fdc_jax.model.arm_limits import urdf_acceleration_limits, urdf_velocity_limits

_ACC = (8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72)  # [rad/s^2] Drake's iiwa14 file
_VEL = (1.48, 1.48, 1.75, 1.31, 2.27, 2.36, 2.36)  # [rad/s]


def _urdf(folder, drake: bool = True):
    links = "".join(f'<link name="l{i}"><inertial><origin xyz="0 0 0.05"/><mass value="{3 - 0.3 * i}"/>'
                    f'<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>'
                    for i in range(8))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 {0.05 * (i % 2)} 0.2"/><axis xyz="{"0 1 0" if i % 2 else "0 0 1"}"/>'
        f'<limit {f"drake:acceleration={chr(34)}{_ACC[i]}{chr(34)} " if drake else ""}effort="100" '
        f'lower="-2.9" upper="2.9" velocity="{_VEL[i]}"/></joint>' for i in range(7))
    path = folder / f"arm7_{int(drake)}.urdf"
    path.write_text(f'<robot xmlns:drake="http://drake.mit.edu" name="arm7">{links}{joints}'
                    f'<link name="tcp"/><joint name="tool" type="fixed"><parent link="l7"/><child link="tcp"/>'
                    f'<origin xyz="0 0 0.1"/></joint></robot>')
    return path


def test_drake_accelerations_are_read(tmp_path):
    names = [f"j{i}" for i in range(7)]
    np.testing.assert_array_equal(urdf_acceleration_limits(_urdf(tmp_path), names), _ACC)
    np.testing.assert_array_equal(urdf_velocity_limits(_urdf(tmp_path), names), _VEL)
    assert urdf_acceleration_limits(_urdf(tmp_path, drake=False), names) is None


def test_gains_without_limits_quotes_the_stated_accelerations(tmp_path, main):
    rc, err = main("gains", "--model", _urdf(tmp_path), "--no-refine", "--no-check")
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "drake:acceleration" in err and str(np.round(np.rad2deg(_ACC), 1).tolist()) in err, err
    rc, err = main("gains", "--model", _urdf(tmp_path, drake=False), "--no-refine", "--no-check")
    assert rc == 2 and "no accelerations" in err, err
