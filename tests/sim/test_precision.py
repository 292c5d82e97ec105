"""float32 in the closed loop: the paper's cases give the float64 metrics to the 1e-3 of docs/design.md
relative; a float32 sweep gives the float64 rows; a float32 gradient the float64 gradient."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pandas as pd
import pytest


from fdc_jax.control.config import mode
from fdc_jax.control.limits import paper_limits
from fdc_jax.model.robot import REAL_MODEL, load_robot
from fdc_jax.sim import trajectories
from fdc_jax.sim.rollout import simulate
from fdc_jax.studies.config_reader import parse_study_config
from fdc_jax.studies.recommended import recommended_gains
from fdc_jax.studies.sweep import run_sweep, stack_trajectories
from fdc_jax.studies.tune import make_problem
from fdc_jax.studies.tune_step import make_step
from fdc_jax.studies.tune_objective import initial_multipliers
from test_sweep import SWEEP, trajectories as sweep_paths
from test_tune import TUNE, train_set

# float32 vs float64, relative: the 1e-3 of docs/design.md on tracking errors and peak velocity ratios
# (observed <= 1.2e-4 by benchmarks/precision.py), 2e-3 on the peak acceleration ratio, a
# difference of accelerations over one step (observed 1.0e-3 on the Fig. 8 wrist line).
REL = {"pos_err_max_mm": 1e-3, "pos_err_mean_mm": 1e-3, "rot_err_max_deg": 1e-3, "rot_err_mean_deg": 1e-3,
       "qd_ratio_max": 1e-3, "qdd_ratio_max": 2e-3}
KEYS = tuple(REL)
_TOL_GRAD = 1e-2  # relative to the largest component, float32 vs float64 gradient of the tuning loss


def cast(tree, dtype):
    return jax.tree_util.tree_map(
        lambda x: x.astype(dtype) if hasattr(x, "dtype") and jnp.issubdtype(x.dtype, jnp.floating) else x, tree)


@pytest.fixture(scope="module")
def paper_cases():
    """Half-length versions of the paper's cases (Fig. 6 on the Fig. 5 path, Table I, Fig. 8 wrist)."""
    nom = load_robot()
    return {"fig6/Simple": (trajectories.wrist_fig5(nom, duration=2.0), mode("Simple")),
            "fig6/JD+CFS": (trajectories.wrist_fig5(nom, duration=2.0), mode("JD+CFS")),
            "table1/FDC+SPD": (trajectories.nonsingular(nom, duration=3.0), mode("JD+CFS", nric=True)),
            "fig8/wrist": (trajectories.singular_paths(nom, duration=3.0)["wrist"], mode("JD+CFS", nric=True))}


@pytest.mark.parametrize("case", ["fig6/Simple", "fig6/JD+CFS", "table1/FDC+SPD", "fig8/wrist"])
def test_float32_closed_loop_metrics_match_float64(paper_cases, case):
    traj, cfg = paper_cases[case]
    res = {}
    for dt in (jnp.float64, jnp.float32):
        nom, real = load_robot(dtype=dt), load_robot(REAL_MODEL, dtype=dt)
        run = jax.jit(lambda g, tr, lim: simulate(nom, g, tr, cfg, lim, real=real if cfg.nric else None,
                                                 decimation=200)[0])
        m = run(cast(recommended_gains(), dt), cast(traj, dt), cast(paper_limits(), dt))
        assert m.pos_err_max_mm.dtype == dt
        res[dt] = m
    assert not bool(res[jnp.float32].diverged)
    for k in KEYS:
        a, b = float(getattr(res[jnp.float64], k)), float(getattr(res[jnp.float32], k))
        assert abs(a - b) <= REL[k] * abs(a), (k, a, b)


def _with_dtype(cfg: dict, dtype: str) -> dict:
    return {**cfg, "study": {**cfg["study"], "dtype": dtype}}


def test_float32_sweep_gives_the_float64_rows(tmp_path):
    rows = {}
    for dtype in ("float64", "float32"):
        path = run_sweep(_with_dtype(SWEEP, dtype), tmp_path / dtype, progress=False, trajectories=sweep_paths())
        rows[dtype] = pd.read_parquet(path).sort_values("row_id").reset_index(drop=True)
    assert (rows["float32"]["dtype"] == "float32").all() and (rows["float64"]["dtype"] == "float64").all()
    assert len(rows["float32"]) == len(rows["float64"]) and not rows["float32"]["diverged"].any()
    for k in KEYS:
        a, b = rows["float64"][k].to_numpy(), rows["float32"][k].to_numpy()
        np.testing.assert_allclose(b, a, rtol=REL[k], atol=1e-6 * np.abs(a).max(), err_msg=k)


