"""The front comparison's pieces on an analytic problem (fast): every sampler starts at the paper's
gains and keeps to its budget, the judge evaluates each point once, the pooled reference, curves,
intervals and time ratios (our refiner: test_front_refine.py); on the Indy7 (slow): the forward-mode gradient against central
differences and the batched objectives against one rollout."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.studies import compare_fronts as cf
from fdc_jax.studies.hypervolume import hypervolume
from fdc_jax.studies.pareto import nondominated


def _fake_terms(theta, trajs):
    """err = 10 + |x - 1|^2 + path offset, peak = exp(log f_cut - log 300) x path factor; f_cut buys error."""
    x = jnp.stack([theta[k] for k in cf.BOX], axis=1)  # (B, 4)
    err = 10 + jnp.sum((x - jnp.log(jnp.array([1.0, 3000.0, 50.0, 0.04]))) ** 2, axis=1)
    peak = jnp.exp(theta["f_cut"] - jnp.log(300.0)) * (1 + 0.1 * jnp.sum((x[:, 2:] - jnp.log(jnp.array([50.0, 0.04]))) ** 2, 1))
    err = err[:, None] + trajs[None, :]
    peak = peak[:, None] * (1 + 0.1 * trajs[None, :])
    return err, peak, jnp.broadcast_to(theta["b0"][:, None] > jnp.log(250.0), err.shape)


def _fake_eval(theta, trajs):
    return tuple(np.asarray(v) for v in _fake_terms(theta, trajs))


def _fake_scalar(theta, w, ideal, span, rho, trajs):
    e, p, _ = _fake_terms({k: v[None] for k, v in theta.items()}, trajs)
    f = jnp.array([e.mean(), p.max()])
    z = (f - ideal) / span
    return w * z[0] + (1 - w) * z[1] + rho * jax.nn.relu(f[1] - 1.0) / span[1]


def _bench(batch=8):
    lo, hi = (np.log([cf.BOX[k][i] for k in cf.BOX]) for i in (0, 1))

    def grad(theta, w, ideal, span, rho, trajs):
        one = lambda th, ww: (_fake_scalar(th, ww, ideal, span, rho, trajs),
                              jax.grad(_fake_scalar)(th, ww, ideal, span, rho, trajs))
        return jax.vmap(one)(theta, w)
    return cf.FrontBench(None, None, tuple(cf.BOX), lo, hi, batch, _fake_eval, jax.jit(grad))


PATHS = jnp.array([0.0, 0.5, 1.0])


def test_objectives_pad_and_divergence():
    b = _bench()
    u = np.random.default_rng(0).random((11, 4))  # not a multiple of the batch
    F = b.objectives(u, PATHS)
    e, p, d = _fake_eval(b.theta(u), PATHS)
    ok = ~d.any(1)
    np.testing.assert_allclose(F[ok], np.stack([e.mean(1), p.max(1)], 1)[ok])
    assert np.isnan(F[~ok]).all() and (~ok).any()
    np.testing.assert_allclose(b.gains(b.unit(cf.PAPER))[0]["f_cut"], 300.0)


@pytest.mark.parametrize("run", [lambda b: cf.run_optuna(b, PATHS, 40, 0, "nsga2"),
                                 lambda b: cf.run_optuna(b, PATHS, 40, 1, "motpe"),
                                 lambda b: cf.run_pymoo(b, PATHS, 40, 2)], ids=["nsga2", "motpe", "pymoo"])
def test_samplers_start_at_the_paper_and_keep_the_budget(run):
    pytest.importorskip("optuna")
    pytest.importorskip("pymoo")
    b = _bench()
    tr = run(b)
    np.testing.assert_allclose(tr.u[0], b.unit(cf.PAPER), atol=1e-12)
    assert len(tr.u) == 40 and np.array_equal(tr.evals, np.arange(1, 41))
    assert np.all(np.diff(tr.seconds) >= 0)
    np.testing.assert_allclose(tr.F, b.objectives(tr.u, PATHS))  # each trial's values are its own


def test_judge_curve_interval():
    b = _bench()
    calls = []
    j = cf.Judge(b, PATHS)
    orig = b.objectives
    object.__setattr__(b, "objectives", lambda u, t: calls.append(len(u)) or orig(u, t))
    u = np.random.default_rng(1).random((5, 4))
    np.testing.assert_allclose(j(u), j(np.vstack([u, u]))[:5])
    assert calls == [5]  # the second call found every point cached
    tr = cf.run_optuna(_bench(), PATHS, 48, 0, "nsga2")
    j.reference = cf.feasible_front(j(np.random.default_rng(2).random((64, 4))))
    rows = cf.judged_curve(tr, j, 16, ref=np.array([60.0, 1.0]), scale=np.ones(2))
    assert [r["trials"] for r in rows] == [16, 32, 48]
    hv = [r["hypervolume"] for r in rows]  # held-out = training paths here: the front only improves
    assert np.all(np.diff(hv) >= -1e-12)
    assert hv[-1] == pytest.approx(hypervolume(cf.feasible_front(tr.F), [60.0, 1.0]))
    assert cf.time_to(rows, hv[1]) == rows[1]["seconds"] or hv[0] >= hv[1]
    assert cf.time_to(rows, hv[-1] + 1) == float("inf")
    m, lo, hi = cf.interval([1.0, 2.0, 3.0])
    assert m == 2.0 and hi - m == pytest.approx(4.302652729911275 / np.sqrt(3))


@pytest.mark.slow
def test_indy7_gradient_and_objectives():
    """Forward-mode gradient of the weighted sum against central differences (smooth saturation),
    and the batched judged objectives against one un-batched rollout."""
    from fdc_jax.sim.metrics import peak_ratio
    from fdc_jax.sim.trajectories import random_singular
    with jax.enable_x64(True):
        b = cf.make_bench(0.3, 0.0005, 4)
        paths = jax.tree_util.tree_map(jnp.asarray, random_singular(3, 2, duration=0.3))
        u = np.vstack([b.unit(cf.PAPER), np.full(4, 0.4), np.full(4, 0.6), np.full(4, 0.3)])
        F = b.objectives(u, paths)
        one = {k: v[1] for k, v in b.theta(u).items()}
        m = b.problem.metrics(one, paths, control=b.judged, limits=b.problem.control_limits, checkpoint=False)
        np.testing.assert_allclose(F[1], [np.mean(m.pos_err_rms_mm), np.max(peak_ratio(m.qd_ratio_max, m.qdd_ratio_max))],
                                   rtol=1e-12)
        th = b.theta(u[:1])
        w, ideal, span, rho = jnp.array([0.5]), jnp.array([5.0, 0.5]), jnp.array([10.0, 1.0]), jnp.asarray(3.0)
        _, g = b._grad(th, w, ideal, span, rho, paths)
        h = 1e-5
        for k in ("f_cut", "a"):
            f = lambda d: float(b._grad({**th, k: th[k] + d}, w, ideal, span, rho, paths)[0][0])
            assert float(g[k][0]) == pytest.approx((f(h) - f(-h)) / (2 * h), rel=1e-3, abs=1e-6)
