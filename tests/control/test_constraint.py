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
from fdc_jax.sim.rollout import simulate
from hard_cases import HARD_CONFIGS, MARGIN, PATHS, half_limits
_GRID = np.linspace(0.0, 1.0, 200_001)  # s resolution 5e-6


def _rows(seed, n=12, feasible=False):
    """n rows |c + s d| <= L; `feasible`: drawn around a common s* in [0.05, 0.75], so that the
    interval over all rows is non-empty inside [0, 0.8] (random rows rarely share one)."""
    rng = np.random.default_rng(seed)
    L = rng.uniform(0.5, 2.0, n)
    d = rng.normal(0, 3, n)
    c = rng.normal(0, 1.0, n)
    if feasible:
        c = rng.uniform(-0.95, 0.95, n) * L - rng.uniform(0.05, 0.75) * d
    return c, d, L


@pytest.mark.parametrize("seed", range(40))
def test_interval_matches_grid(seed):
    c, d, L = _rows(seed, feasible=seed % 2 == 0)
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
    """Even seeds draw rows with a common feasible s (the largest-feasible branch), odd seeds random
    rows (in these seeds all without one: the least-violating branch)."""
    feasible = seed % 2 == 0
    c, d, L = _rows(seed, feasible=feasible)
    cap = 0.8
    r = C.constraint_spring_scale(jnp.asarray(c), jnp.asarray(d), jnp.asarray(L), jnp.asarray(cap))
    grid = _GRID[_GRID <= cap]
    worst = np.max(np.abs(c[:, None] + grid[None, :] * d[:, None]) / L[:, None], axis=0)
    assert np.any(worst <= 1.0) == feasible  # each branch is exercised where it is meant to be
    if feasible:
        assert bool(r.guaranteed)
        assert float(r.s) == pytest.approx(grid[worst <= 1.0].max(), abs=1e-5)
        assert float(r.worst) <= 1.0 + 1e-12
    else:
        assert not bool(r.guaranteed)
        assert float(r.worst) == pytest.approx(worst.min(), rel=1e-4)
        assert float(r.worst) <= worst.min() + 1e-12  # exact: no grid point does better


@pytest.mark.parametrize("seed", range(20))
def test_smooth_is_below_hard_and_inside(seed):
    """On rows with a non-empty interval: the smooth scale lies in [lo, the hard scale] and keeps
    every row, checked on the rows themselves (not on the library's `worst`)."""
    rows = _rows(seed, feasible=True)
    c, d, L = (jnp.asarray(x) for x in rows)
    hard = C.constraint_spring_scale(c, d, L, jnp.asarray(1.0))
    soft = C.constraint_spring_scale(c, d, L, jnp.asarray(1.0), smooth=True)
    assert bool(hard.guaranteed) and bool(soft.guaranteed)
    assert float(hard.lo) - 1e-15 <= float(soft.s) <= float(hard.s) + 1e-15
    assert float(soft.s) < float(hard.s)  # smooth: strictly inside, not the hard scale again
    c_, d_, L_ = rows
    assert np.all(np.abs(c_ + float(soft.s) * d_) <= L_ * (1 + 1e-12))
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


_ROUNDING = 1e-9  # relative slack for q_0 + s q_1 rounding
_CHUNK = 250  # steps per block of the vectorised grid search ((250, 2001, nv) booleans)


