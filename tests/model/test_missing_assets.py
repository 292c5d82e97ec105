"""Missing mesh files in a published MJCF (fdc_jax.model.published.drop_missing_assets): primitive
geoms fitted to a missing mesh go with it, and a body welded to the world is not named as having
lost its inertia (it adds nothing to the arm's dynamics).

Agilex's Piper in MuJoCo Menagerie sizes its collision capsules from the link meshes
(``<geom class="collision" mesh="link1"/>`` with a capsule default); without the ``assets/``
folder MuJoCo refuses the file, and the loader must drop those geoms as it drops mesh geoms.
"""

from __future__ import annotations

import mujoco
import pytest

from fdc_jax.model.published import notes_line
from fdc_jax.model.robot import load_robot

from published_mjcf import arm_xml

_FITTED = '<geom type="capsule" mesh="link3" group="3"/>'  # a capsule fitted to link3.stl
_PEDESTAL = '<body name="pedestal" pos="0 0 -0.1"><geom type="mesh" mesh="link0"/></body>'


def _write(folder, fitted: bool = True, pedestal: bool = True):
    xml = arm_xml(n=6, meshes=True)
    if fitted:
        xml = xml.replace('<joint name="joint3"', _FITTED + '<joint name="joint3"', 1)
    if pedestal:
        xml = xml.replace('<light name="top" pos="0 0 2"/>', _PEDESTAL, 1)
    path = folder / f"fitted_{int(fitted)}{int(pedestal)}.xml"
    path.write_text(xml)
    return path


def test_primitive_geom_fitted_to_a_missing_mesh_is_dropped(tmp_path):
    path = _write(tmp_path, pedestal=False)
    with pytest.raises(ValueError, match="link"):
        mujoco.MjModel.from_xml_path(str(path))
    robot = load_robot(path)
    line = notes_line(robot.notes)
    assert robot.nv == 6
    assert "6 assets with missing files and their 7 geoms" in line, line  # 6 mesh geoms + the capsule


def test_a_static_body_is_not_named_for_its_lost_inertia(tmp_path):
    line = notes_line(load_robot(_write(tmp_path, fitted=False)).notes)
    assert "['link1']" in line, line  # a moving body whose inertia came from a mesh geom is named
    assert "pedestal" not in line, line
