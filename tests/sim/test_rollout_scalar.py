"""`rollout(..., scalar=True)`: the metrics and logs of the array step, compiled, on stacked paths read by index
(as sweeps read them), float64. Every variant of the step itself: tests/common/test_scalarize.py."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.model.robot import load_robot
from fdc_jax.sim.rollout import simulate
from fdc_jax.sim.trajectories import random_singular

TOL = 1e-10  # of each field's largest magnitude (or 1): only the order of sums differs


def _rows(scalar, robot, gains, limits, trajs):
    one = lambda f_cut, path: simulate(robot, gains.replace(f_cut=f_cut), trajs, mode("JD+CFS", backend="chain"),  # noqa: E731
                                       limits, decimation=50, path=path, scalar=scalar)
    return jax.vmap(one)(jnp.array([30.0, 3000.0]), jnp.array([1, 0]))


@pytest.mark.slow  # the scalar program takes about a minute to compile on two cores
def test_scalar_rollout_matches_the_array_rollout():
    with jax.enable_x64(True):  # the models closed over, as constants: folded while tracing
        problem = (load_robot(dtype=jnp.float64), paper(), paper_limits(),
                   jax.tree_util.tree_map(jnp.asarray, random_singular(5, 2, duration=0.1)))  # 201 samples, 5 chunks
        ref, got = jax.jit(lambda: _rows(False, *problem))(), jax.jit(lambda: _rows(True, *problem))()
        assert not np.any(ref[0].diverged)
        _same(got, ref)


def _same(got, ref):
    for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(ref), strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        finite = np.isfinite(b)
        np.testing.assert_array_equal(a[~finite], b[~finite])  # the same infinities (unbounded joints)
        scale = max(1.0, float(np.abs(b[finite]).max(initial=0.0)))
        np.testing.assert_allclose(a[finite], b[finite], rtol=0, atol=TOL * scale)
