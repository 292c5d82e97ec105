"""Our refiner of the front comparison on the analytic problem of test_compare_fronts (fast): the
batched gradient step lowers each point's own penalised scalarisation in one vmapped call, its wall
time is charged as evaluations, the run keeps its budget from the paper's gains, local children stay
near the front's parents; and the judging around it: the pooled reference dominates every judged
front, and the time ratios bound a contestant that never reaches the level."""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from fdc_jax.studies import compare_fronts as cf
from fdc_jax.studies import front_refine as fr
from fdc_jax.studies.pareto import dominates

from test_compare_fronts import PATHS, _bench, _fake_eval as _eval, _fake_scalar


def _scalar(b, u, w, ideal, span, rho):
    th = b.theta(u[None])
    return float(_fake_scalar({k: v[0] for k, v in th.items()}, w, ideal, span, rho, PATHS))


def test_batched_gradient_step_lowers_each_points_own_scalarisation():
    b = _bench()
    calls = []
    grad = b._grad
    b = dataclasses.replace(b, _grad=lambda th, *a: calls.append(len(th["f_cut"])) or grad(th, *a))
    rng = np.random.default_rng(3)
    u = np.clip(b.unit(cf.PAPER) + 0.2 * rng.standard_normal((5, 4)), 0.05, 0.95)
    F = b.objectives(u, PATHS)
    assert (F[:, 1] > 1).any() and (F[:, 1] < 1).any()  # both sides of the limit
    rho = 10.0
    new = fr.gradient_step(b, u, F, 1e-3, rho, PATHS)
    assert calls == [5]  # every point in one call
    order = np.argsort(F[:, 0])  # the step's weights: 0.9 .. 0.1 along the front sorted by error
    w = np.linspace(0.9, 0.1, 5)
    ideal, span = F.min(0), np.ptp(F, axis=0)
    for i, j in enumerate(order):
        before, after = (_scalar(b, x, w[i], ideal, span, rho) for x in (u[j], new[i]))
        assert after < before
        np.testing.assert_allclose(np.linalg.norm(new[i] - u[j]), 1e-3, rtol=1e-9)  # a step of the radius
    far = fr.gradient_step(b, u, F, 0.05, 1e3, PATHS)  # a heavy penalty: out of the limits, the peak falls
    G = b.objectives(far, PATHS)
    out = F[order, 1] > 1
    assert np.all(G[out, 1] < F[order][out, 1])


def test_sweep_local_starts_at_the_paper_keeps_the_budget_and_samples_near_the_front():
    b = _bench()
    with pytest.raises(ValueError, match="r1"):
        fr.run_sweep_local(b, PATHS, 64, 0, 16, r0=0.1, r1=0.2)
    tr = fr.run_sweep_local(b, PATHS, 70, 0, 16, r0=0.1, r1=0.02)
    np.testing.assert_allclose(tr.u[0], b.unit(cf.PAPER), atol=1e-12)
    assert len(tr.u) == 70 and np.array_equal(tr.evals, np.arange(1, 71))  # the last round cut to what is left
    np.testing.assert_allclose(tr.u[:16], cf.sobol_with_paper(b, 16, 0))
    np.testing.assert_allclose(tr.F, b.objectives(tr.u, PATHS))
    r = fr.radii(0.1, 0.02, 7)  # the planned rounds: ceil((70 - 16) / 8)
    np.testing.assert_allclose(r[[0, -1]], [0.1, 0.02])
    np.testing.assert_allclose(r[1:] / r[:-1], r[1] / r[0])
    for k, s in enumerate(range(16, 70, 8)):  # batch 8: each round's children lie near that round's parents
        P = tr.u[fr.parents(tr.F[:s], 8, 0.0)]
        kids = tr.u[s:s + 8]
        near = np.abs(kids[:, None] - P[None]).max(-1).min(-1)
        assert np.all(near <= 5 * r[k] + 1e-12)


def test_front_children_fill_between_neighbours_and_a_run_takes_its_own_call_size():
    rng = np.random.default_rng(0)
    P = np.array([[0.1, 0.1, 0.5, 0.5], [0.3, 0.2, 0.5, 0.5], [0.6, 0.4, 0.5, 0.5]])
    kids = fr.front_children(P, 2001, 1e-6, rng)
    assert kids.shape == (2001, 4) and np.all((kids >= 0) & (kids <= 1))
    gauss, line = kids[:1001], kids[1001:]  # half around the parents, half between neighbours
    assert np.abs(gauss[:, None] - P[None]).max(-1).min(-1).max() < 1e-5
    seg = [(P[i], P[i + 1]) for i in range(2)]
    dist = lambda x, a, b: np.linalg.norm(a + np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1) * (b - a) - x)
    assert max(min(dist(x, a, b) for a, b in seg) for x in line) < 1e-5  # on the segments, not off them
    assert np.abs(line[:, None] - P[None]).max(-1).min(-1).max() > 0.05  # and inside them, away from the ends
    np.testing.assert_allclose(fr.front_children(P[:1], 5, 0.0, rng), np.repeat(P[:1], 5, 0))  # one parent: gauss
    b = _bench(batch=8)
    sizes = []
    b = dataclasses.replace(b, _eval=lambda th, tr: sizes.append(len(th["f_cut"])) or _eval(th, tr))
    tr = fr.run_sweep_local(b, PATHS, 40, 0, 8, r0=0.1, r1=0.02, batch=4, operator="front")
    assert len(tr.u) == 40 and set(sizes) == {4}  # every call of 4 trials, not the bench's 8
    with pytest.raises(ValueError, match="operator"):
        fr.run_sweep_local(b, PATHS, 40, 0, 8, r0=0.1, r1=0.02, operator="nsga")
    with pytest.raises(ValueError, match="batch"):
        fr.run_sweep_local(b, PATHS, 40, 0, 8, r0=0.1, r1=0.02, batch=4, grad_every=2)