def _numpy_interval_nonempty(nominal, log, gains, config, limits, traj):
    """At each logged step, is there an s in [0, s_cap] keeping every joint's qddot and next qdot
    within margin x limits? Re-derived without the library: the terms from MuJoCo C
    (`test_robot.mujoco_terms`: mj_forward, mj_jacSite, mj_jacDot, mj_fullM, qfrc_bias), the pose
    error from SciPy's rotation vector, eq. (16)'s solve with np.linalg.solve, and a grid of 2001
    values of s in place of the library's interval."""
    from scipy.spatial.transform import Rotation
    from test_robot import mujoco_terms
    q, qd = np.asarray(log.q), np.asarray(log.qd)
    K, D = np.asarray(gains.K), np.asarray(gains.D)
    qd_max, qdd_max = np.asarray(limits.qd_max), np.asarray(limits.qdd_max)
    dt, T = config.dt, q.shape[0]
    terms = mujoco_terms(nominal.mj_model(), q, qd)
    J, M, C, Jd = terms.J, terms.M, terms.coriolis, terms.Jdot_qdot
    p_des, R_des = np.asarray(traj.p)[:T], np.asarray(traj.R)[:T]
    e = np.concatenate([p_des - terms.p,
                        Rotation.from_matrix(R_des @ np.swapaxes(terms.R, 1, 2)).as_rotvec()], axis=1)
    edot = np.concatenate([np.asarray(traj.v)[:T], np.asarray(traj.w)[:T]], axis=1) - np.einsum("tij,tj->ti", J, qd)
    b = float(gains.b0) * np.exp(-(np.linalg.det(J) / float(gains.a)) ** 2)
    Jt = np.swapaxes(J, 1, 2)
    Mbar = M + dt * Jt @ (D[:, None] * J) + dt * b[:, None, None] * np.eye(6)
    q0 = np.linalg.solve(Mbar, (np.einsum("tij,tj->ti", Jt, D * (edot - dt * Jd)) - C - b[:, None] * qd)[..., None])[..., 0]
    q1 = np.linalg.solve(Mbar, np.einsum("tij,tj->ti", Jt, K * (e - dt * np.einsum("tij,tj->ti", J, qd)))[..., None])[..., 0]
    ke = np.linalg.norm(K * e, axis=1)
    cap = np.where(ke > 0, np.minimum(1.0, float(gains.f_cut) / np.where(ke > 0, ke, 1.0)), 1.0)
    ok = np.empty(T, bool)
    for lo in range(0, T, _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        s = cap[sl, None, None] * np.linspace(0.0, 1.0, 2001)[None, :, None]  # (t, s, 1)
        acc = q0[sl, None] + s * q1[sl, None]  # (t, s, nv)
        inside = ((np.abs(acc) <= MARGIN * qdd_max * (1 + 1e-6))
                  & (np.abs(qd[sl, None] + dt * acc) <= MARGIN * qd_max * (1 + 1e-6)))
        ok[sl] = np.any(np.all(inside, axis=2), axis=1)
    return ok


def _check_guarantee(nominal, hard_paths, hard_rollouts, kind, path, margin_reached=True):
    """`kind` at 0.5 x eq. (24) on `path` of `hard_paths`; re-derive with NumPy at which steps the
    interval was non-empty; every sample up to the first empty one must be within margin x the limits."""
    limits, gains, config = half_limits(), paper(), HARD_CONFIGS[kind]
    i = PATHS.index(path)
    m, log = jax.tree_util.tree_map(lambda x: x[i], hard_rollouts[kind])
    traj = jax.tree_util.tree_map(lambda x: np.asarray(x)[i], hard_paths)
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
def test_guarantee_holds_on_the_nominal_plant(nominal, hard_paths, hard_rollouts, kind):
    m_cont = jax.tree_util.tree_map(lambda x: x[PATHS.index("crossing")], hard_rollouts["JD+CFS"][0])
    assert max(float(m_cont.qd_ratio_max), float(m_cont.qdd_ratio_max)) > 1.0  # the paper's JD+CFS leaves them
    feasible, m = _check_guarantee(nominal, hard_paths, hard_rollouts, kind, "crossing")
    assert feasible.mean() > 0.9


def test_guarantee_fails_only_where_the_interval_is_empty(nominal, hard_paths, hard_rollouts):
    """On the Fig. 8 elbow line at 0.5 x eq. (24) the damping alone breaks the limits at some steps."""
    feasible, m = _check_guarantee(nominal, hard_paths, hard_rollouts, "constraint", "elbow")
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
    value = jax.jit(loss)  # one forward program for the check and the differences
    assert float(value(x)[1]) < 0.99  # the constraint scaled the spring
    grad = jax.jit(jax.grad(lambda x: loss(x)[0]))(x)
    h = 1e-5
    for i in range(3):
        e = jnp.zeros(3).at[i].set(h)
        fd = (float(value(x + e)[0]) - float(value(x - e)[0])) / (2 * h)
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
