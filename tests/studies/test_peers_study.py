"""The peers comparison on an arm it has no written-out postures for: crossings of every singular
kind found in the model, at each speed fraction, timed from the arm's own limits."""

from __future__ import annotations

import numpy as np

from fdc_jax.control.limits import load_limits
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.studies.peers_study import DT, DURATION, SPEEDS, own_arm_crossings


def test_own_arm_crossings_cover_every_kind_at_every_speed():
    robot = load_robot(MODELS_DIR / "iiwa14.xml")
    limits = load_limits(MODELS_DIR / "iiwa14_limits.json", nv=robot.nv)
    paths = own_arm_crossings(robot, limits, 1, seed=3)
    kinds = sorted({k for k, _, _ in paths})
    assert kinds and len(paths) == len(SPEEDS) * len(kinds)
    assert {f for _, f, _ in paths} == set(SPEEDS)
    assert {tr.t.shape[0] for _, _, tr in paths} == {round(DURATION / DT) + 1}
    for kind in kinds:  # the same crossing, faster at a higher fraction of the limits
        peak = [float(np.max(np.linalg.norm(np.asarray(tr.v), axis=-1))) for k, f, tr in sorted(paths, key=lambda p: p[1])
                if k == kind]
        assert peak == sorted(peak) and peak[-1] > 2 * peak[0], (kind, peak)
