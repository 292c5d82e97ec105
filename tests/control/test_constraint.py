"""The constraint-aware saturation: its pure functions against direct NumPy searches, the
guarantee of eq. (3) on the nominal plant (re-derived step by step with NumPy), gradients of the
smooth variant against central differences, vmap == loop, and the one-place mode validation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fdc_jax.control.constraint as C
from fdc_jax.control.config import ControllerConfig, mode
from fdc_jax.control.fdc import fdc
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import Limits, paper_limits
from fdc_jax.control.reshaping import f_cut_schedule
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim.rollout import simulate
_GRID = np.linspace(0.0, 1.0, 200_001)  # s resolution 5e-6


def _rows(seed, n=12, feasible=None):
    rng = np.random.default_rng(seed)
    L = rng.uniform(0.5, 2.0, n)
    d = rng.normal(0, 3, n)
    c = rng.normal(0, 1.0, n)
    return c, d, L


@pytest.mark.parametrize("seed", range(40))
def test_interval_matches_grid(seed):
    c, d, L = _rows(seed)
    lo_j, hi_j = map(np.asarray, C.scale_interval(jnp.asarray(c), jnp.asarray(d), jnp.asarray(L)))
    ok = np.abs(c[:, None] + _GRID[None, :] * d[:, None]) <= L[:, None]
    for j in range(len(c)):
        inside = _GRID[ok[j]]
        if inside.size == 0:
            assert lo_j[j] > 1.0 or hi_j[j] < 0.0 or lo_j[j] > hi_j[j]
        else:
            assert max(lo_j[j], 0.0) == pytest.approx(inside.min(), abs=1e-5)
            assert min(hi_j[j], 1.0) == pytest.approx(inside.max(), abs=1e-5)


@pytest.mark.parametrize("seed", range(40))
def test_scale_is_largest_feasible_or_least_violating(seed):
    c, d, L = _rows(seed)
    cap = 0.8
    r = C.constraint_spring_scale(jnp.asarray(c), jnp.asarray(d), jnp.asarray(L), jnp.asarray(cap))
    grid = _GRID[_GRID <= cap]
    worst = np.max(np.abs(c[:, None] + grid[None, :] * d[:, None]) / L[:, None], axis=0)
    if np.any(worst <= 1.0):
        assert bool(r.guaranteed)
        assert float(r.s) == pytest.approx(grid[worst <= 1.0].max(), abs=1e-5)
        assert float(r.worst) <= 1.0 + 1e-12
    else:
        assert not bool(r.guaranteed)
        assert float(r.worst) == pytest.approx(worst.min(), rel=1e-4)
        assert float(r.worst) <= worst.min() + 1e-12  # exact: no grid point does better


@pytest.mark.parametrize("seed", range(20))
def test_smooth_is_below_hard_and_inside(seed):
    c, d, L = (jnp.asarray(x) for x in _rows(seed))
    hard = C.constraint_spring_scale(c, d, L, jnp.asarray(1.0))
    soft = C.constraint_spring_scale(c, d, L, jnp.asarray(1.0), smooth=True)
    assert bool(hard.guaranteed) == bool(soft.guaranteed)
    if bool(hard.guaranteed):
        assert float(hard.lo) - 1e-15 <= float(soft.s) <= float(hard.s) + 1e-15
        assert float(soft.worst) <= 1.0 + 1e-12


def test_smooth_gradient_matches_finite_differences():
    c, d, L = _rows(3)
    c = 0.2 * c  # s = 0 inside every row: a non-empty interval
    f = lambda c, d, L: C.constraint_spring_scale(c, d, L, jnp.asarray(1.0), smooth=True).s
    args = [jnp.asarray(x) for x in (c, d, L)]
    assert bool(C.constraint_spring_scale(*args, jnp.asarray(1.0)).guaranteed)
    grads = jax.grad(f, argnums=(0, 1, 2))(*args)
    h = 1e-6
    for k in range(3):
        for j in range(len(c)):
            up = [a.at[j].add(h) if i == k else a for i, a in enumerate(args)]
            dn = [a.at[j].add(-h) if i == k else a for i, a in enumerate(args)]
            fd = (f(*up) - f(*dn)) / (2 * h)
            assert float(grads[k][j]) == pytest.approx(float(fd), rel=1e-5, abs=1e-8)


def test_vmap_equals_loop():
    rows = [tuple(jnp.asarray(x) for x in _rows(s)) for s in range(8)]
    stacked = [jnp.stack(x) for x in zip(*rows)]
    f = lambda c, d, L: C.constraint_spring_scale(c, d, L, jnp.asarray(1.0), smooth=True)
    batched = jax.vmap(f)(*stacked)
    for i, r in enumerate(rows):
        one = f(*r)
        for a, b in zip(batched, one):
            np.testing.assert_array_equal(np.asarray(a)[i], np.asarray(b))


def test_f_cut_schedule_ends():
    f = lambda dj: float(f_cut_schedule(jnp.asarray(dj), jnp.asarray(3000.0), jnp.asarray(0.04), 0.1))
    assert f(0.0) == pytest.approx(300.0)
    assert f(1.0) == pytest.approx(3000.0)
    assert f(0.02) < f(0.04) < f(0.08)


# ------------------------------------------------------------------------------------------------
# On the nominal plant
# ------------------------------------------------------------------------------------------------

MARGIN = 0.9
_ROUNDING = 1e-9  # relative slack for q_0 + s q_1 rounding


@pytest.fixture(scope="module")
def crossing():
    """A random wrist/elbow/shoulder crossing (3 s) on which the paper's JD+CFS leaves 0.5 x eq. (24)."""
    from fdc_jax.sim.trajectories import random_singular
    batch = random_singular(5, 6, duration=3.0)
    return jax.tree_util.tree_map(lambda x: jnp.asarray(np.asarray(x)[5]), batch)


