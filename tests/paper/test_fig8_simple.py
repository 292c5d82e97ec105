"""Fig. 8's claim in the main job, second half: Simple SPD (no joint damping, no spring saturation)
leaves eq. (24) on every line (6 s, real plant through NRIC, started held)."""

import pytest

from fig8 import PATHS, fig8_metrics


@pytest.fixture(scope="module")
def simple(nominal, real):
    return fig8_metrics(nominal, real, "Simple")


@pytest.mark.parametrize("path", PATHS)
def test_fig8_simple_leaves_the_limits(simple, path):
    m = simple[path]
    assert float(m.qd_ratio_max) > 1 and float(m.qdd_ratio_max) > 1
