"""`unroll` of the rollout's scan: the same metrics and logs as the rolled loop, any chunking."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.model.robot import load_robot
from fdc_jax.sim.rollout import rollout, simulate
from fdc_jax.sim.trajectories import random_singular


@functools.partial(jax.jit, static_argnames=("decimation", "unroll"))
def _metrics(robot, gains, trajs, limits, decimation, unroll):
    one = lambda f_cut, tr: simulate(robot, gains.replace(f_cut=f_cut), tr, mode("JD+CFS"), limits,
                                     decimation=decimation, unroll=unroll)
    return jax.vmap(one)(jnp.array([100.0, 1000.0]), trajs)


@pytest.mark.slow  # four programs of the vmapped rollout to compile: minutes on two cores
def test_unroll_changes_nothing():
    with jax.enable_x64(True):
        robot = load_robot()
        trajs = jax.tree_util.tree_map(jnp.asarray, random_singular(4, 2, duration=0.2))  # 401 samples
        gains, limits = paper(), paper_limits()
        ref_m, ref_log = _metrics(robot, gains, trajs, limits, 401, 1)
        for decimation, unroll in ((401, 4), (50, 8), (50, 64)):  # 401 = 100 x 4 + 1; 64 > a chunk
            m, log = _metrics(robot, gains, trajs, limits, decimation, unroll)
            for a, b in zip(jax.tree_util.tree_leaves(m), jax.tree_util.tree_leaves(ref_m)):
                np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=1e-12)
            if decimation == 401:
                for a, b in zip(jax.tree_util.tree_leaves(log), jax.tree_util.tree_leaves(ref_log)):
                    np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_bad_unroll(bad):
    with pytest.raises(ValueError, match="unroll"):
        rollout(lambda s, t: (s, None), None, random_singular(4, 1, duration=0.2), paper_limits(), 5e-4, unroll=bad)
