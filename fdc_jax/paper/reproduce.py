"""`fdc-jax reproduce`: the paper's Fig. 4, Fig. 6, Fig. 7 / Table I and Fig. 8, beside the peers.

Every case runs through the same rollout and metrics. Cases that share a program (same controller
configuration and trajectory length) are vmapped together, so the whole set compiles about a dozen
programs. The real plant starts held (at rest at q0 with the NRIC integral that holds it there,
`fdc_jax.control.nric.held_integral`); `table1_rest_start/` repeats Table I from a zero integral.
Writes PNG figures and `summary.json`:

    {"cases": {name: {pos_err_max_mm, pos_err_mean_mm, rot_err_max_deg, rot_err_mean_deg,
                      qd_ratio_max, qdd_ratio_max, diverged, ...}},
                 (fig4/, fig6/, table1/, table1_nominal/ (nominal plant alone), table1_rest_start/,
                  fig8/, peers/ (the Fig. 8 lines), crossing/ (reachable crossings, every controller))
     "table1": {"FDC": {...}, "FDC+SPD": {...}, "Hinf": {...}}, "paper_table1": {...},
     "fig4_convergence": {...}, "fig8_reachability": {...}, "f_cut_choice": {...},
     "joint_inertia_home": {...}, "settings": {...}}

(`fdc_jax.paper.fidelity` documents the last four.)
"""

from __future__ import annotations

import functools
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control import baselines
from fdc_jax.sim import trajectories
from fdc_jax.control.config import ControllerConfig, mode
from fdc_jax.control.gains import make_gains, paper_fdc
from fdc_jax.control.limits import paper_limits
from fdc_jax.common.files import ensure_writable_dir
from fdc_jax.sim.metrics import SCALAR_KEYS, to_dict
from fdc_jax.studies.recommended import recommended_gains
from fdc_jax.model.robot import REAL_MODEL, load_robot
from fdc_jax.sim.rollout import simulate, simulate_baseline
from fdc_jax.paper import fidelity

PAPER_TABLE1 = {  # measured on the real Indy7 (paper, Table I)
    "FDC": {"pos_err_max_mm": 11.62, "pos_err_mean_mm": 3.19, "rot_err_max_deg": 4.12, "rot_err_mean_deg": 0.94},
    "FDC+SPD": {"pos_err_max_mm": 1.31, "pos_err_mean_mm": 0.21, "rot_err_max_deg": 0.11, "rot_err_mean_deg": 0.02},
    "Hinf": {"pos_err_max_mm": 1.26, "pos_err_mean_mm": 0.26, "rot_err_max_deg": 0.11, "rot_err_mean_deg": 0.02},
}
FIG4_K = (500.0, 1e3, 1e4, 1e6)
PEERS = ("hinf", "dls", "dls_adaptive", "jt")
SUMMARY_KEYS = SCALAR_KEYS + ("time_outside_s", "diverged", "diverged_at_s")


def _stack(trees):
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *trees)


def _row(m, i=None) -> dict:
    m = jax.tree_util.tree_map(lambda x: x[i], m) if i is not None else m
    d = to_dict(m)
    return {k: d[k] for k in SUMMARY_KEYS} | {"qd_ratio": d["qd_ratio"], "qdd_ratio": d["qdd_ratio"]}


# Module-level programs with the arms, gains and paths as arguments: a case that repeats another's
# config and shapes (the FDC and peer runs of the singular paths and of the crossings) reuses its trace.
@functools.partial(jax.jit, static_argnames=("config", "decimation"))
def _fdc_over_gains(nominal, gains, traj, config, limits, real, decimation):
    return jax.vmap(lambda g: simulate(nominal, g, traj, config, limits, real=real, decimation=decimation))(gains)


@functools.partial(jax.jit, static_argnames=("config", "decimation"))
def _fdc_over_trajs(nominal, gains, trajs, config, limits, real, decimation):
    return jax.vmap(lambda tr: simulate(nominal, gains, tr, config, limits, real=real, decimation=decimation))(trajs)


@functools.partial(jax.jit, static_argnames=("name", "config", "decimation"))
def _baseline_over_trajs(name, nominal, gains, trajs, limits, real, config, decimation):
    return jax.vmap(lambda tr: simulate_baseline(name, nominal, gains, tr, limits, real=real, config=config,
                                                 decimation=decimation))(trajs)


def _run_fdc(nominal, gains_list, traj, config, limits, real=None, decimation=1):
    """Vmapped FDC over a list of gain sets on one trajectory; (metrics, logs) batched."""
    return jax.device_get(_fdc_over_gains(nominal, _stack(gains_list), traj, config, limits, real, decimation))


