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
from fdc_jax.model.real_plant import real_plant_for
from fdc_jax.model.robot import load_robot
from fdc_jax.sim.rollout import simulate
from fdc_jax.sim.trajectories import random_singular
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
