"""The governor's joint-range and torque box (control.governor_limits, ours): its guarantees on
adversarial inputs against direct NumPy checks, finite differences of its bounds, the Indy7 kept
inside a joint range and torque limits on a path that leaves them, and off by default bit for bit.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.config import DT, mode
from fdc_jax.control.fdc import fdc
from fdc_jax.control.gains import paper
from fdc_jax.control.governor import acceleration_box, jerk_box
from fdc_jax.control.governor_limits import range_box, torque_scale
from fdc_jax.control.limits import Limits, paper_limits
from fdc_jax.sim.metrics import Metrics
from fdc_jax.sim.rollout import simulate

MARGIN = 0.95
_ROUNDING = 1e-9  # relative slack for sums of float64 rounding in the guarantees
_TOL_FD = 1e-6  # central differences (h = 1e-6) of the box bounds, relative to their scale


def test_torque_scale_keeps_the_torque_limit_and_changes_only_what_it_must():
    rng = np.random.default_rng(0)
    acted = 0
    with jax.enable_x64(True):
        for _ in range(200):
            A = rng.normal(size=(6, 6))
            M = A @ A.T * 0.1 + np.diag(rng.uniform(0.05, 2.0, 6))
            bias = rng.normal(scale=5.0, size=6)
            a = rng.uniform(5.0, 40.0, 6)
            lo, hi = -a, a
            y = rng.uniform(lo, hi)
            T = np.abs(bias) + rng.uniform(1.0, 30.0, 6)
            out = np.asarray(torque_scale(*(jnp.asarray(x) for x in (y, lo, hi, M, bias, T))))
            assert np.all(lo <= out) and np.all(out <= hi)
            tau_y, tau = M @ y + bias, M @ out + bias
            free = np.linalg.solve(M, -bias)
            if np.all((lo <= free) & (free <= hi)):  # the guarantee's condition
                assert np.all(np.abs(tau) <= T * (1 + _ROUNDING))
            if np.all(np.abs(tau_y) <= T):
                np.testing.assert_array_equal(out, y)  # nothing to do: unchanged
            elif np.all(np.abs(M @ np.clip(free, lo, hi) + bias) <= T):
                acted += 1
                assert np.max(np.abs(tau) / T) > 1 - 1e-9  # it stopped at the limit, not before
    assert acted > 50  # the torque limit bound often: the check was made


def test_range_box_stops_a_joint_driven_into_its_range_end():
    """Explicit Euler (eq. 5) of one joint asked for +a all the time, then -a: it stops at q_max."""
    a, v_max, q_max, q_min = 30.0, 3.0, 0.4, -0.4

    def step(carry, sign):
        q, v = carry
        lo, hi = acceleration_box(v, jnp.asarray(v_max), jnp.asarray(a), DT, 1.0)
        lo, hi = range_box(lo, hi, q, v, jnp.asarray(q_min), jnp.asarray(q_max), jnp.asarray(a), DT)
        qdd = jnp.clip(sign * 1e3, lo, hi)
        return (q + DT * v, v + DT * qdd), q

    with jax.enable_x64(True):
        signs = jnp.concatenate([jnp.ones(3000), -jnp.ones(3000)])
        _, qs = jax.lax.scan(step, (jnp.asarray(0.0), jnp.asarray(0.0)), signs)
    qs = np.asarray(qs)
    assert qs.max() <= q_max * (1 + _ROUNDING) and qs.min() >= q_min * (1 + _ROUNDING)
    assert qs[:3000].max() > q_max - 1e-3 and qs.min() < q_min + 1e-3  # it reached both ends


def test_box_bounds_match_finite_differences():
    rng = np.random.default_rng(1)
    with jax.enable_x64(True):
        A = rng.normal(size=(6, 6))
        M = jnp.asarray(A @ A.T * 0.1 + np.eye(6))
        bias = jnp.asarray(rng.normal(size=6))
        lim = paper_limits()
        limits = Limits(lim.qd_max, lim.qdd_max, q_min=jnp.full(6, -0.5), q_max=jnp.full(6, 0.5),
                        tau_max=jnp.full(6, 60.0))
        box = acceleration_box(jnp.zeros(6), limits.qd_max, limits.qdd_max, DT, 1.0)
        big = (box[0] * 1e3, box[1] * 1e3)  # a wide outer box, so that no clip binds

        y = jnp.asarray(rng.uniform(-20.0, 20.0, 6))

        def bounds(x):
            q, qd = x[:6], x[6:]
            lo, hi = range_box(*big, q, qd, limits.q_min, limits.q_max, MARGIN * limits.qdd_max, DT)
            out = torque_scale(y, *box, M + jnp.outer(q, q), bias + 10 * qd, jnp.full(6, 8.0))
            return jnp.concatenate([lo, hi, out])

        x0 = jnp.asarray(np.concatenate([rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.2, 0.2, 6)]))
        J = np.asarray(jax.jacfwd(bounds)(x0))
        h = 1e-6
        fd = np.stack([(np.asarray(bounds(x0.at[i].add(h))) - np.asarray(bounds(x0.at[i].add(-h)))) / (2 * h)
                       for i in range(12)], axis=1)
    out = np.asarray(bounds(x0)[12:])
    assert not np.allclose(out, np.asarray(y))  # the torque step acted (s* inside (0, 1))
    assert np.abs(J).max() > 1.0  # the bounds depend on the state
    np.testing.assert_allclose(J, fd, atol=_TOL_FD * np.abs(J).max(), rtol=0)


def test_jerk_box_unchanged_by_the_shared_stopping_rate():
    """jerk_box now calls governor.stopping_rate: bit for bit the formula it had inline."""
    rng = np.random.default_rng(2)
    with jax.enable_x64(True):
        qd, prev = jnp.asarray(rng.uniform(-3, 3, 6)), jnp.asarray(rng.uniform(-30, 30, 6))
        qd_max, qdd_max = jnp.full(6, 2.8), jnp.full(6, 35.0)
        lo, hi = acceleration_box(qd, qd_max, qdd_max, DT, MARGIN)
        j = MARGIN * qdd_max / 0.05
        jdt = j * DT

        def viable(room):  # the formula as jerk_box had it
            c = jnp.maximum(room, 0.0)
            return jnp.where(room >= 0, 2.0 * j * c / (jnp.sqrt(jdt * jdt + 2.0 * j * c) + jdt), room / DT)

        v = MARGIN * qd_max
        up = jnp.minimum(jnp.minimum(hi, prev + jdt), viable(v - qd))
        dn = jnp.maximum(jnp.maximum(lo, prev - jdt), -viable(v + qd))
        empty = dn > up
        want = (jnp.where(empty, lo, dn), jnp.where(empty, hi, up))
        got = jerk_box(qd, prev, qd_max, qdd_max, DT, MARGIN, 0.05)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(np.asarray(g), np.asarray(w))


def test_option_needs_a_governor_and_limits_to_keep(nominal):
    with pytest.raises(ValueError, match="needs a governor"):
        mode("JD+CFS", governor_range_torque=True)
    with pytest.raises(ValueError, match="needs joint ranges or torque limits"):
        fdc(nominal, None, paper(), mode("JD+CFS", governor="clip", governor_range_torque=True), paper_limits())


# --- The Indy7 on a wrist line that drives joint 5 past a range end and joints 2, 3 past torque limits.

def _run(nominal, traj, limits, config):
    return jax.jit(lambda tr, lm, g: simulate(fdc(nominal, None, g, config, lm), tr, lm))(traj, limits, paper())


@pytest.fixture(scope="module")
def runs(nominal):
    from testlib import wrist_line
    traj = jax.tree_util.tree_map(jnp.asarray, wrist_line(T=300, q5_end_deg=-60.0))
    lim = paper_limits()
    base = Limits(lim.qd_max * 0.5, lim.qdd_max * 0.5)
    config = mode("JD+CFS", governor="clip", margin=MARGIN)
    m0, log0 = _run(nominal, traj, base, config)
    peak = np.abs(np.asarray(log0.tau)).max(axis=0)
    tau_max = np.full(6, np.inf)
    tau_max[1:3] = 0.9 * peak[1:3]  # below what the path asks of joints 2 and 3
    q_max = np.full(6, np.inf)
    q_max[4] = np.deg2rad(-85.0)  # joint 5 goes from -90 deg toward -60 deg
    limits = Limits(base.qd_max, base.qdd_max, q_min=jnp.full(6, -np.inf), q_max=jnp.asarray(q_max),
                    tau_max=jnp.asarray(tau_max))
    off = _run(nominal, traj, limits, config)
    on = _run(nominal, traj, limits, config.replace(governor_range_torque=True))
    return (m0, log0), off, on, limits


_OLD_FIELDS = Metrics._fields[:Metrics._fields.index("diverged_at_s") + 1]  # the fields before issue 33


def test_off_by_default_is_bit_identical(runs):
    (m0, log0), (m1, log1), _, _ = runs
    for name in _OLD_FIELDS:
        np.testing.assert_array_equal(np.asarray(getattr(m0, name)), np.asarray(getattr(m1, name)), err_msg=name)
    for a, b in zip(jax.tree_util.tree_leaves(log0), jax.tree_util.tree_leaves(log1)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_governed_nominal_robot_keeps_range_and_torque(runs):
    _, (m_off, _), (m_on, log_on), limits = runs
    assert float(m_off.q_range_margin_min_deg) < -1.0  # without the option the path leaves the range
    assert float(m_off.tau_ratio_max) > 1.05  # and the torque limits
    assert float(m_on.q_range_margin_min_deg) >= 0.0
    assert float(m_on.q_range_margin_min_deg) < 0.5  # it went up to the end: the bound acted
    assert float(m_on.tau_ratio_max) <= MARGIN * (1 + _ROUNDING)
    assert max(float(m_on.qd_ratio_max), float(m_on.qdd_ratio_max)) <= MARGIN * (1 + _ROUNDING)  # eq. (3) kept
    q = np.asarray(log_on.q)
    assert np.all(q[:, 4] <= float(limits.q_max[4]) + 1e-12)
    assert not bool(m_on.diverged)