def _half_limits():
    lim = paper_limits()
    return Limits(lim.qd_max * 0.5, lim.qdd_max * 0.5)


def _run(nominal, gains, traj, config, limits):
    return jax.jit(lambda g, tr: simulate(fdc(nominal, None, g, config, limits), tr, limits))(gains, traj)


def _numpy_interval_nonempty(nominal, log, gains, config, limits, traj):
    """Step by step with NumPy (np.linalg.solve, no Cholesky, no shared code path): is there an s in
    [0, s_cap] keeping every joint's qddot and next qdot within margin x limits?"""
    q, qd = np.asarray(log.q), np.asarray(log.qd)
    K, D = np.asarray(gains.K), np.asarray(gains.D)
    qd_max, qdd_max = np.asarray(limits.qd_max), np.asarray(limits.qdd_max)
    dt, ok = config.dt, []
    terms = jax.jit(jax.vmap(lambda a, b: robot_terms(nominal, a, b)))(jnp.asarray(q), jnp.asarray(qd))
    for t in range(q.shape[0]):
        J, M, C, Jd = (np.asarray(x[t]) for x in (terms.J, terms.M, terms.coriolis, terms.Jdot_qdot))
        from fdc_jax.model import so3
        e = np.asarray(so3.pose_error(traj.p[t], traj.R[t], terms.p[t], terms.R[t]))
        edot = np.concatenate([np.asarray(traj.v[t]), np.asarray(traj.w[t])]) - J @ qd[t]
        b = float(gains.b0) * np.exp(-(float(terms.det_J[t]) / float(gains.a)) ** 2)
        Mbar = M + dt * J.T @ np.diag(D) @ J + dt * b * np.eye(6)
        q0 = np.linalg.solve(Mbar, J.T @ (D * (edot - dt * Jd)) - C - b * qd[t])
        q1 = np.linalg.solve(Mbar, J.T @ (K * (e - dt * J @ qd[t])))
        ke = np.linalg.norm(K * e)
        cap = min(1.0, float(gains.f_cut) / ke) if ke > 0 else 1.0
        s = np.linspace(0.0, cap, 2001)
        acc = np.abs(q0[None] + s[:, None] * q1[None]) <= MARGIN * qdd_max * (1 + 1e-6)
        vel = np.abs(qd[t][None] + dt * (q0[None] + s[:, None] * q1[None])) <= MARGIN * qd_max * (1 + 1e-6)
        ok.append(bool(np.any(np.all(acc & vel, axis=1))))
    return np.array(ok)


def _check_guarantee(nominal, traj, kind, margin_reached=True):
    """Run `kind` at 0.5 x eq. (24); re-derive with NumPy at which steps the interval was non-empty;
    every sample up to the first empty one must be within margin x the limits."""
    limits, gains = _half_limits(), paper()
    config = mode("JD+CFS", saturation=kind, margin=MARGIN)
    m, log = _run(nominal, gains, traj, config, limits)
    assert not bool(m.diverged)
    feasible = _numpy_interval_nonempty(nominal, log, gains, config, limits, traj)
    first = int(np.argmin(feasible)) if not feasible.all() else len(feasible)
    qdd = np.abs(np.asarray(log.qdd)) / np.asarray(limits.qdd_max)
    qd = np.abs(np.asarray(log.qd)) / np.asarray(limits.qd_max)
    assert qdd[:first].max() <= MARGIN * (1 + _ROUNDING)  # the step's acceleration
    assert qd[:first + 1].max() <= MARGIN * (1 + _ROUNDING)  # and the velocity it leads to
    if margin_reached:  # the bound was active before the first empty interval: the test can fail
        assert max(qdd[:first].max(), qd[:first + 1].max()) > 0.8 * MARGIN
    return feasible, m


