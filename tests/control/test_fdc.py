"""The FDC step and rollout: SPD against a direct solve, Fig. 4 stability, saturation, batching,
gradients against finite differences, NRIC tracking, divergence containment, the NumPy peer."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.model import so3
from fdc_jax.model.chain import site_pose
from fdc_jax.model.terms import robot_terms
from fdc_jax.control.config import ControllerConfig, mode
from fdc_jax.control.gains import make_gains, paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.control.impedance import pose_error, stable_pd_acceleration
from fdc_jax.control.reshaping import saturate_spring_force
from fdc_jax.sim.rollout import simulate, simulate_jit
from fdc_jax.control.targets import TargetSample, Trajectory

_TOL_SOLVE = 1e-10  # relative, SPD closed form vs the 12x12 implicit system
_TOL_PEER = 1e-8  # [rad], library vs the NumPy + MuJoCo C peer after 400 steps
DT = 5e-4
HOME = np.deg2rad([0, 0, -90, 0, -90, 0.0])
LIMITS = paper_limits()


def line_trajectory(robot, q_start, q_end, T, dt=DT) -> Trajectory:
    """Task-space path through the FK of a joint-space quintic from q_start to q_end."""
    s = np.linspace(0, 1, T)
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    qs = jnp.asarray(q_start + (q_end - q_start) * s[:, None])
    p, R = jax.vmap(lambda q: site_pose(robot, q))(qs)
    v = jnp.gradient(p, dt, axis=0)
    Rn = jnp.concatenate([R[1:], R[-1:]])
    w = jax.vmap(lambda a, b: so3.log(b @ a.T))(R, Rn) / dt
    z = jnp.zeros_like(v)
    return Trajectory(t=jnp.arange(T) * dt, p=p, R=R, v=v, w=w, a=z, dw=z, q0=qs[0])


def regulation(robot, T, offset=(0.05, 0.05, 0.05)) -> Trajectory:
    p0, R0 = site_pose(robot, jnp.asarray(HOME))
    z = jnp.zeros((T, 3))
    return Trajectory(t=jnp.arange(T) * DT, p=jnp.tile(p0 + jnp.asarray(offset), (T, 1)),
                      R=jnp.tile(R0, (T, 1, 1)), v=z, w=z, a=z, dw=z, q0=jnp.asarray(HOME))


@pytest.fixture(scope="module")
def wrist_path(nominal):
    """300 steps from a bent wrist (q5 = -40 deg) to the wrist singularity q5 = 0."""
    return line_trajectory(nominal, HOME + np.deg2rad([0, 10, 0, 0, 50, 0]), HOME + np.deg2rad([0, 10, 0, 0, 90, 0]), 300)


def test_stable_pd_equals_direct_implicit_solve(nominal):
    """Eq. (12) equals solving eqs. (9)-(11) and (16) for (qddot, f_ie) jointly, at random states."""
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
        K, D = rng.uniform(1e2, 1e6, 6), rng.uniform(1e1, 1e4, 6)
        b = rng.uniform(0, 50)
        t = robot_terms(nominal, jnp.asarray(q), jnp.asarray(qd))
        target = TargetSample(p=t.p + rng.normal(0, 0.01, 3), R=so3.exp(jnp.asarray(rng.normal(0, 0.1, 3))) @ t.R,
                              v=jnp.asarray(rng.normal(0, 0.1, 3)), w=jnp.asarray(rng.normal(0, 0.1, 3)),
                              a=jnp.zeros(3), dw=jnp.zeros(3))
        e, edot = pose_error(target, t, jnp.asarray(qd))
        qdd, f = stable_pd_acceleration(t, jnp.asarray(qd), K * e, jnp.asarray(K), jnp.asarray(D), edot, b, DT)
        J, M, C, Jdq = (np.asarray(x) for x in (t.J, t.M, t.coriolis, t.Jdot_qdot))
        e, edot, pdot = np.asarray(e), np.asarray(edot), J @ qd
        # M qdd + C qd = J^T f - b (qd + dt qdd);  f = K e + D edot - dt K pdot - dt D (J qdd + Jdot qd)
        A = np.block([[M + DT * b * np.eye(6), -J.T], [DT * np.diag(D) @ J, np.eye(6)]])
        rhs = np.concatenate([-C - b * qd, K * e + D * edot - DT * K * pdot - DT * D * Jdq])
        x = np.linalg.solve(A, rhs)
        np.testing.assert_allclose(np.asarray(qdd), x[:6], rtol=_TOL_SOLVE, atol=_TOL_SOLVE * np.abs(x[:6]).max())
        np.testing.assert_allclose(np.asarray(f), x[6:], rtol=_TOL_SOLVE, atol=_TOL_SOLVE * np.abs(x[6:]).max())


def test_fig4_explicit_pd_diverges_spd_converges(nominal):
    """Fig. 4: K = kI, D = 10 dt K, 0.1 s regulation to a target 8.7 cm away."""
    traj = regulation(nominal, 200)
    res = {}
    for imp, k in [("explicit", 1e3), ("explicit", 1e4), ("spd", 1e3), ("spd", 1e6)]:
        g = make_gains(np.full(6, k), damping_ratio=10.0, b0=0.0, impedance=imp)
        cfg = ControllerConfig(impedance=imp, joint_damping=False, saturation="none")
        met, log = simulate_jit(nominal, g, traj, cfg, LIMITS)
        res[imp, k] = (bool(met.diverged), float(jnp.linalg.norm(log.e_pos[-1])))
    assert res["explicit", 1e3][0] and res["explicit", 1e4][0]
    assert not res["spd", 1e3][0] and not res["spd", 1e6][0]
    assert res["spd", 1e6][1] < 1e-6


@pytest.mark.parametrize("kind", ["continuous", "smooth", "paper"])
def test_saturated_spring_force_never_exceeds_f_cut(kind):
    rng = np.random.default_rng(1)
    K = jnp.asarray(1e6 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30]))
    es = jnp.asarray(rng.normal(0, 1, (500, 6)) * np.logspace(-7, -1, 500)[:, None])
    f, _ = jax.vmap(lambda e: saturate_spring_force(K * e, e, 100.0, kind))(es)
    assert float(jnp.linalg.norm(f, axis=1).max()) <= 100.0 * (1 + 1e-12)


def test_continuous_saturation_is_continuous_and_paper_form_jumps():
    """At ||Ke|| = f_cut the continuous form is continuous; eq. (18) as printed is not (anisotropic K)."""
    K = jnp.asarray(1e6 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30]))
    e = jnp.asarray([1e-4, 0, 0, 1e-3, 1e-3, 0])
    e = e * (100.0 / jnp.linalg.norm(K * e))  # on the switch
    below, above = e * (1 - 1e-9), e * (1 + 1e-9)
    cont = [saturate_spring_force(K * x, x, 100.0, "continuous")[0] for x in (below, above)]
    paper_ = [saturate_spring_force(K * x, x, 100.0, "paper")[0] for x in (below, above)]
    assert float(jnp.linalg.norm(cont[0] - cont[1])) < 1e-5
    assert float(jnp.linalg.norm(paper_[0] - paper_[1])) > 10.0


def test_vmap_over_gains_equals_loop_and_compiles_once(nominal, wrist_path):
    cfg = mode("JD+CFS")
    f_cuts = [50.0, 200.0, 1000.0]
    batch = [paper(f_cut=f) for f in f_cuts]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *batch)
    vm = jax.jit(jax.vmap(lambda g: simulate(nominal, g, wrist_path, cfg, LIMITS)[0]))(stacked)
    before = simulate_jit._cache_size()
    for i, g in enumerate(batch):
        m = simulate_jit(nominal, g, wrist_path, cfg, LIMITS)[0]
        np.testing.assert_allclose(float(m.qdd_ratio_max), float(vm.qdd_ratio_max[i]), rtol=1e-10)
        np.testing.assert_allclose(float(m.pos_err_mean_mm), float(vm.pos_err_mean_mm[i]), rtol=1e-10)
    assert simulate_jit._cache_size() - before <= 1  # one program for every gain value
    assert float(vm.pos_err_max_mm[0]) != float(vm.pos_err_max_mm[2])  # the gains did matter


def test_metrics_do_not_depend_on_decimation(nominal, wrist_path):
    cfg = mode("JD+CFS")
    m1 = simulate_jit(nominal, paper(), wrist_path, cfg, LIMITS, decimation=1)[0]
    m10 = simulate_jit(nominal, paper(), wrist_path, cfg, LIMITS, decimation=10)[0]
    for a, b in zip(m1, m10):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_gradients_match_finite_differences(nominal, wrist_path):
    """d/d(log f_cut, log b0, log a, log k) of a smooth rollout loss, 300 steps toward the wrist singularity."""
    cfg = mode("JD+CFS", saturation="smooth")
    base = paper(f_cut=300.0)

    def loss(theta):
        g = base.replace(f_cut=base.f_cut * jnp.exp(theta[0]), b0=base.b0 * jnp.exp(theta[1]),
                         a=base.a * jnp.exp(theta[2]), K=base.K * jnp.exp(theta[3]), D=base.D * jnp.exp(theta[3]))
        m = simulate(nominal, g, wrist_path, cfg, LIMITS, decimation=10, checkpoint=True)[0]
        return m.pos_err_rms_mm + 10.0 * m.qdd_violation + m.rot_err_rms_deg

    theta = jnp.zeros(4)
    grad = jax.jit(jax.grad(loss))(theta)
    f = jax.jit(loss)
    h = 1e-5
    fd = np.array([(f(theta.at[i].set(h)) - f(theta.at[i].set(-h))) / (2 * h) for i in range(4)])
    assert np.all(np.isfinite(np.asarray(grad)))
    assert np.abs(fd).max() > 1e-6  # the loss does depend on the gains
    np.testing.assert_allclose(np.asarray(grad), fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())


def test_nric_real_plant_follows_nominal(nominal, real, wrist_path):
    """With NRIC (eq. 25 gains) the real plant (other inertias, friction, armature, 1 kg payload) tracks q_n."""
    cfg = mode("JD+CFS", nric=True)
    met, log = simulate_jit(nominal, paper(), wrist_path, cfg, LIMITS, real=real)
    e_nr = np.abs(np.asarray(log.q - log.q_n)).max()
    assert not bool(met.diverged)
    assert e_nr < np.deg2rad(0.5), e_nr
    moved = np.abs(np.asarray(log.q_n[-1] - log.q_n[0])).max()
    assert moved > np.deg2rad(10)  # a real motion, not a standstill


def test_divergence_is_contained_per_member(nominal):
    """Explicit PD at high gain diverges; its batch neighbours match their solo runs exactly."""
    traj = regulation(nominal, 200)
    cfg = ControllerConfig(impedance="explicit", joint_damping=False, saturation="none")
    ks = [100.0, 1e5, 300.0]
    batch = [make_gains(np.full(6, k), damping_ratio=10.0, b0=0.0, impedance="explicit") for k in ks]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *batch)
    vm = jax.jit(jax.vmap(lambda g: simulate(nominal, g, traj, cfg, LIMITS)[0]))(stacked)
    assert [bool(d) for d in vm.diverged] == [False, True, False]
    assert np.isfinite(float(vm.pos_err_max_mm[1]))  # reported up to the divergence, not NaN
    for i in (0, 2):
        solo = simulate_jit(nominal, batch[i], traj, cfg, LIMITS)[0]
        for a, b in zip(solo, jax.tree_util.tree_map(lambda x: x[i], vm)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, equal_nan=True)


@pytest.mark.parametrize("saturation", ["paper", "continuous"])
def test_matches_numpy_mujoco_peer(nominal, wrist_path, saturation):
    """The jitted step and the independent NumPy + MuJoCo C loop agree on the same inputs."""
    from fdc_jax.sim import numpy_peer as peer_numpy
    g = paper(f_cut=300.0)
    cfg = mode("JD+CFS", saturation=saturation)
    _, log = simulate_jit(nominal, g, wrist_path, cfg, LIMITS)
    ref = peer_numpy.peer_rollout(np.asarray(wrist_path.q0), np.asarray(wrist_path.p), np.asarray(wrist_path.R),
                                  np.asarray(wrist_path.v), np.asarray(wrist_path.w), np.asarray(g.K),
                                  np.asarray(g.D), 50.0, 1 / 25, 300.0, saturation=saturation)
    np.testing.assert_allclose(np.asarray(log.q), ref["q"], atol=_TOL_PEER)
    np.testing.assert_allclose(np.asarray(log.qdd), ref["qdd"], atol=1e3 * _TOL_PEER, rtol=1e-6)


def test_gain_validation_names_the_field():
    with pytest.raises(ValueError, match="'K'.*shape"):
        make_gains(np.ones(5), damping_ratio=30)
    with pytest.raises(ValueError, match="'f_cut'.*> 0"):
        make_gains(np.ones(6), damping_ratio=30, f_cut=0.0)
    with pytest.raises(ValueError, match="'b0'.*finite"):
        make_gains(np.ones(6), damping_ratio=30, b0=float("nan"))
    with pytest.raises(ValueError, match="D > "):
        make_gains(np.ones(6) * 1e6, D=np.ones(6) * 100.0)
    with pytest.raises(ValueError, match="dt"):
        make_gains(np.ones(6), damping_ratio=30, dt=-1.0)
    with pytest.raises(ValueError, match="unknown mode"):
        mode("fast")
    with pytest.raises(ValueError, match="unknown saturation"):
        ControllerConfig(saturation="hard")


def test_paper_defaults():
    g = paper()
    np.testing.assert_allclose(np.asarray(g.K), 1e6 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30]))
    np.testing.assert_allclose(np.asarray(g.D), 30 * DT * np.asarray(g.K))
    assert float(g.b0) == 50.0 and float(g.a) == pytest.approx(0.04)
    np.testing.assert_allclose(np.asarray(g.Ka), [400, 400, 400, 400, 600, 600])
    np.testing.assert_allclose(np.rad2deg(np.asarray(LIMITS.qd_max)), [159, 159, 159, 159, 179, 179])
