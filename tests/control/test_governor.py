"""The acceleration governor: its box against the step of eq. (5) on random states, the guarantee of
eq. (3) on the nominal plant where the paper's JD+CFS and the constraint saturation leave the
limits, how much it acted (`governed_share`, the metrics' governed time), bit-identical results where
it never acts, finite gradients, and clear errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.control.config import ControllerConfig, mode
from fdc_jax.control.fdc import fdc
from fdc_jax.control.gains import paper
from fdc_jax.control.governor import acceleration_box, govern, governed_share, jerk_box, smooth_clip
from fdc_jax.control.limits import Limits, paper_limits
from fdc_jax.sim.metrics import GOVERNED_SHARE
from fdc_jax.sim.rollout import simulate
from hard_cases import HARD_CONFIGS, MARGIN, half_limits

DT = 0.0005
_ROUNDING = 1e-12  # relative slack for qd + dt qdd


def _draws(seed, n=4000, nv=6, outside=False):
    rng = np.random.default_rng(seed)
    qd_max = rng.uniform(0.5, 4.0, (n, nv))
    qdd_max = rng.uniform(1.0, 50.0, (n, nv))
    spread = 1.5 if outside else MARGIN
    qd = rng.uniform(-spread, spread, (n, nv)) * qd_max
    qdd = rng.normal(0, 1, (n, nv)) * qdd_max * rng.choice([0.3, 3.0, 300.0], (n, 1))
    return qd, qdd, qd_max, qdd_max


@pytest.mark.parametrize("kind", ["clip", "scale", "smooth"])
def test_governed_step_keeps_the_limits_from_inside(kind):
    qd, qdd, qd_max, qdd_max = _draws(0)
    g = np.asarray(jax.vmap(lambda *x: govern(*x, DT, MARGIN, kind))(qdd, qd, qd_max, qdd_max))
    assert np.all(np.abs(g) <= MARGIN * qdd_max * (1 + _ROUNDING))
    assert np.all(np.abs(qd + DT * g) <= MARGIN * qd_max * (1 + _ROUNDING))
    moved = np.any(g != qdd, axis=1)
    if kind != "smooth":  # the smooth clip moves everything a little
        assert 0.2 < moved.mean() < 1.0  # some draws were governed, some were already inside


def test_smooth_clip_is_a_smooth_increasing_clip_with_a_slope_where_the_clip_has_none():
    qd, qdd, qd_max, qdd_max = _draws(3)
    lo, hi = map(np.asarray, jax.vmap(lambda *x: acceleration_box(*x, DT, MARGIN))(qd, qd_max, qdd_max))
    w = MARGIN * qdd_max / 16.0  # govern's width at sharpness 8
    s = np.asarray(govern(jnp.asarray(qdd), qd, qd_max, qdd_max, DT, MARGIN, "smooth"))
    np.testing.assert_allclose(s, np.asarray(smooth_clip(qdd, lo, hi, w)), rtol=1e-13, atol=1e-13)
    c = np.clip(qdd, lo, hi)
    assert np.all((s >= lo) & (s <= hi))
    assert np.all(np.abs(s - c) <= w * np.log(2.0) * (1 + 1e-12))  # the largest gap is at a box edge
    far = (qdd < lo - 40 * w) | (qdd > hi + 40 * w) | ((qdd > lo + 40 * w) & (qdd < hi - 40 * w))
    assert far.mean() > 0.3
    np.testing.assert_allclose(s[far], c[far], rtol=0, atol=1e-12 * np.max(qdd_max))
    slope = np.asarray(jax.vmap(jax.vmap(jax.grad(smooth_clip)))(qdd, lo, hi, w))
    assert np.all((slope >= 0) & (slope <= 1))
    clipped = ((qdd > hi) | (qdd < lo)) & (np.abs(qdd - c) < w)  # just past an edge: the clip's slope is 0
    assert clipped.any() and np.all(slope[clipped] > 0.25)
    x = np.linspace(-3, 3, 2001)  # increasing along a line through the box
    y = np.asarray(smooth_clip(jnp.asarray(x), -1.0, 1.0, 0.1))
    assert np.all(np.diff(y) > 0)


@pytest.mark.parametrize("kind", ["clip", "scale", "smooth"])
def test_governed_share_is_zero_untouched_and_between_0_and_1_inside(kind):
    qd, qdd, qd_max, qdd_max = (jnp.asarray(x) for x in _draws(3))
    out = jax.vmap(lambda a, b, c, d: govern(a, b, c, d, DT, MARGIN, kind))(qdd, qd, qd_max, qdd_max)
    share = np.asarray(jax.vmap(governed_share)(qdd, out))
    changed = np.any(np.asarray(out) != np.asarray(qdd), axis=1)
    if kind == "smooth":  # never exactly the clip, so never exactly 0
        assert np.all(share > 0)
    else:  # 0 bit for bit where it left the acceleration alone; both cases are drawn
        assert changed.any() and (~changed).any()
        assert np.all(share[~changed] == 0.0) and np.all(share[changed] > 0)
    assert np.all(share <= 1.0 + 1e-12)  # inside the velocity limits the box holds 0
    z = jnp.zeros(6)
    assert float(governed_share(z, z)) == 0.0
    assert np.all(np.isfinite(np.asarray(jax.grad(lambda x: governed_share(x, 0.5 * x))(z))))


def test_jerk_governor_keeps_the_limits_and_the_jerk_bound_from_rest():
    """Random limits and wildly varying asked accelerations, 3,000 steps of eq. (5) from rest: eq. (3)
    and |qddot_t - qddot_t-1| <= j dt at every step, and the jerk box is never empty."""
    n, T, tj = 2000, 3000, 0.02
    rng = np.random.default_rng(7)
    qd_max = jnp.asarray(rng.uniform(0.5, 4.0, (n, 6)))
    qdd_max = jnp.asarray(rng.uniform(1.0, 50.0, (n, 6)))
    held = 100  # steps each asked value is held, so that ramps reach the limits
    asked = rng.normal(0, 1, (T // held, n, 6)) * rng.choice([0.3, 3.0, 300.0], (T // held, n, 1))
    asked = jnp.asarray(np.repeat(asked, held, axis=0) * np.asarray(qdd_max))

    def step(carry, x):
        qd, p = carry
        lo, hi = jax.vmap(lambda *a: jerk_box(*a, DT, MARGIN, tj))(qd, p, qd_max, qdd_max)
        g = jax.vmap(lambda a, v, vm, am, pa: govern(a, v, vm, am, DT, MARGIN, "jerk", qdd_prev=pa, jerk_time=tj))(
            x, qd, qd_max, qdd_max, p)
        qd_next = qd + DT * g
        return (qd_next, g), (jnp.max(lo - hi), jnp.max(jnp.abs(qd_next) / qd_max), jnp.max(jnp.abs(g) / qdd_max),
                              jnp.max(jnp.abs(g - p) / (MARGIN * qdd_max / tj * DT)))

    z = jnp.zeros((n, 6))
    _, (gap, rqd, rqdd, rjerk) = jax.jit(lambda a: jax.lax.scan(step, (z, z), a))(asked)
    assert float(jnp.max(gap)) <= 0.0  # never fell back to the clip's box
    assert float(jnp.max(rqd)) <= MARGIN * (1 + _ROUNDING) and float(jnp.max(rqdd)) <= MARGIN * (1 + _ROUNDING)
    assert float(jnp.max(rjerk)) <= 1 + 1e-9
    assert float(jnp.max(rqd)) > 0.99 * MARGIN and float(jnp.max(rqdd)) > 0.99 * MARGIN  # the limits were reached


def test_box_is_never_empty_and_holds_zero_inside():
    qd, _, qd_max, qdd_max = _draws(1, outside=True)
    lo, hi = map(np.asarray, jax.vmap(lambda *x: acceleration_box(*x, DT, MARGIN))(qd, qd_max, qdd_max))
    assert np.all(lo <= hi)
    inside = np.abs(qd) <= MARGIN * qd_max
    assert np.all(lo[inside] <= 0) and np.all(hi[inside] >= 0)
    fast = qd > MARGIN * qd_max + DT * MARGIN * qdd_max  # too fast to return in one step: brake at the limit
    assert fast.any()
    np.testing.assert_allclose(hi[fast], -MARGIN * qdd_max[fast])
    np.testing.assert_allclose(lo[fast], -MARGIN * qdd_max[fast])


def test_inside_the_box_nothing_changes_and_scale_keeps_direction():
    qd, qdd, qd_max, qdd_max = _draws(2)
    for kind in ("clip", "scale"):
        g = np.asarray(jax.vmap(lambda *x, k=kind: govern(*x, DT, MARGIN, k))(qdd, qd, qd_max, qdd_max))
        lo, hi = map(np.asarray, jax.vmap(lambda *x: acceleration_box(*x, DT, MARGIN))(qd, qd_max, qdd_max))
        free = np.all((qdd >= lo) & (qdd <= hi), axis=1)
        assert free.any()
        np.testing.assert_array_equal(g[free], qdd[free])  # bit for bit
    # scale: where no velocity bound binds, the governed acceleration is parallel to the asked one
    g = np.asarray(jax.vmap(lambda *x: govern(*x, DT, MARGIN, "scale"))(qdd, qd, qd_max, qdd_max))
    s = np.max(np.abs(qdd) / (MARGIN * qdd_max), axis=1, keepdims=True)
    shortened = qdd / np.maximum(s, 1.0)
    vel_free = np.all(np.abs(qd + DT * shortened) <= MARGIN * qd_max, axis=1) & (s[:, 0] > 1)
    assert vel_free.any()
    np.testing.assert_allclose(g[vel_free], shortened[vel_free], rtol=1e-14)


@pytest.mark.parametrize("governor", ["clip", "scale", "smooth", "jerk"])
def test_guarantee_on_the_nominal_plant(hard_rollouts, governor):
    """The paths and rollouts are computed once per process and shared with test_constraint.py
    (tests/control/hard_cases.py)."""
    limits = half_limits()
    peaks = []
    for name in ("JD+CFS", "constraint", governor):
        config = HARD_CONFIGS[name]
        m, log = hard_rollouts[name]
        assert not np.any(np.asarray(m.diverged))
        qd = np.abs(np.asarray(log.qd)) / np.asarray(limits.qd_max)
        qdd = np.abs(np.asarray(log.qdd)) / np.asarray(limits.qdd_max)
        peaks.append((qd.max(axis=(1, 2)), qdd.max(axis=(1, 2))))
        gov = np.asarray(log.gov)  # (path, step): one log per step
        np.testing.assert_allclose(np.asarray(m.governed_time_s), DT * np.sum(gov > GOVERNED_SHARE, axis=1))
        np.testing.assert_allclose(np.asarray(m.governed_share_max), gov.max(axis=1))
        if config.governor == "none":
            assert np.all(gov == 0.0)
        else:  # it acted on both paths, for part of the time, and never took more than was asked
            assert np.all(np.asarray(m.governed_time_s) > 0)
            if config.governor != "jerk":  # which also smooths the asked acceleration's fast changes
                assert np.all(np.asarray(m.governed_time_s) < 0.5 * DT * gov.shape[1])
            assert np.all(np.asarray(m.governed_share_max) > 0.1)
            if config.governor != "jerk":  # whose box need not hold 0: it ramps a large acceleration down
                assert np.all(gov <= 1.0 + 1e-12)
        if config.governor == "jerk":  # and the nominal acceleration changed by at most j dt per step
            jdt = MARGIN * np.asarray(limits.qdd_max) / config.jerk_time * DT
            steps = np.abs(np.diff(np.asarray(log.qdd_n), axis=1, prepend=0.0))
            assert np.all(steps <= jdt * (1 + 1e-9))
    (qd0, qdd0), (qd1, qdd1), (qd2, qdd2) = peaks
    assert np.all(np.maximum(qd0, qdd0) > 1.0)  # the paper's JD+CFS leaves the limits on both paths
    assert max(qd1[1], qdd1[1]) > MARGIN  # the constraint saturation cannot keep the elbow line
    assert np.all(qd2 <= MARGIN * (1 + _ROUNDING)) and np.all(qdd2 <= MARGIN * (1 + _ROUNDING))
    assert np.all(np.maximum(qd2, qdd2) > 0.99 * MARGIN)  # the bound was reached: the test can fail


def test_where_it_never_acts_results_are_bit_identical(nominal):
    from testlib import wrist_line
    traj = jax.tree_util.tree_map(jnp.asarray, wrist_line(T=200, q5_end_deg=-60.0))
    lim, gains = paper_limits(), paper()
    limits = Limits(lim.qd_max * 20, lim.qdd_max * 20)  # loose enough for this fast 0.1 s line
    outs = [jax.jit(lambda tr, c=c: simulate(fdc(nominal, None, gains, c, limits), tr, limits))(traj)
            for c in (mode("JD+CFS"), mode("JD+CFS", governor="clip"), mode("JD+CFS", governor="scale"))]
    m0, log0 = outs[0]
    assert max(float(m0.qd_ratio_max), float(m0.qdd_ratio_max)) < 0.95  # the governor has nothing to do
    for m, log in outs[1:]:
        for a, b in zip(jax.tree_util.tree_leaves((m0, log0)), jax.tree_util.tree_leaves((m, log))):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_gradient_through_a_governed_rollout_matches_finite_differences(nominal):
    from testlib import wrist_line
    traj = jax.tree_util.tree_map(jnp.asarray, wrist_line(T=120, q5_end_deg=-60.0))
    lim = paper_limits()
    limits = Limits(lim.qd_max * 0.05, lim.qdd_max * 0.05)  # tight: the governor binds on this short line
    config = mode("JD+CFS", saturation="smooth", governor="clip", margin=MARGIN)
    base = paper()

    def loss(logs):
        g = base.replace(b0=jnp.exp(logs[0]), a=jnp.exp(logs[1]), f_cut=jnp.exp(logs[2]))
        m, _ = simulate(fdc(nominal, None, g, config, limits), traj, limits)
        return m.pos_err_rms_mm, m.qdd_ratio_max

    x = jnp.log(jnp.asarray([50.0, 0.04, 300.0]))
    value = jax.jit(loss)  # one forward program for the check and the differences
    _, peak = value(x)
    assert float(peak) <= MARGIN * (1 + _ROUNDING) and float(peak) > 0.99 * MARGIN  # the governor binds
    grad = np.asarray(jax.jit(jax.grad(lambda x: loss(x)[0]))(x))
    assert np.all(np.isfinite(grad)) and np.max(np.abs(grad)) > 0
    h = 1e-5  # every component against a central difference (the clip is active, not flat, here)
    for i in range(3):
        e = jnp.zeros(3).at[i].set(h)
        fd = (float(value(x + e)[0]) - float(value(x - e)[0])) / (2 * h)
        assert float(grad[i]) == pytest.approx(fd, rel=1e-4, abs=1e-9), i


def test_governor_needs_limits_and_a_known_kind(nominal):
    with pytest.raises(ValueError, match="governor 'clip' needs the limits"):
        fdc(nominal, None, paper(), mode("JD+CFS", governor="clip"))
    with pytest.raises(ValueError, match="unknown governor"):
        ControllerConfig(governor="clamp")
    with pytest.raises(ValueError, match="unknown governor"):
        govern(jnp.zeros(6), jnp.zeros(6), jnp.ones(6), jnp.ones(6), DT, MARGIN, "clamp")