def _run_fdc_trajs(nominal, gains, trajs, config, limits, real=None, decimation=1):
    """Vmapped FDC over stacked equal-length trajectories."""
    return jax.device_get(_fdc_over_trajs(nominal, gains, trajectories.stack(trajs), config, limits, real, decimation))


def _run_baseline_trajs(name, nominal, trajs, limits, real, decimation=1):
    """Vmapped peer over stacked trajectories; on the real plant it starts held, like FDC here."""
    gains = baselines.default_gains(name, plant="real" if real is not None else "nominal")
    config = baselines.default_config(name, start="held")
    return jax.device_get(_baseline_over_trajs(name, nominal, gains, trajectories.stack(trajs), limits, real, config,
                                               decimation))


def _run_peers(cases: dict, group: str, nominal, gains, paths: dict, limits, real, fdc_modes) -> None:
    """FDC in `fdc_modes` and every peer on `paths`, the real plant started held: cases[group/path/name]."""
    names = list(paths)
    for name in fdc_modes:
        m, _ = _run_fdc_trajs(nominal, gains, [paths[n] for n in names], mode(name, nric=True, start="held"), limits,
                              real=real)
        for i, n in enumerate(names):
            cases[f"{group}/{n}/FDC {name}"] = _row(m, i)
    for name in PEERS:
        m, _ = _run_baseline_trajs(name, nominal, [paths[n] for n in names], limits, real)
        for i, n in enumerate(names):
            cases[f"{group}/{n}/{name}"] = _row(m, i)


