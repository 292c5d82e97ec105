"""The home posture (fdc_jax.model.home): the model's own where it is well conditioned and inside
the joint ranges, else the nearest well-conditioned posture (ours), with one phrase saying so.

Without this a URDF arm (which cannot carry a keyframe) whose zero posture is singular, or a
6-DOF arm at whose joints the Indy7's home is singular, got no derived gains at all.
"""

from __future__ import annotations

import numpy as np
import pytest

from fdc_jax.model.home import GOOD_FRACTION, HOME, _ranges, _sigma_min, home_choice
from fdc_jax.model.robot import MODELS_DIR, load_robot


def _stretched(folder, key: str = ""):
    """The iiwa14 of models/ without its keyframe (qpos0 = 0: upright, stretched, singular), or with `key`."""
    text = (MODELS_DIR / "iiwa14.xml").read_text()
    start, end = text.index("<keyframe>"), text.index("</keyframe>") + len("</keyframe>")
    path = folder / f"iiwa_{len(key)}.xml"
    path.write_text(text[:start] + key + text[end:])
    return load_robot(path)


def _typical(robot):
    m = robot.mj_model()
    lo, hi = _ranges(m, robot.nv)
    return float(np.median(_sigma_min(m, robot.site_id, np.random.default_rng(0).uniform(lo, hi, (512, robot.nv)))))


@pytest.mark.parametrize("name", ["indy7", "ur5e", "panda", "iiwa14"])
def test_the_models_homes_are_kept(name):
    robot = load_robot(MODELS_DIR / f"{name}.xml")
    q, how = home_choice(robot)
    m = robot.mj_model()
    expected = HOME if name == "indy7" else m.key_qpos[0]
    np.testing.assert_array_equal(q, expected)
    assert how == ""


def test_a_singular_qpos0_is_replaced_by_a_near_well_conditioned_posture(tmp_path):
    robot = _stretched(tmp_path)
    m = robot.mj_model()
    assert _sigma_min(m, robot.site_id, np.zeros((1, robot.nv)))[0] < 1e-12  # the old home: singular
    q, how = home_choice(robot)
    lo, hi = _ranges(m, robot.nv)
    assert np.all((q > lo) & (q < hi))
    assert _sigma_min(m, robot.site_id, q[None])[0] >= GOOD_FRACTION * _typical(robot)
    assert np.linalg.norm(q) < 1.5  # near the model's posture [rad], not anywhere in the ranges
    assert "qpos0" in how and "is singular" in how and "(ours)" in how, how
    np.testing.assert_array_equal(home_choice(robot)[0], q)  # deterministic (and cached)


def test_a_singular_keyframe_is_replaced_and_a_sound_one_kept(tmp_path):
    singular = _stretched(tmp_path, '<keyframe><key name="home" qpos="0 0 0 0 0 0 0"/></keyframe>')
    assert "keyframe 'home'" in home_choice(singular)[1]
    sound = _stretched(tmp_path, '<keyframe><key name="home" qpos="0.1 0.5 0 -1.2 0 0.8 0"/></keyframe>')
    q, how = home_choice(sound)
    np.testing.assert_allclose(q, [0.1, 0.5, 0, -1.2, 0, 0.8, 0])
    assert how == ""
