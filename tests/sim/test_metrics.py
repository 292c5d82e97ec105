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


def test_peak_ratio_is_the_larger_ratio_in_the_callers_array_kind():
    from fdc_jax.sim.metrics import peak_ratio
    qd, qdd = np.array([0.5, 1.2, 0.9]), np.array([0.7, 0.3, 0.9])
    r = peak_ratio(qd, qdd)
    assert isinstance(r, np.ndarray) and r.tolist() == [0.7, 1.2, 0.9]
    rj = peak_ratio(jnp.asarray(qd), jnp.asarray(qdd))
    assert isinstance(rj, jax.Array) and np.allclose(rj, r)
    assert float(peak_ratio(1.1, 0.2)) == 1.1


def test_cvar_counts_the_worst_ceil_alpha_n_and_agrees_between_numpy_and_jax():
    from fdc_jax.sim.metrics import cvar, tail_count
    assert [tail_count(10, a) for a in (1e-9, 0.1, 0.15, 0.5, 1.0, 2.0)] == [1, 1, 2, 5, 10, 10]
    r = np.array([[0.2, 0.9, 0.4, 1.3], [1.0, 0.1, 0.1, 0.1]])
    np.testing.assert_allclose(cvar(r, 0.5), [(1.3 + 0.9) / 2, (1.0 + 0.1) / 2])
    np.testing.assert_allclose(cvar(r, 0.25), [1.3, 1.0])  # the maximum
    np.testing.assert_allclose(cvar(r, 1.0), r.mean(axis=1))  # the mean
    with jax.enable_x64(True):
        np.testing.assert_allclose(np.asarray(cvar(jnp.asarray(r), 0.5)), cvar(r, 0.5), rtol=1e-15)
        g = jax.grad(lambda x: cvar(x, 0.5))(jnp.asarray(r[0]))
    np.testing.assert_allclose(np.asarray(g), [0.0, 0.5, 0.0, 0.5])  # only the worst half is pulled
