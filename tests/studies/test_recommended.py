"""Recommended gains: the paper's without limits; for given limits the acceleration governor and
the paper's gains (the module docstring says why), validated like any gains."""

import numpy as np
import pytest

from fdc_jax.control.gains import paper
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG, make_limits
from fdc_jax.studies.recommended import limit_scale, recommendation, recommended_gains


def _limits(scale):
    return {"qd_max_deg": [scale * x for x in PAPER_QD_MAX_DEG], "qdd_max_deg": [scale * x for x in PAPER_QDD_MAX_DEG]}


def test_without_limits_the_paper():
    g, p = recommended_gains(), paper()
    for k in ("K", "D", "b0", "a", "f_cut"):
        np.testing.assert_array_equal(np.asarray(getattr(g, k)), np.asarray(getattr(p, k)))
    assert recommendation().config.saturation == "continuous"
    assert recommendation().config.governor == "none"  # the paper's controller as printed


@pytest.mark.parametrize("scale", [0.5, 0.75, 1.5])
def test_with_limits_the_paper_gains_and_the_governor(scale):
    rec = recommendation(_limits(scale))
    assert rec.scale == pytest.approx(scale)
    assert rec.config.governor == "clip" and 0 < rec.config.margin < 1
    assert rec.controller == {"mode": "JD+CFS", "saturation": rec.config.saturation, "governor": "clip",
                              "margin": rec.config.margin}
    g, p = rec.gains, paper()
    for k in ("K", "D", "b0", "a", "f_cut"):
        np.testing.assert_array_equal(np.asarray(getattr(g, k)), np.asarray(getattr(p, k)))


def test_tightest_joint_sets_the_scale():
    lim = _limits(1.0)
    lim["qdd_max_deg"][2] = 500.0  # one joint at 0.25 x eq. (24)
    assert limit_scale(make_limits(**lim)) == pytest.approx(0.25)
    assert "0.25 x eq. (24)" in recommendation(lim).note


def test_bad_limits_name_the_problem():
    with pytest.raises(ValueError, match="qd_max_deg"):
        recommendation({"qd_max": [1] * 6})
    with pytest.raises(ValueError, match="qdd_max"):
        recommendation({"qd_max_deg": [100] * 6, "qdd_max_deg": [-1] * 6})
