"""`path`: a rollout that reads its targets from a stack of trajectories step by step gives the
metrics and logs of the rollout over the trajectory taken out of the stack."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.sim.rollout import simulate
from fdc_jax.sim.trajectories import random_singular

_TOLERANCE = 1e-12  # relative, float64: the same arithmetic in another loop body may round differently


@functools.partial(jax.jit, static_argnames=("indexed",))
def _batch(robot, gains, trajs, limits, which, indexed):
    def one(f_cut, i):
        g = gains.replace(f_cut=f_cut)
        if indexed:
            return simulate(robot, g, trajs, mode("JD+CFS"), limits, decimation=7, path=i)
        tr = jax.tree_util.tree_map(lambda x: x[i], trajs)
        return simulate(robot, g, tr, mode("JD+CFS"), limits, decimation=7)
    return jax.vmap(one)(jnp.array([60.0, 300.0, 3000.0, 100.0]), which)


def test_indexed_rollout_equals_the_gathered_one(nominal):
    trajs = jax.tree_util.tree_map(jnp.asarray, random_singular(jax.random.key(5), 3, duration=0.1))  # 201 samples: 7 does not divide
    which = jnp.array([2, 0, 1, 2], jnp.int32)  # rows on different paths, one path twice
    got = _batch(nominal, paper(), trajs, paper_limits(), which, True)
    ref = _batch(nominal, paper(), trajs, paper_limits(), which, False)
    moved = np.asarray(got[0].pos_err_max_mm)
    assert len(set(np.round(moved, 6))) == 4  # four distinct rows: a path mix-up would show
    for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(ref)):
        np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=_TOLERANCE, atol=_TOLERANCE)
