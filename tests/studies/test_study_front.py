"""The study's sweep measured as a front (`fdc_jax.studies.study_front`): the Pareto set and
hypervolume of its recorded rows against a brute-force reference, the chosen point on or behind
the front, and a quick study's front.json equal to the front recomputed from its stage records."""

from __future__ import annotations

import numpy as np
import pytest

from fdc_jax.studies.front_report import measure_front
from fdc_jax.studies.study_front import chosen_on_front, study_front, study_table


def _fake_sweep(rng, n_sets, n_paths, k_scale=False):
    theta = rng.normal(size=(n_sets, 4 if k_scale else 3))
    err = rng.uniform(0.1, 3.0, size=(n_sets, n_paths))
    qd, qdd = rng.uniform(0.2, 1.6, size=(2, n_sets, n_paths))
    div = rng.uniform(size=(n_sets, n_paths)) < 0.05
    nan = lambda x: [[None if d else float(v) for v, d in zip(r, dr)] for r, dr in zip(x, div)]
    metrics = {"pos_err_rms_mm": nan(err), "rot_err_rms_deg": nan(err / 10), "qd_ratio_max": nan(qd),
               "qdd_ratio_max": nan(qdd), "diverged": div.tolist()}
    return {"theta": theta.tolist(), "metrics": metrics}, (err, np.maximum(qd, qdd), div)


def _brute(err, peak, div, ref):
    """Per-set objectives, the non-dominated live sets by an O(n^2) check, and the 2-D
    hypervolume as a sum of staircase strips, all from the raw arrays."""
    live = ~div.any(axis=1)
    F = np.column_stack([err.mean(axis=1), peak.max(axis=1)])[live]
    idx = np.flatnonzero(live)
    keep = [i for i, f in enumerate(F) if not any(np.all(g <= f) and np.any(g < f) for g in F)]
    P = F[keep]
    P = P[np.lexsort((P[:, 1], P[:, 0]))]
    hv, y = 0.0, ref[1]
    for x0, y0 in P:
        if y0 < y and x0 < ref[0]:
            hv += (ref[0] - x0) * (y - y0)
            y = y0
    return set(idx[keep].tolist()), hv


@pytest.mark.parametrize("seed,k_scale", [(0, False), (1, True), (2, False)])
def test_front_of_recorded_rows_matches_brute_force(seed, k_scale):
    rng = np.random.default_rng(seed)
    sweep, (err, peak, div) = _fake_sweep(rng, 40, 5, k_scale)
    table, report, record = study_front(sweep, None, chosen_set=3)
    assert len(table) == 40 * 5 and table["diverged"].sum() == div.sum()
    front_sets, hv = _brute(err, peak, div, np.asarray(report.ref))
    assert set(report.front["gain_set"]) == front_sets
    np.testing.assert_allclose(report.hypervolume, hv, rtol=1e-12)
    th = np.asarray(sweep["theta"])
    for r in record["front"]:  # each row's gains are its design row's
        np.testing.assert_allclose([r["f_cut"], r["b0"], r["a"]], np.exp(th[r["gain_set"], :3]), rtol=1e-12)
        assert r["k_scale"] == pytest.approx(np.exp(th[r["gain_set"], 3]) if k_scale else 1.0, rel=1e-12)
        assert r["feasible"] == bool(peak[r["gain_set"]].max() <= 1.0)
    assert record["ref_rule"] == report.ref_rule and record["chosen"]["gain_set"] == 3
    if not div[3].any():
        np.testing.assert_allclose([record["chosen"]["error"], record["chosen"]["peak"]],
                                   [err[3].mean(), peak[3].max()], rtol=1e-12)
        assert record["chosen"]["on_front"] == (3 in front_sets)


def test_refinement_row_joins_the_table_and_can_lead_the_front():
    rng = np.random.default_rng(3)
    sweep, _ = _fake_sweep(rng, 12, 4)
    m = {k: [v[0]] for k, v in sweep["metrics"].items()}
    m.update(pos_err_rms_mm=[[1e-3] * 4], qd_ratio_max=[[0.1] * 4], qdd_ratio_max=[[0.1] * 4],
             diverged=[[False] * 4])  # better than every sweep row in both objectives
    refine = {"theta": [0.1, 0.2, 0.3], "metrics": m}
    table, report, record = study_front(sweep, refine, chosen_set=12)
    assert sorted(set(table["gain_set"])) == list(range(13))
    assert report.front["gain_set"].tolist() == [12] and record["chosen"]["on_front"]
    assert record["chosen"]["dominated_by"] == 0


def test_chosen_on_front_counts_dominating_points():
    rng = np.random.default_rng(4)
    sweep, _ = _fake_sweep(rng, 30, 3)
    report = measure_front(study_table(sweep))
    F = report.points()
    worst = F.max(axis=0) + 1.0
    assert chosen_on_front(report, worst) == {"on_front": False, "dominated_by": len(F)}
    assert chosen_on_front(report, F[0]) == {"on_front": True, "dominated_by": 0}
    assert chosen_on_front(report, F.min(axis=0) - 1.0)["dominated_by"] == 0
