"""The metrics of the arm's other limits (issue 33): joint-range margin, torque ratio and the
smallest |det J| along a path, accumulated in the scan, against NumPy on random logs; the metrics
of eq. (3) do not change when the limits carry ranges and torque limits."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.controller import StepLog
from fdc_jax.control.limits import Limits, paper_limits
from fdc_jax.sim.metrics import Metrics, accumulate, finalize, init_acc, to_dict

_T = 50
_DT = 5e-4


def _logs(seed: int):
    rng = np.random.default_rng(seed)
    f = lambda *s: jnp.asarray(rng.normal(size=s))  # noqa: E731
    return StepLog(q=f(_T, 6), qd=f(_T, 6), qdd=f(_T, 6) * 10, q_n=f(_T, 6), qd_n=f(_T, 6), qdd_n=f(_T, 6),
                   e_pos=f(_T, 3) * 1e-3, e_rot=f(_T, 3) * 1e-3, det_J=f(_T), tau=f(_T, 6) * 20,
                   b=jnp.zeros(_T), sat=jnp.ones(_T), gov=jnp.zeros(_T))


def _metrics(logs, limits) -> Metrics:
    acc = init_acc(6, jnp.float64)
    for t in range(_T):
        acc = accumulate(acc, jax.tree_util.tree_map(lambda x: x[t], logs), limits, jnp.array(True), jnp.array(t))
    return finalize(acc, _DT)


def test_limit_metrics_against_numpy():
    with jax.enable_x64(True):
        logs = _logs(0)
        lim = paper_limits()
        q_min = np.array([-1.0, -np.inf, -0.5, -2.0, -1.0, -3.0])
        q_max = np.array([1.0, np.inf, 0.5, 2.0, np.inf, 3.0])
        tau_max = np.array([30.0, 30.0, np.inf, 10.0, 10.0, 5.0])
        limits = Limits(lim.qd_max, lim.qdd_max, q_min=jnp.asarray(q_min), q_max=jnp.asarray(q_max),
                        tau_max=jnp.asarray(tau_max))
        m = _metrics(logs, limits)
        plain = _metrics(logs, lim)
    q, tau = np.asarray(logs.q), np.asarray(logs.tau)
    margin = np.minimum(q - q_min, q_max - q).min(axis=0)
    np.testing.assert_allclose(np.asarray(m.q_range_margin_deg), np.degrees(margin), rtol=1e-14)
    assert np.isinf(float(m.q_range_margin_deg[1]))  # no range
    assert float(m.q_range_margin_min_deg) == np.degrees(margin).min() < 0  # the random q leave some ranges
    np.testing.assert_allclose(np.asarray(m.tau_ratio), (np.abs(tau) / tau_max).max(axis=0), rtol=1e-14)
    assert float(m.tau_ratio[2]) == 0.0
    assert float(m.det_J_abs_min) == np.abs(np.asarray(logs.det_J)).min()
    for name in Metrics._fields[:Metrics._fields.index("diverged_at_s") + 1]:  # eq. (3)'s metrics unchanged
        np.testing.assert_array_equal(np.asarray(getattr(m, name)), np.asarray(getattr(plain, name)))
    assert np.all(np.isinf(np.asarray(plain.q_range_margin_deg))) and float(plain.tau_ratio_max) == 0.0
    out = to_dict(m)
    assert out["q_range_margin_deg"][1] is None and isinstance(out["tau_ratio_max"], float)
