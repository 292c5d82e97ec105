"""Session fixtures over the hard paths of `hard_cases.py`: rolled out once per test process and
shared by test_constraint.py and test_governor.py (one xdist group: tests/conftest.py `SHARED_GROUPS`)."""

from __future__ import annotations

import pytest

from hard_cases import Rollouts, stacked_hard_paths


@pytest.fixture(scope="session")
def hard_paths():
    """The random crossing (seed 5, member 5 of 6) and the Fig. 8 elbow line, 3 s each, stacked (`PATHS`)."""
    return stacked_hard_paths()


@pytest.fixture(scope="session")
def hard_rollouts(nominal, hard_paths) -> Rollouts:
    """Each configuration of `HARD_CONFIGS` rolled out once on `hard_paths` (paper gains, 0.5 x eq. (24))."""
    return Rollouts(nominal, hard_paths)
