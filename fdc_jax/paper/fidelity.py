"""The checks behind the claims of docs/paper.md and docs/design.md that go beyond the paper's figures.

`fdc-jax reproduce` runs these beside Fig. 4-8 and writes them into `summary.json`:

- `fig4_convergence`: Fig. 4's regulation over a long horizon, where SPD's slow gains settle;
- `joint_inertia`: the nominal and real joint-space inertia at home, per joint;
- `fig8_reachability`: where the Fig. 8 lines leave the arm's reach (IK residual windows);
- `crossing_paths`: reachable singularity crossings (`singular_crossing`), for the peers;
- `f_cut_choice`: the f_cut candidates of the library default on the Fig. 5 and Fig. 8 paths.

The error budget of Table I and the joint-damping forms of eq. (16) are longer studies
(`studies/fidelity.py`); they reuse these helpers.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import ControllerConfig, mode
from fdc_jax.control.gains import make_gains
from fdc_jax.model import ik
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim import trajectories
from fdc_jax.sim.rollout import simulate

F_CUTS = (30.0, 100.0, 300.0, 1000.0, 3000.0)  # [N] candidates of the f_cut default
REACH_POS_TOL = 1e-4  # [m] IK residual above which a target counts as out of local reach
REACH_ROT_TOL = np.deg2rad(0.01)  # [rad]


def fig4_convergence(nominal, limits, ks, horizon: float, every: int = 20) -> dict:
    """SPD regulation of Fig. 4 (K = k I, D = 10 dt K) over `horizon` [s], one row per k.

    Each row: the position error [m] at 0.1, 0.5, 1, 2, 5, 10, 20 s (those within the horizon),
    the time after which it stays below 1 mm (None if it does not), and the decay rate [1/s] of its
    envelope (0.5 s maxima after 0.5 s, a least-squares fit of the log; None once it is at
    round-off). Logs keep every `every`-th step; the metrics see every step.
    """
    reg = trajectories.regulation(nominal, duration=horizon)
    gs = [make_gains(np.full(6, k), damping_ratio=10.0, b0=0.0) for k in ks]
    cfg = ControllerConfig(impedance="spd", joint_damping=False, saturation="none")
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *gs)
    m, log = jax.device_get(jax.jit(jax.vmap(lambda g: simulate(nominal, g, reg, cfg, limits, decimation=every)))(stacked))
    t = np.asarray(reg.t)[::every]
    out = {}
    for i, k in enumerate(ks):
        e = np.linalg.norm(np.asarray(log.e_pos[i]), axis=-1)
        at = {f"{s:g}": float(e[min(np.searchsorted(t, s), len(t) - 1)]) for s in (0.1, 0.5, 1, 2, 5, 10, 20)
              if s <= horizon}
        above = np.nonzero(e > 1e-3)[0]
        settled = 0.0 if not len(above) else (float(t[above[-1] + 1]) if above[-1] + 1 < len(t) else None)
        win = max(1, int(round(0.5 / (t[1] - t[0]))))
        starts = np.arange(0, len(e) - win, win)
        env, te = np.array([e[j:j + win].max() for j in starts]), t[starts]
        sel = (te >= 0.5) & (env > 1e-9)
        rate = float(-np.polyfit(te[sel], np.log(env[sel]), 1)[0]) if sel.sum() > 3 else None
        out[f"k{k:g}"] = {"diverged": bool(m.diverged[i]), "pos_err_m_at_s": at, "below_1mm_from_s": settled,
                          "envelope_decay_per_s": rate}
    return {"horizon_s": horizon, "damping_ratio": 10.0, "rows": out}


def joint_inertia(nominal, real, q=ik.HOME) -> dict:
    """diag M of both models at q (default home) [kg m^2], their ratio, and the real rotor inertia."""
    z = jnp.zeros(nominal.nv)
    Mn = np.diag(np.asarray(robot_terms(nominal, jnp.asarray(q), z).M))
    Mr = np.diag(np.asarray(robot_terms(real, jnp.asarray(q), z).M))
    arm = np.asarray(real.mj_model().dof_armature, dtype=np.float64)
    r = lambda x: [round(float(v), 6) for v in x]  # noqa: E731
    return {"q_deg": r(np.rad2deg(q)), "diag_M_nominal": r(Mn), "diag_M_real": r(Mr),
            "real_over_nominal": r(Mr / Mn), "real_armature": r(arm),
            "real_without_armature_over_nominal": r((Mr - arm) / Mn)}


def _windows(t, bad) -> list[tuple[int, int]]:
    out, i = [], 0
    while i < len(bad):
        if bad[i]:
            j = i
            while j + 1 < len(bad) and bad[j + 1]:
                j += 1
            out.append((i, j))
            i = j + 1
        else:
            i += 1
    return out


def fig8_reachability(nominal, paths: dict, every: int = 10) -> dict:
    """Per path: the windows where the warm-started IK leaves a residual above 0.1 mm / 0.01 deg.

    Inside such a window the target is out of the arm's local reach: no controller can track it
    exactly, and one that inverts J (H-infinity PID) is asked for the impossible there.
    """
    out = {}
    for name, tr in paths.items():
        pik = trajectories.det_j_along(nominal, tr, every=every)
        ep = np.linalg.norm(pik.err[:, :3], axis=1)
        er = np.linalg.norm(pik.err[:, 3:], axis=1)
        wins = _windows(pik.t, (ep > REACH_POS_TOL) | (er > REACH_ROT_TOL))
        out[name] = [{"from_s": float(pik.t[i]), "to_s": float(pik.t[j]),
                      "ik_residual_max_mm": round(float(ep[i:j + 1].max() * 1e3), 3),
                      "ik_residual_max_deg": round(float(np.rad2deg(er[i:j + 1].max())), 3)} for i, j in wins]
    return out


def crossing_paths(nominal, duration: float) -> dict:
    """The Fig. 8 singular postures crossed by reachable joint paths (`singular_crossing`), two passes."""
    specs = {"wrist": trajectories.WRIST_SPEC._replace(passes=2), "elbow": trajectories.ELBOW_SPEC,
             "shoulder": trajectories.SHOULDER_SPEC}
    return {n: trajectories.singular_crossing(nominal, s._replace(t_move=duration), duration)
            for n, s in specs.items()}


def f_cut_choice(nominal, gains, paths: dict, limits, real=None, f_cuts=F_CUTS, every: int = 100) -> dict:
    """JD+CFS on each path for each f_cut [N] (nominal plant, or `real` through NRIC): peak ratios, errors."""
    cfg = mode("JD+CFS", nric=real is not None)
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[gains.replace(f_cut=jnp.asarray(f)) for f in f_cuts])
    out = {f"{f:g}": {} for f in f_cuts}
    for name, tr in paths.items():
        run = jax.jit(jax.vmap(lambda g: simulate(nominal, g, tr, cfg, limits, real=real, decimation=every)[0]))
        m = jax.device_get(run(stacked))
        for i, f in enumerate(f_cuts):
            out[f"{f:g}"][name] = {"pos_err_max_mm": round(float(m.pos_err_max_mm[i]), 3),
                                   "qd_ratio_max": round(float(m.qd_ratio_max[i]), 4),
                                   "qdd_ratio_max": round(float(m.qdd_ratio_max[i]), 4), "diverged": bool(m.diverged[i])}
    for f, rows in out.items():
        rows["inside"] = all(r["qd_ratio_max"] <= 1 and r["qdd_ratio_max"] <= 1 and not r["diverged"] for r in rows.values())
    return out
