"""`unroll` of the rollout's scan changes the loop's shape, never its results."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.sim import trajectories
from fdc_jax.sim.rollout import rollout, simulate

_TOLERANCE = 1e-12  # relative, float64: reordered fusions may round differently, nothing more


@pytest.fixture(scope="module")
def short_path(nominal):
    path = trajectories.wrist_fig5(nominal)
    return jax.tree_util.tree_map(lambda x: x[:203] if x.ndim and x.shape[0] == path.t.shape[0] else x, path)


@jax.jit
def _batch(nominal, gains, traj, limits):
    return {u: jax.vmap(lambda g: simulate(nominal, g, traj, mode("JD+CFS", governor="clip"), limits,
                                           decimation=8, unroll=u)[0])(gains) for u in (1, 4, 8)}


def test_unrolled_rollouts_match(nominal, short_path):
    gains = jax.vmap(lambda f: paper().replace(f_cut=f))(jnp.asarray([30.0, 300.0, 3000.0]))
    out = _batch(nominal, gains, short_path, paper_limits())
    for u in (4, 8):
        for name, ref in out[1]._asdict().items():
            got, ref = np.asarray(getattr(out[u], name), float), np.asarray(ref, float)
            np.testing.assert_allclose(got, ref, rtol=_TOLERANCE, atol=1e-300, err_msg=f"unroll={u}: {name}")
    assert not np.any(np.asarray(out[1].diverged))


def test_bad_unroll_is_refused(nominal, short_path):
    with pytest.raises(ValueError, match="unroll must be a positive integer"):
        rollout(lambda s, t: (s, None), None, short_path, paper_limits(), 5e-4, unroll=0)