def run_reproduce(out: Path, quick: bool = False, progress: bool = True) -> dict:
    """Run every case, write the figures and summary.json under `out`; return the summary."""
    from fdc_jax.paper import figures
    from fdc_jax.paper.plotting import plot_trajectory
    out = Path(out)
    ensure_writable_dir(out)
    t_start = time.perf_counter()
    say = print if progress else (lambda *a, **k: None)
    held = lambda name: mode(name, nric=True, start="held")  # noqa: E731  the real plant starts holding q0
    nominal, real = load_robot(), load_robot(REAL_MODEL)
    limits = paper_limits()
    scale = 0.25 if quick else 1.0
    cases: dict[str, dict] = {}
    figs: list[str] = []

    # ---- Fig. 4: regulation, explicit PD vs SPD, K = k I, D = 10 dt K --------------------------
    say("Fig. 4: pose regulation, explicit PD vs SPD")
    reg = trajectories.regulation(nominal, duration=0.5 if not quick else 0.15)
    fig4 = {}
    for imp in ("explicit", "spd"):
        gs = [make_gains(np.full(6, k), damping_ratio=10.0, b0=0.0, impedance=imp) for k in FIG4_K]
        cfg = ControllerConfig(impedance=imp, joint_damping=False, saturation="none")
        m, log = _run_fdc(nominal, gs, reg, cfg, limits)
        for i, k in enumerate(FIG4_K):
            cases[f"fig4/{imp}_k{k:g}"] = _row(m, i)
            fig4[(imp, k)] = (np.asarray(reg.t), np.linalg.norm(log.e_pos[i], axis=-1), bool(m.diverged[i]))
    figs.append(figures.plot_fig4(fig4, out / "fig4_regulation.png"))

    # ---- Fig. 6: Simple vs JD vs JD+CFS on the Fig. 5 wrist path (nominal plant) --------------
    say("Fig. 6: Simple, JD, JD+CFS on the Fig. 5 wrist path")
    fig5 = trajectories.wrist_fig5(nominal, duration=4.0 * scale if quick else 4.0)
    plot_trajectory(nominal, fig5, out / "fig5_trajectory.png", every=10)
    figs.append(str(out / "fig5_trajectory.png"))
    g = recommended_gains()
    fig6 = {}
    for label, cfg in (("Simple", mode("Simple")), ("JD", mode("JD")),
                       ("JD+CFS", mode("JD+CFS")), ("JD+CFS (eq. 18 as printed)", mode("JD+CFS", saturation="paper"))):
        m, log = _run_fdc(nominal, [g], fig5, cfg, limits)
        cases[f"fig6/{label}"] = _row(m, 0)
        fig6[label] = jax.tree_util.tree_map(lambda x: x[0], log)
    figs.append(figures.plot_fig6(fig5, fig6, limits, out / "fig6_impedance_reshaping.png"))

    # ---- Fig. 7 / Table I: non-singular path, real plant through NRIC -------------------------
    say("Fig. 7 / Table I: non-singular path, FDC vs FDC+SPD vs H-infinity PID, real plant")
    ns = trajectories.nonsingular(nominal, duration=6.0 if not quick else 2.0)
    fig7 = {}
    table1 = {}
    for label, gains, cfg in (("FDC", paper_fdc(), mode("FDC", nric=True, start="held")),
                              ("FDC+SPD", g, mode("JD+CFS", nric=True, start="held"))):
        m, log = _run_fdc(nominal, [gains], ns, cfg, limits, real=real)
        table1[label] = _row(m, 0)
        fig7[label] = jax.tree_util.tree_map(lambda x: x[0], log)
        m, _ = _run_fdc(nominal, [gains], ns, cfg.replace(start="rest"), limits, real=real, decimation=100)
        cases[f"table1_rest_start/{label}"] = _row(m, 0)
        m, _ = _run_fdc(nominal, [gains], ns, cfg.replace(nric=False), limits, decimation=100)
        cases[f"table1_nominal/{label}"] = _row(m, 0)
    m, log = _run_baseline_trajs("hinf", nominal, [ns], limits, real)
    table1["Hinf"] = _row(m, 0)
    fig7["Hinf"] = jax.tree_util.tree_map(lambda x: x[0], log)
    for k, v in table1.items():
        cases[f"table1/{k}"] = v
    figs.append(figures.plot_fig7(ns, fig7, out / "fig7_nonsingular.png"))
    plot_trajectory(nominal, ns, out / "fig7_trajectory.png", every=20)
    figs.append(str(out / "fig7_trajectory.png"))

    # ---- Fig. 8: the three singular paths, FDC (JD+CFS) with NRIC on the real plant ----------
    say("Fig. 8: wrist, elbow and shoulder paths, FDC JD+CFS with NRIC")
    sp = trajectories.singular_paths(nominal, duration=6.0 if not quick else 2.0)
    names = list(sp)
    fig8 = {}
    m, log = _run_fdc_trajs(nominal, g, [sp[n] for n in names], held("JD+CFS"), limits, real=real)
    for i, n in enumerate(names):
        cases[f"fig8/{n}/FDC JD+CFS"] = _row(m, i)
        fig8[n] = jax.tree_util.tree_map(lambda x: x[i], log)
    figs.append(figures.plot_fig8(sp, fig8, limits, out / "fig8_singular_paths.png"))
    for n in names:  # each path with det J of its (warm-started, best-effort) IK solution
        plot_trajectory(nominal, sp[n], out / f"fig8_{n}_trajectory.png", every=20)
        figs.append(str(out / f"fig8_{n}_trajectory.png"))

    # ---- Peers on the same singular paths -------------------------------------------------------
    say("Peers on the singular paths: Simple FDC, H-infinity PID, DLS, adaptive DLS, J^T")
    _run_peers(cases, "peers", nominal, g, sp, limits, real, ("Simple",))
    figs.append(figures.plot_peers(cases, out / "peers_singular_paths.png"))
    say("Fig. 8 lines: where they leave the arm's local reach")
    reach = fidelity.fig8_reachability(nominal, sp)

    # ---- Reachable crossings of the same singular postures: every controller ------------------
    say("Reachable singularity crossings: FDC and the peers")
    cr = fidelity.crossing_paths(nominal, duration=6.0 if not quick else 2.0)
    _run_peers(cases, "crossing", nominal, g, cr, limits, real, ("JD+CFS", "Simple"))

    # ---- The f_cut default, Fig. 4 over a long horizon, the joint-space inertia ----------------
    say("f_cut candidates on the Fig. 5 and Fig. 8 paths (nominal plant)")
    fcut = fidelity.f_cut_choice(nominal, g, {"fig5": fig5} | {f"fig8/{n}": sp[n] for n in names}, limits)
    say("Fig. 4 over a long horizon: SPD's convergence")
    fig4_long = fidelity.fig4_convergence(nominal, limits, FIG4_K, horizon=20.0 if not quick else 2.0)

    summary = {
        "cases": cases, "table1": table1, "paper_table1": PAPER_TABLE1,
        "fig4_convergence": fig4_long, "fig8_reachability": reach, "f_cut_choice": fcut,
        "joint_inertia_home": fidelity.joint_inertia(nominal, real),
        "settings": {"quick": quick, "dt": 0.0005, "f_cut": float(g.f_cut), "saturation": "continuous",
                     "real_plant_start": "held (fdc_jax.control.nric.held_integral); table1_rest_start: at rest",
                     "limits_deg": {"qd_max": np.rad2deg(np.asarray(limits.qd_max)).round(3).tolist(),
                                    "qdd_max": np.rad2deg(np.asarray(limits.qdd_max)).round(3).tolist()},
                     "device": str(jax.devices()[0]), "x64": bool(jax.config.read("jax_enable_x64")),
                     "elapsed_s": round(time.perf_counter() - t_start, 1)},
        "figures": [Path(f).name for f in figs if f],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return summary