def test_parents_spread_along_the_feasible_front_or_least_peak():
    F = np.array([[5.0, 0.9], [4.0, 0.95], [3.0, 0.99], [6.0, 0.5], [7.0, 0.4], [8.0, 2.0], [2.0, 1.5], [np.nan, 0.1]])
    assert set(fr.parents(F, 10, 0.0)) == {0, 1, 2, 3, 4}  # the feasible front, nothing dominated among them
    assert list(fr.parents(F, 2, 0.0)) == [2, 4]  # both ends of it
    assert 2 not in fr.parents(F, 10, 0.05) and 1 not in fr.parents(F, 10, 0.08)  # margin: peak <= 1 - margin
    G = np.array([[1.0, 3.0], [2.0, 1.2], [3.0, 5.0], [np.nan, 0.1]])
    assert list(fr.parents(G, 2, 0.0)) == [1, 0]  # none feasible: least peak first


def test_a_gradient_step_is_charged_its_wall_time():
    b = _bench()
    grad = b._grad
    pause = 0.2

    def slow(*a):
        time.sleep(pause)
        return grad(*a)
    fr.gradient_step(b, np.full((8, 4), 0.5), np.arange(16.0).reshape(8, 2), 0.01, 1.0, PATHS)  # compiled
    b = dataclasses.replace(b, _grad=slow)
    tr = fr.run_sweep_local(b, PATHS, 48, 0, 16, r0=0.1, r1=0.02, grad_every=1)
    per_eval = tr.seconds[15] / 16  # the price the run learnt from its sweep
    jump = tr.evals[16] - tr.evals[15] - 1  # the step's charge, before its first point's own evaluation
    assert pause / per_eval <= jump <= (pause + 2.0) / per_eval  # 2 s: room for a loaded machine
    assert tr.evals[-1] <= 48 + jump + 8  # ended above budget by at most the step and its points


def test_pooled_reference_dominates_every_judged_front():
    b = _bench()
    judge = cf.Judge(b, PATHS + 0.3)  # held-out paths unlike the training ones
    runs = [fr.run_sweep_local(b, PATHS, 48, 1, 16, r0=0.1, r1=0.02), cf.run_optuna(b, PATHS, 48, 0, "nsga2")]
    dense = judge(np.random.default_rng(5).random((64, 4)))
    cf.judge_all(runs, judge, 16)
    Z = cf.pooled_reference(judge, dense)
    assert np.all(Z[:, 1] <= 1) and not any(dominates(z, y) for z in Z for y in Z)
    ref = np.array([Z[:, 0].max() + 1.0, 1.0])
    from fdc_jax.studies.hypervolume import hypervolume
    for tr in runs:
        for i in cf.checkpoints(tr, 16):
            H = cf.feasible_front(judge(cf.training_front(tr, i)))
            assert all(any(np.all(z <= h) for z in Z) for h in H)
            assert hypervolume(H, ref) <= hypervolume(Z, ref) + 1e-12 if len(H) else True
    assert len(cf.feasible_front(dense)) == 0 or hypervolume(cf.feasible_front(dense), ref) <= hypervolume(Z, ref)
    rows, info = cf.judge_runs({("a", 0): runs[0], ("b", 0): runs[1]}, judge, dense, 16)
    np.testing.assert_allclose(info["pooled"]["front"], Z)
    assert max(r["hv_ratio"] for r in rows) <= 1 + 1e-12 and len(rows) == 2 * 3
    assert info["reference_point"][1] == 1.0 and info["reference_point"][0] > Z[:, 0].max()


def test_time_ratios_bound_a_contestant_that_never_reaches_the_level():
    rows = []
    for seed, theirs in ((0, [(4.0, 0.5), (10.0, 0.9)]), (1, [(4.0, 0.5), (8.0, 0.995)])):
        for k, (s, h) in enumerate([(1.0, 0.7), (2.0, 0.995)]):
            rows.append({"contestant": "ours", "seed": seed, "checkpoint": k, "seconds": s, "hv_ratio": h})
        for k, (s, h) in enumerate(theirs):
            rows.append({"contestant": "nsga2", "seed": seed, "checkpoint": k, "seconds": s, "hv_ratio": h})
    r0, r1 = cf.time_ratios(pd.DataFrame(rows), 0.99, "ours", ["nsga2"])
    assert r0["ours_seconds"] == 2.0 and not r0["nsga2_reaches_goal"] and r0["ours_over_nsga2"] == 0.0
    assert r0["ours_over_nsga2_bound"] == pytest.approx(0.2)
    assert r1["nsga2_reaches_goal"] and r1["ours_over_nsga2"] == r1["ours_over_nsga2_bound"] == pytest.approx(0.25)
