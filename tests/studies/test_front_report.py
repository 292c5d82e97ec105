"""measure_front on a sweep's rows and on their summary: the front against the definition, the
reference point's rule, feasible and infeasible sets told apart, IGD+, the chart."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from fdc_jax.studies.front_report import measure_front, parse_objectives, plot_front
from fdc_jax.studies.hypervolume import hypervolume


def _rows(n_sets=60, n_paths=3, seed=0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    f_cut = np.exp(rng.uniform(np.log(10), np.log(3000), n_sets))
    a = rng.uniform(0.005, 0.2, n_sets)
    g = np.repeat(np.arange(n_sets), n_paths)
    err = 30.0 / np.log(f_cut[g]) + rng.normal(0, 0.3, len(g))
    qdd = f_cut[g] / 300.0 * (0.05 / a[g]) ** 0.5 * rng.uniform(0.8, 1.2, len(g))
    div = np.zeros(len(g), bool)
    div[[4, 10]] = True  # gain sets 1 and 3 have a diverged path
    return pd.DataFrame({"row_id": np.arange(len(g)), "gain_set": g, "f_cut": f_cut[g], "b0": 50.0, "a": a[g],
                         "diverged": div, "pos_err_rms_mm": err, "qd_ratio_max": 0.5 * qdd, "qdd_ratio_max": qdd,
                         "time_outside_s": np.maximum(qdd - 1, 0), "governed_time_s": 0.1 * qdd})


def test_front_of_rows_is_the_definition():
    rows = _rows()
    rep = measure_front(rows)
    assert rep.objectives == ("error", "peak") and rep.n_sets == 60 and rep.n_diverged_sets == 2
    # independent: per-set means and maxima, then the O(n^2) front
    ok = rows.groupby("gain_set").filter(lambda d: not d.diverged.any())
    s = ok.groupby("gain_set").agg(e=("pos_err_rms_mm", "mean"), q=("qdd_ratio_max", "max"))
    F = s.to_numpy()
    nd = [i for i in range(len(F)) if not np.any(np.all(F <= F[i], 1) & np.any(F < F[i], 1))]
    assert set(rep.front["gain_set"]) == set(s.index[nd])
    np.testing.assert_allclose(rep.points(), F[nd][np.argsort(F[nd][:, 0])], rtol=1e-12)
    assert rep.front["feasible"].tolist() == (F[nd][np.argsort(F[nd][:, 0])][:, 1] <= 1).tolist()
    ideal, nadir = F[nd].min(0), F[nd].max(0)
    np.testing.assert_allclose(rep.ref, nadir + 0.1 * (nadir - ideal), rtol=1e-12)
    assert rep.hypervolume == pytest.approx(hypervolume(F, rep.ref), rel=1e-12)
    feas = F[:, 1] <= 1
    assert rep.hypervolume_feasible == pytest.approx(hypervolume(F[feas], rep.ref), rel=1e-12)
    assert 0 < rep.hypervolume_feasible < rep.hypervolume
    assert measure_front(rows, ref=rep.ref).hypervolume == pytest.approx(rep.hypervolume)
    d = json.loads(json.dumps(rep.to_dict()))
    assert d["front_size"] == len(rep.front) and d["ref_rule"].startswith("nadir") and "f_cut" in d["front"][0]


def test_three_objectives_igd_and_chart(tmp_path):
    rows = _rows(seed=1)
    rep = measure_front(rows, "error,peak,governed", ref=[40, 50, 5])
    assert rep.ref_rule == "given" and rep.columns[2] == "governed_time_s_mean"
    assert measure_front(rows, "error,peak,governed", ref=[40, 50, 5],
                         reference_front=rep.points()).igd_plus == 0.0
    half = measure_front(rows.iloc[: len(rows) // 2], "error,peak,governed", [40, 50, 5], rep.points())
    assert half.igd_plus > 0 and half.hypervolume <= rep.hypervolume
    plot_front(rows, rep).savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_bad_input():
    with pytest.raises(ValueError, match="objectives"):
        parse_objectives("error,nope")
    with pytest.raises(ValueError, match="objectives"):
        parse_objectives("error")
    with pytest.raises(ValueError, match="governed"):
        measure_front(_rows().drop(columns="governed_time_s"), "error,governed")
    with pytest.raises(ValueError, match="ref must be 2"):
        measure_front(_rows(), ref=[1, 2, 3])
