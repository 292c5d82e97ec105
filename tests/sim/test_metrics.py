"""Metrics accumulated in the scan: gradients stay finite where an error is exactly zero."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.controller import StepLog
from fdc_jax.control.limits import paper_limits
from fdc_jax.sim.metrics import accumulate, finalize, init_acc


def _log(scale, dtype):
    z = jnp.zeros(6, dtype)
    e = scale * jnp.asarray([0.0, 0.0, 0.0], dtype)  # on the path: a zero error
    return StepLog(q=z, qd=z + scale * 0.1, qdd=z + scale, q_n=z, qd_n=z, qdd_n=z, e_pos=e, e_rot=e,
                   det_J=jnp.ones((), dtype), tau=z, b=jnp.zeros((), dtype), sat=jnp.ones((), dtype),
                   gov=jnp.zeros((), dtype))


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_gradient_of_a_zero_error_is_finite(dtype):
    limits = jax.tree_util.tree_map(lambda x: x.astype(dtype), paper_limits())

    def loss(scale):
        acc = accumulate(init_acc(6, dtype), _log(scale, dtype), limits, jnp.array(True), jnp.array(0))
        m = finalize(acc, 5e-4)
        return m.pos_err_rms_mm + m.rot_err_max_deg + m.qdd_ratio_max

    g = jax.grad(loss)(jnp.asarray(1.0, dtype))
    assert np.isfinite(float(g))
    # Only the acceleration ratio depends on the scale here: d/ds (s / qdd_max) = 1 / qdd_max.
    np.testing.assert_allclose(float(g), 1.0 / float(limits.qdd_max[0]), rtol=1e-5)
