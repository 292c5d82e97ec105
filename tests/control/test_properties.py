"""Properties over the whole input range (hypothesis; derandomized under CI, tests/conftest.py):
the governor's box of one step of eq. (5), the constraint saturation's interval at its edge cases
(d = 0, |c| = L, L -> 0), the spring-force saturation of eq. (18), and the gains JSON round trip.
Each checks the defining inequality directly, not the library's own bookkeeping."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fdc_jax.control.constraint as C
from fdc_jax.control.gains import make_gains
from fdc_jax.control.governor import acceleration_box
from fdc_jax.control.reshaping import saturate_spring_force
from fdc_jax.studies.gains_file import gains_from_json, gains_to_json

_EPS = 1e-12  # relative slack for one rounding of q_dot + dt q_ddot and c + s d
_SETTINGS = settings(max_examples=60)
pos = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)  # noqa: E731
vec6 = lambda lo, hi: st.lists(pos(lo, hi), min_size=6, max_size=6).map(np.asarray)  # noqa: E731


@_SETTINGS
@given(qd_frac=vec6(-3.0, 3.0), qd_max=vec6(0.1, 10.0), qdd_max=vec6(0.1, 100.0), dt=pos(1e-4, 1e-2),
       margin=pos(0.05, 1.0))
def test_governor_box_keeps_one_step_inside_or_brakes_at_the_limit(qd_frac, qd_max, qdd_max, dt, margin):
    qd = qd_frac * qd_max
    lo, hi = map(np.asarray, acceleration_box(jnp.asarray(qd), jnp.asarray(qd_max), jnp.asarray(qdd_max), dt, margin))
    v, a = margin * qd_max, margin * qdd_max
    assert np.all(lo <= hi) and np.all(lo >= -a * (1 + _EPS)) and np.all(hi <= a * (1 + _EPS))
    inside = np.abs(qd) <= v
    assert np.all(lo[inside] <= 0) and np.all(hi[inside] >= 0)  # zero is allowed: holding still
    back = np.abs(qd) <= v + dt * a  # reachable within one step at the acceleration limit
    for x in (lo, hi, 0.5 * (lo + hi)):  # every acceleration of the box ...
        nxt = np.abs(qd + dt * x)
        assert np.all(nxt[back] <= v[back] * (1 + _EPS) + _EPS * np.abs(qd[back]))  # ... keeps eq. (3)
    far = ~back  # too fast to return in one step: both ends brake at the limit
    np.testing.assert_allclose(lo[far], -np.sign(qd[far]) * a[far], rtol=1e-14)
    np.testing.assert_allclose(hi[far], -np.sign(qd[far]) * a[far], rtol=1e-14)


def _check_interval(c, d, L):
    """The interval of `scale_interval` holds exactly the s with |c + s d| <= L (up to rounding)."""
    lo, hi = map(np.asarray, C.scale_interval(jnp.asarray(c), jnp.asarray(d), jnp.asarray(L)))
    slack = L * _EPS + _EPS * np.abs(c)
    for j in range(len(c)):
        if lo[j] > hi[j]:  # empty: no s can do, in particular not s = -c/d
            s = -c[j] / d[j] if d[j] != 0 else 0.0
            assert np.abs(c[j] + s * d[j]) > L[j] - slack[j]
            continue
        ends = (lo[j], hi[j], 0.5 * (lo[j] + hi[j])) if d[j] != 0 else (0.0,)  # d = 0: the whole line
        for s in ends:
            assert np.abs(c[j] + s * d[j]) <= L[j] + slack[j], (c[j], d[j], L[j], s)
        if np.isfinite(lo[j]):  # just outside each end the row is broken
            w = max(hi[j] - lo[j], 1.0) * 1e-6
            assert np.abs(c[j] + (lo[j] - w) * d[j]) > L[j] and np.abs(c[j] + (hi[j] + w) * d[j]) > L[j]
    return lo, hi


@_SETTINGS
@given(c=vec6(-2.0, 2.0), d=vec6(1e-3, 5.0).map(lambda x: x * np.resize([1.0, -1.0], 6)), L=vec6(1e-3, 2.0), zero=st.lists(st.booleans(), min_size=6, max_size=6),
       edge=st.lists(st.sampled_from([None, 1.0, -1.0]), min_size=6, max_size=6))
def test_constraint_interval_at_d_zero_and_on_the_boundary(c, d, L, zero, edge):
    d = np.where(zero, 0.0, d)
    c = np.array([ci if e is None else e * Li for ci, e, Li in zip(c, edge, L)])  # |c| = L where drawn
    lo, hi = _check_interval(c, d, L)
    for j in range(6):
        if d[j] == 0:  # the whole line or nothing, by |c| <= L (|c| = L: the whole line)
            assert (lo[j], hi[j]) == ((-np.inf, np.inf) if np.abs(c[j]) <= L[j] else (np.inf, -np.inf))
        elif edge[j] is not None:  # |c| = L: s = 0 is an end of the interval
            assert min(abs(lo[j]), abs(hi[j])) <= 1e-12 * max(1.0, abs(c[j] / d[j]))


@_SETTINGS
@given(c=vec6(-1.0, 1.0), d=vec6(1e-3, 5.0), sign=st.lists(st.sampled_from([-1.0, 1.0]), min_size=6, max_size=6),
       log_L=pos(-12.0, -3.0))
def test_constraint_interval_as_the_bound_shrinks_to_zero(c, d, sign, log_L):
    L, d = np.full(6, 10.0**log_L), d * np.asarray(sign)
    c = c * L * 0.5  # |c| <= L / 2
    lo, hi = _check_interval(c, d, L)
    nz = d != 0
    np.testing.assert_allclose((hi - lo)[nz], 2 * L[nz] / np.abs(d[nz]), rtol=1e-9)  # width 2 L / |d| -> 0
    s = C.constraint_spring_scale(jnp.asarray(c), jnp.asarray(d), jnp.asarray(L), jnp.asarray(1.0))
    assert bool(s.guaranteed)  # s = 0 keeps |c| <= L / 2: feasible however small L
    assert np.all(np.abs(c + float(s.s) * d) <= L * (1 + 1e-9))


@_SETTINGS
@given(Ke=vec6(-1e4, 1e4), log_f_cut=pos(-1.0, 4.0), kind=st.sampled_from(["continuous", "smooth", "paper"]))
def test_spring_saturation_never_exceeds_f_cut(Ke, log_f_cut, kind):
    f_cut = 10.0**log_f_cut
    e = Ke / np.linspace(1.0, 6.0, 6)  # K = diag(1..6): Ke is not parallel to e
    f, s = map(np.asarray, saturate_spring_force(jnp.asarray(Ke), jnp.asarray(e), jnp.asarray(f_cut), kind))
    n = np.linalg.norm(Ke)
    if kind == "paper":  # eq. (18) as printed: Ke below f_cut, else f_cut along e
        want = Ke if n < f_cut else f_cut * e / np.linalg.norm(e)
        np.testing.assert_allclose(f, want, rtol=1e-12, atol=1e-12 * f_cut)
        return
    assert 0.0 < s <= 1.0
    np.testing.assert_allclose(f, s * Ke, rtol=1e-12, atol=1e-300)  # a scale on K (XLA flushes subnormals)
    assert np.linalg.norm(f) <= f_cut * (1 + 1e-12)
    if kind == "continuous":
        assert s == (1.0 if n <= f_cut else pytest.approx(f_cut / n, rel=1e-12))
    else:  # a smooth minimum of 1 and f_cut / |Ke|: below both
        assert s <= min(1.0, f_cut / n if n > 0 else 1.0) * (1 + 1e-12)


@_SETTINGS
@given(K=vec6(1.0, 1e6), r=pos(1.5, 100.0), b0=pos(0.0, 500.0), a=pos(1e-4, 1.0), f_cut=pos(1e-2, 1e5),
       Ka=vec6(1e-3, 1e3), Kp=vec6(1e-3, 1e3), Ki=vec6(0.0, 1e4))
def test_gains_json_round_trip_is_exact(K, r, b0, a, f_cut, Ka, Kp, Ki):
    g = make_gains(K, damping_ratio=r, b0=b0, a=a, f_cut=f_cut, Ka=Ka, Kp=Kp, Ki=Ki)
    back = gains_from_json(gains_to_json(g))
    for x, y in zip(jax.tree_util.tree_leaves(g), jax.tree_util.tree_leaves(back)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))  # bit for bit: JSON keeps every float64
