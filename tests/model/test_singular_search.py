"""The search for singular postures: the gradient of sigma_min against finite differences of NumPy's
SVD of MuJoCo C's Jacobian; the Gauss-Newton descent lands on sigma_min = 0 and holds held joints."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.model import ik
from fdc_jax.model import singular_search as ss
from fdc_jax.model.robot import MODELS_DIR, load_robot
from test_singularities import _svd_min

FD_STEP = 1e-6  # [rad] central differences of sigma_min
FD_TOL = 1e-6  # relative to |g|


@pytest.fixture(scope="module")
def panda():
    return load_robot(MODELS_DIR / "panda.xml")


def test_gradient_against_finite_differences(panda):
    rng = np.random.default_rng(3)
    lo, hi = ss.joint_ranges(panda)
    with jax.enable_x64(True):
        r64 = ik.as_float64(panda)
        for q in rng.uniform(lo, hi, (3, 7)):
            s, g = (np.asarray(x) for x in jax.jit(ss.sigma_min_and_gradient)(r64, jnp.asarray(q)))
            fd = np.array([(_svd_min(panda, q + FD_STEP * e) - _svd_min(panda, q - FD_STEP * e)) / (2 * FD_STEP)
                           for e in np.eye(7)])
            assert abs(s - _svd_min(panda, q)) < 1e-12
            assert np.max(np.abs(g - fd)) < FD_TOL * np.linalg.norm(g) + 1e-9, (g, fd)


def test_descent_lands_and_holds(panda):
    q0, free = ss.seed_postures(panda, 32, seed=5)
    q = ss.descend(panda, q0, free)
    held = free == 0
    assert np.array_equal(q[held], q0[held])  # held joints never move
    s = ss.sigma_min(panda, q)
    assert np.all(s <= ss.sigma_min(panda, q0) + 1e-12)  # never further from the singular set
    assert np.mean(s < ss.SINGULAR_TOL) > 0.25  # many land on it (some held subsets cannot reach it)
    assert np.all(np.abs(s - np.array([_svd_min(panda, x) for x in q])) < 1e-12)
    lo, hi = ss.joint_ranges(panda)
    assert np.all(q >= lo) and np.all(q <= hi)
