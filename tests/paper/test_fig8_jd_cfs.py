"""Fig. 8's claim in the main job, first half: JD+CFS keeps every line (6 s, real plant through
NRIC, started held) within eq. (24). The slow job asserts it again through `fdc-jax reproduce`."""

import pytest

from fig8 import PATHS, fig8_metrics


@pytest.fixture(scope="module")
def jd_cfs(nominal, real):
    return fig8_metrics(nominal, real, "JD+CFS")


@pytest.mark.parametrize("path", PATHS)
def test_fig8_jd_cfs_stays_inside_the_limits(jd_cfs, path):
    m = jd_cfs[path]
    assert not bool(m.diverged) and float(m.qd_ratio_max) <= 1 and float(m.qdd_ratio_max) <= 1