@pytest.mark.parametrize("kind", ["constraint", "constraint_smooth"])
def test_guarantee_holds_on_the_nominal_plant(nominal, crossing, kind):
    m_cont, _ = _run(nominal, paper(), crossing, mode("JD+CFS"), _half_limits())
    assert max(float(m_cont.qd_ratio_max), float(m_cont.qdd_ratio_max)) > 1.0  # the paper's JD+CFS leaves them
    feasible, m = _check_guarantee(nominal, crossing, kind)
    assert feasible.mean() > 0.9


def test_guarantee_fails_only_where_the_interval_is_empty(nominal):
    """On the Fig. 8 elbow line at 0.5 x eq. (24) the damping alone breaks the limits at some steps."""
    from fdc_jax.sim.trajectories import singular_paths
    traj = jax.tree_util.tree_map(jnp.asarray, singular_paths(duration=3.0)["elbow"])
    feasible, m = _check_guarantee(nominal, traj, "constraint")
    assert not feasible.all() and max(float(m.qd_ratio_max), float(m.qdd_ratio_max)) > MARGIN


def test_smooth_rollout_gradient_matches_finite_differences(nominal):
    from testlib import wrist_line
    traj = jax.tree_util.tree_map(jnp.asarray, wrist_line(T=120, q5_end_deg=-60.0))
    lim = paper_limits()
    limits = Limits(lim.qd_max * 0.05, lim.qdd_max * 0.05)  # tight: the bound binds on this short line
    config = mode("JD+CFS", saturation="constraint_smooth", margin=MARGIN)

    base = paper()

    def loss(logs):
        g = base.replace(b0=jnp.exp(logs[0]), a=jnp.exp(logs[1]), f_cut=jnp.exp(logs[2]))
        m, log = simulate(fdc(nominal, None, g, config, limits), traj, limits)
        return m.pos_err_rms_mm, jnp.min(log.sat)

    x = jnp.log(jnp.asarray([50.0, 0.04, 300.0]))
    assert float(jax.jit(loss)(x)[1]) < 0.99  # the constraint scaled the spring
    grad = jax.jit(jax.grad(lambda x: loss(x)[0]))(x)
    f = jax.jit(lambda x: loss(x)[0])
    h = 1e-5
    for i in range(3):
        e = jnp.zeros(3).at[i].set(h)
        fd = (float(f(x + e)) - float(f(x - e))) / (2 * h)
        assert float(grad[i]) == pytest.approx(fd, rel=1e-4, abs=1e-9), i
    assert np.all(np.isfinite(np.asarray(grad))) and float(jnp.max(jnp.abs(grad))) > 0


def test_gain_batch_vmap_equals_loop(nominal):
    from testlib import wrist_line
    traj = jax.tree_util.tree_map(jnp.asarray, wrist_line(T=80, q5_end_deg=-60.0))
    lim = paper_limits()
    limits = Limits(lim.qd_max * 0.05, lim.qdd_max * 0.05)
    config = mode("JD+CFS", saturation="constraint", margin=MARGIN)
    gs = [paper(f_cut=f) for f in (100.0, 3000.0)]
    run = jax.jit(lambda g: simulate(fdc(nominal, None, g, config, limits), traj, limits)[0].pos_err_rms_mm)
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *gs)
    batched = np.asarray(jax.jit(jax.vmap(run))(stacked))
    # Equal to rounding, not bit for bit: XLA vectorises the batched program differently, and on
    # some hosts (an AMD EPYC) one sum lands 1 ulp away.
    np.testing.assert_allclose(batched, [float(run(g)) for g in gs], rtol=1e-13, atol=0)


@pytest.mark.parametrize("fields, match", [
    (dict(saturation="constraint", impedance="explicit"), "needs impedance 'spd'"),
    (dict(saturation="constraint", margin=1.5), "margin must be in"),
    (dict(saturation="constraint", margin=0.0), "margin must be in"),
    (dict(saturation="continuous", f_cut_near=2.0), "f_cut_near must be in"),
    (dict(saturation="none", f_cut_near=0.5), "saturation is 'none'"),
    (dict(saturation="constrained"), "unknown saturation"),
])
def test_modes_are_validated_once(fields, match):
    with pytest.raises(ValueError, match=match):
        ControllerConfig(**fields)


def test_constraint_needs_limits(nominal):
    with pytest.raises(ValueError, match="needs the limits"):
        fdc(nominal, None, paper(), mode("JD+CFS", saturation="constraint"))