def test_float32_gradient_matches_float64():
    """d loss / d log(f_cut, b0, a) of the tuning step, in float32 and float64 (same paths, gains)."""
    grads = {}
    for dtype in ("float64", "float32"):
        cfg = parse_study_config(_with_dtype(TUNE, dtype))
        problem = make_problem(cfg)
        opt = optax.adam(cfg.tune.learning_rate)
        step = make_step(problem, opt)
        trajs = jax.tree_util.tree_map(jnp.asarray, stack_trajectories(train_set(), cfg.study.dt, np.dtype(dtype)))
        theta = problem.theta0()
        out = step(theta, opt.init(theta), initial_multipliers(cfg), trajs, jnp.ones(2, np.dtype(dtype)))
        assert all(v.dtype == np.dtype(dtype) for v in out[4].values())
        grads[dtype] = {k: float(v) for k, v in out[4].items()}
    scale = max(abs(v) for v in grads["float64"].values())
    assert scale > 0
    for k, v in grads["float64"].items():
        assert abs(grads["float32"][k] - v) <= _TOL_GRAD * scale, (k, v, grads["float32"][k])


def _dot_precisions(fn, *args) -> list[str]:
    """The precision of every dot_general in the StableHLO of jit(fn)(*args)."""
    text = jax.jit(fn).lower(*args).as_text()
    return [line.split("precision = ")[1].split("]")[0] + "]" if "precision = " in line else "none"
            for line in text.splitlines() if "stablehlo.dot_general" in line]


def test_float32_products_trace_at_full_precision():
    """GPUs run a float32 product at TF32 by default (1e-3 relative on the H100's robot terms,
    benchmarks/RESULTS.md); every product of the terms, the controllers and their rollouts and
    gradients is traced at HIGHEST instead."""
    from fdc_jax.control.baselines import controller as baseline_controller, default_gains
    from fdc_jax.control.fdc import fdc
    from fdc_jax.control.gains import paper
    from fdc_jax.model.terms import robot_terms
    from fdc_jax.sim.rollout import simulate_baseline
    nominal, real = load_robot(dtype="float32"), load_robot(REAL_MODEL, dtype="float32")
    q, qd = jnp.full(6, 0.3, jnp.float32), jnp.full(6, 0.1, jnp.float32)
    tr = cast(trajectories.singular_paths(duration=0.001)["wrist"], jnp.float32)  # 3 steps
    lim, g = cast(paper_limits(), jnp.float32), cast(paper(), jnp.float32)
    cfg = mode("JD+CFS", nric=True, saturation="constraint", governor="clip")

    def loss(f_cut):
        m = simulate(nominal, g.replace(f_cut=f_cut), tr, cfg, lim, real=real, checkpoint=True, decimation=3)[0]
        return m.pos_err_rms_mm + m.qdd_ratio_max

    cases = {f"terms/{b}": (lambda q, qd, b=b: robot_terms(nominal, q, qd, backend=b), q, qd) for b in ("chain", "mjx")}
    cases["fdc+nric grad"] = (jax.grad(loss), jnp.float32(300.0))
    target = jax.tree_util.tree_map(lambda x: x[0], tr.samples())
    ctl = fdc(nominal, real, g, cfg, lim)
    cases["fdc step"] = (lambda q0: ctl.step(ctl.init(q0), target), tr.q0)  # a user's own loop: no rollout
    for name in ("hinf", "dls", "jt"):
        peer = cast(default_gains(name), jnp.float32)  # validated outside the trace
        cases[name] = (lambda tr, name=name, peer=peer: simulate_baseline(name, nominal, peer, tr, lim, real=real)[0], tr)
        step = baseline_controller(name, nominal, real, peer)
        cases[f"{name} step"] = (lambda q0, step=step: step.step(step.init(q0), target), tr.q0)
    for name, (fn, *args) in cases.items():
        precisions = _dot_precisions(fn, *args)
        assert precisions, name
        assert set(precisions) == {"[HIGHEST, HIGHEST]"}, (name, sorted(set(precisions)))
