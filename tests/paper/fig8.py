"""Fig. 8's three lines at full horizon (6 s), the real plant through NRIC started held: one mode per
call, so that test_fig8_jd_cfs.py and test_fig8_simple.py run on different xdist workers."""

from __future__ import annotations

import functools

import jax

from fdc_jax.control.config import mode
from fdc_jax.control.limits import paper_limits
from fdc_jax.sim import trajectories
from fdc_jax.sim.rollout import simulate
from fdc_jax.studies.recommended import recommended_gains

PATHS = ("wrist", "elbow", "shoulder")


@functools.partial(jax.jit, static_argnames=("name",))
def _run(nominal, real, gains, trajs, limits, name):
    cfg = mode(name, nric=True, start="held")
    return jax.vmap(lambda tr: simulate(nominal, gains, tr, cfg, limits, real=real, decimation=1000)[0])(trajs)


def fig8_metrics(nominal, real, name: str) -> dict:
    """path -> Metrics of FDC `name` ("JD+CFS" or "Simple") on that Fig. 8 line (6 s), as NumPy."""
    paths = trajectories.singular_paths(nominal, duration=6.0)
    assert tuple(paths) == PATHS
    m = jax.device_get(_run(nominal, real, recommended_gains(), trajectories.stack(list(paths.values())),
                            paper_limits(), name))
    return {p: jax.tree_util.tree_map(lambda x: x[i], m) for i, p in enumerate(PATHS)}
