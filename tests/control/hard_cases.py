"""The hard paths of the eq. (3) guarantees and their rollouts, shared by test_constraint.py and
test_governor.py through the session fixtures of tests/control/conftest.py (one xdist group:
tests/conftest.py `SHARED_GROUPS`).

A 3 s random wrist/elbow/shoulder crossing and the Fig. 8 elbow line (3 s), stacked, at 0.5 x
eq. (24) with the paper's gains: there the paper's JD+CFS leaves the limits, and on the elbow line
even the constraint saturation does.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import Limits, paper_limits
from testlib import simulate_paths

MARGIN = 0.9  # the constraint saturation's and the governor's share of the limits
PATHS = ("crossing", "elbow")  # the stacking order of `hard_paths`
HARD_CONFIGS = {
    "JD+CFS": mode("JD+CFS"),
    "constraint": mode("JD+CFS", saturation="constraint", margin=MARGIN),
    "constraint_smooth": mode("JD+CFS", saturation="constraint_smooth", margin=MARGIN),
    **{g: mode("JD+CFS", governor=g, margin=MARGIN) for g in ("clip", "scale", "smooth", "jerk")},
}


def half_limits() -> Limits:
    """0.5 x eq. (24)."""
    lim = paper_limits()
    return Limits(lim.qd_max * 0.5, lim.qdd_max * 0.5)


def stacked_hard_paths():
    """`PATHS` stacked: the random crossing (seed 5, member 5 of 6) and the Fig. 8 elbow line, 3 s each."""
    from fdc_jax.sim.trajectories import random_singular, singular_paths
    crossing = jax.tree_util.tree_map(lambda x: np.asarray(x)[5], random_singular(5, 6, duration=3.0))
    elbow = singular_paths(duration=3.0)["elbow"]
    return jax.tree_util.tree_map(lambda a, b: jnp.stack([jnp.asarray(a), jnp.asarray(b)]), crossing, elbow)


class Rollouts(dict):
    """name in HARD_CONFIGS -> (Metrics, StepLog) on `hard_paths` as NumPy, computed on first use."""

    def __init__(self, nominal, paths):
        super().__init__()
        self._args = nominal, paths

    def __missing__(self, name):
        nominal, paths = self._args
        self[name] = jax.device_get(simulate_paths(nominal, paper(), paths, HARD_CONFIGS[name], half_limits()))
        return self[name]
