"""The frontier of a per-gain-set summary: the Pareto mask against its definition, the front, the
set nearest a point, the headline figures, and the chart."""

from __future__ import annotations

import numpy as np
import pandas as pd

from fdc_jax.studies.frontier import ERROR, PEAK, front, headline, nearest, pareto_front, plot
from testlib import assert_drawn


def _summary(n=300, seed=0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    f_cut, b0, a = np.exp(rng.uniform(np.log(10), np.log(3000), n)), rng.uniform(0, 200, n), rng.uniform(0.005, 0.2, n)
    err = 30.0 / np.log(f_cut) + 0.01 * b0 + rng.normal(0, 0.2, n)  # f_cut buys accuracy
    qdd = f_cut / 300.0 * (0.05 / a) ** 0.5  # and costs peaks; a wide damping peak lowers them
    div = np.zeros(n, int)
    div[:3] = 1
    return pd.DataFrame({"gain_set": np.arange(n), "n_rows": 4, "n_diverged": div, "f_cut": f_cut, "b0": b0, "a": a,
                         ERROR: err, "qd_ratio_max_max": 0.5 * qdd, "qdd_ratio_max_max": qdd,
                         "feasible": (div == 0) & (qdd <= 1)})


def test_pareto_mask_is_the_definition():
    for seed in range(3):
        x, y = np.random.default_rng(seed).random((2, 150))
        x[:5] = x[5]  # ties
        dominated = [np.any((x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i]))) for i in range(len(x))]
        mask = pareto_front(x, y)
        assert not np.any(mask & np.array(dominated))
        assert np.all(mask | np.array(dominated) | np.isin(np.arange(len(x)), np.arange(6)))


def test_front_headline_and_nearest():
    s = _summary()
    f = front(s)
    assert (f["n_diverged"] == 0).all() and f[ERROR].is_monotonic_increasing
    assert np.all(np.diff(f[PEAK].to_numpy()) < 0)  # along the front, less error costs a higher peak
    near = nearest(s, {"f_cut": 300.0, "b0": 50.0, "a": 0.04})
    d = (np.log(s.f_cut / 300) / np.ptp(np.log(s.f_cut))) ** 2 + ((s.b0 - 50) / np.ptp(s.b0)) ** 2 \
        + (np.log(s.a / 0.04) / np.ptp(np.log(s.a))) ** 2
    assert near["gain_set"] == s.gain_set[int(np.argmin(d))]
    h = headline(s, {"f_cut": 300.0, "b0": 50.0, "a": 0.04})
    assert h["gain_sets"] == 300 and h["sets_with_a_diverged_path"] == 3 and h["front_size"] == len(f)
    assert h["feasible_sets"] == int(s.feasible.sum())
    feas = s[s.feasible]
    assert np.isclose(h["most_accurate_feasible"]["err_mm"], feas[ERROR].min())
    assert h["spearman"][f"f_cut_vs_{ERROR}"] < -0.8 and h["spearman"][f"a_vs_{PEAK}"] < 0


def test_plot(tmp_path):
    """The chart's data are the summary's: every set at (error, worst peak) coloured by f_cut, the
    front as a step line, the limit at 1, the star at the nearest set; and the PNG shows them."""
    s = _summary()
    near = nearest(s, {"f_cut": 300.0, "b0": 50.0, "a": 0.04})
    fig = plot(s, near, "t")
    assert len(fig.axes) == 2  # the scatter and its colour bar
    ax = fig.axes[0]
    peak = np.maximum(s["qd_ratio_max_max"], s["qdd_ratio_max_max"]).to_numpy()
    sets, star = ax.collections[0], ax.collections[1]
    np.testing.assert_allclose(sets.get_offsets(), np.c_[s[ERROR], peak])
    np.testing.assert_allclose(sets.get_array(), s["f_cut"])
    np.testing.assert_allclose(star.get_offsets(), [[near[ERROR], max(near["qd_ratio_max_max"], near["qdd_ratio_max_max"])]])
    f = front(s)
    step = next(line for line in ax.lines if "Pareto front" in line.get_label())
    np.testing.assert_allclose(step.get_xdata(), f[ERROR])
    np.testing.assert_allclose(step.get_ydata(), f[PEAK])
    assert any(np.all(np.asarray(line.get_ydata()) == 1.0) for line in ax.lines)  # eq. (3)
    fig.savefig(tmp_path / "f.png")
    assert_drawn(tmp_path / "f.png")
