"""Recommended gains: the paper's without limits; for given limits the acceleration governor and
the tuned (f_cut, b0, a) of the nearest limit scale, validated like any gains."""

import numpy as np
import pytest

from fdc_jax.control.gains import paper
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG, make_limits
from fdc_jax.studies.recommended import TUNED, limit_scale, recommendation, recommended_gains


def _limits(scale):
    return {"qd_max_deg": [scale * x for x in PAPER_QD_MAX_DEG], "qdd_max_deg": [scale * x for x in PAPER_QDD_MAX_DEG]}


def test_without_limits_the_paper():
    g, p = recommended_gains(), paper()
    for k in ("K", "D", "b0", "a", "f_cut"):
        np.testing.assert_array_equal(np.asarray(getattr(g, k)), np.asarray(getattr(p, k)))
    assert recommendation().config.saturation == "continuous"
    assert recommendation().config.governor == "none"  # the paper's controller as printed


@pytest.mark.parametrize("row", range(len(TUNED)))
def test_tuned_rows_are_returned_at_their_scale(row):
    s, f_cut, b0, a = TUNED[row]
    rec = recommendation(_limits(s))
    assert rec.scale == pytest.approx(s)
    assert rec.config.governor == "clip" and 0 < rec.config.margin < 1
    assert rec.controller == {"mode": "JD+CFS", "saturation": rec.config.saturation, "governor": "clip",
                              "margin": rec.config.margin}
    assert (float(rec.gains.f_cut), float(rec.gains.b0), float(rec.gains.a)) == pytest.approx((f_cut, b0, a))


def test_tightest_joint_sets_the_scale_and_outside_is_noted():
    lim = _limits(1.0)
    lim["qdd_max_deg"][2] = 500.0  # one joint at 0.25 x eq. (24)
    assert limit_scale(make_limits(**lim)) == pytest.approx(0.25)
    assert "outside the tuned" in recommendation(lim).note


def test_bad_limits_name_the_problem():
    with pytest.raises(ValueError, match="qd_max_deg"):
        recommendation({"qd_max": [1] * 6})
    with pytest.raises(ValueError, match="qdd_max"):
        recommendation({"qd_max_deg": [100] * 6, "qdd_max_deg": [-1] * 6})
