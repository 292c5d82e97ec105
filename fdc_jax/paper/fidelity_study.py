"""The fidelity study (`studies/fidelity.py`): where Table I's error comes from, NRIC gains by the
H-infinity PID rule, and eq. (16)'s joint damping taken explicitly.

- `budget`: Table I's error (non-singular path, FDC+SPD and H-infinity PID, real plant started held),
  one physical difference at a time: the nominal plant alone; the real plant's inertia without
  friction or payload; + Coulomb friction and joint damping; + the 1 kg payload (the committed real
  plant); the same started at rest instead of held (the step-0 release of the gravity mismatch).
- `nric_rule`: NRIC gains by the rule of the H-infinity PID ([13], [22]; `rule_gains`): Ki = Kp^2 / 4
  (a critically damped error, inside the stability condition Kp^2 > 2 Ki), and Ka = w M_real(home)
  (one velocity-loop bandwidth w on every joint) with Kp = w / 10, for w in BANDWIDTHS; Table I and
  the Fig. 8 lines with them. The H-infinity PID is run with K = the same Ka.
- `damping_forms`: eq. (16) explicit (-b qdot, as printed) against implicit (-b (qdot + dt qddot)) at
  b0 = 50 and 166 N m s/rad, with the frozen-coefficient stability measure
  lambda_max(dt Mbar^-1 (J^T (D + dt K) J + b I)) of the explicit velocity update (stable < 2,
  `explicit_damping_stability`).

Run with float64 enabled (`jax_enable_x64`), as the driver does.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control import baselines
from fdc_jax.control.config import DT, mode
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.model import ik
from fdc_jax.model.robot import with_payload
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim import trajectories
from fdc_jax.sim.metrics import to_dict
from fdc_jax.sim.rollout import simulate, simulate_baseline

KEYS = ("pos_err_max_mm", "pos_err_mean_mm", "rot_err_max_deg", "rot_err_mean_deg", "qd_ratio_max",
        "qdd_ratio_max", "diverged", "diverged_at_s")
BANDWIDTHS = (200.0, 400.0, 800.0)  # [1/s] velocity-loop bandwidth w of the NRIC rule
EVERY = 100  # log decimation (the metrics see every step)


def _row(m) -> dict:
    d = to_dict(m)
    return {k: (round(d[k], 5) if isinstance(d[k], float) else d[k]) for k in KEYS}


def _fdc(nominal, gains, traj, cfg, real=None, every=EVERY):
    return jax.device_get(jax.jit(lambda g: simulate(nominal, g, traj, cfg, paper_limits(), real=real,
                                                     decimation=every))(gains))


def _hinf(nominal, gains, traj, real, start="held"):
    cfg = baselines.default_config("hinf", start=start)
    run = jax.jit(lambda g: simulate_baseline("hinf", nominal, g, traj, paper_limits(), real=real, config=cfg,
                                              decimation=EVERY)[0])
    return _row(jax.device_get(run(gains)))


def budget(nominal, real, ns) -> dict:
    """Table I's error, one physical difference at a time (FDC+SPD and H-infinity, real plant held)."""
    no_friction = real.replace_model(dof_frictionloss=jnp.zeros(real.nv), dof_damping=jnp.zeros(real.nv))
    plants = {"real inertia (no friction, no payload)": with_payload(no_friction, 0.0),
              "+ Coulomb friction and joint damping": with_payload(real, 0.0),
              "+ 1 kg payload (the committed real plant)": real}
    g, gh = paper(), baselines.default_gains("hinf", plant="real")
    out = {"FDC+SPD": {"nominal plant alone": _row(_fdc(nominal, g, ns, mode("JD+CFS"))[0])},
           "Hinf": {"nominal plant alone": _hinf(nominal, baselines.default_gains("hinf", plant="nominal"), ns, None)}}
    for name, plant in plants.items():
        out["FDC+SPD"][name] = _row(_fdc(nominal, g, ns, mode("JD+CFS", nric=True, start="held"), plant)[0])
        out["Hinf"][name] = _hinf(nominal, gh, ns, plant)
    out["FDC+SPD"]["the same, started at rest"] = _row(_fdc(nominal, g, ns, mode("JD+CFS", nric=True), real)[0])
    out["Hinf"]["the same, started at rest"] = _hinf(nominal, gh, ns, real, start="rest")
    return out


def rule_gains(real, w: float) -> dict:
    """NRIC gains for bandwidth w [1/s]: Ka = w M_real(home) [N m s/rad], Kp = w / 10, Ki = Kp^2 / 4."""
    M = np.diag(np.asarray(robot_terms(real, jnp.asarray(ik.HOME), jnp.zeros(real.nv)).M))
    kp = w / 10
    return {"Ka": (w * M).round(3).tolist(), "Kp": [kp] * real.nv, "Ki": [kp**2 / 4] * real.nv}


def nric_rule(nominal, real, ns, sp) -> dict:
    """Table I and the Fig. 8 lines with NRIC gains by the rule, beside eq. (25)."""
    out = {}
    stacked = trajectories.stack(list(sp.values()))
    for w in BANDWIDTHS:
        r = rule_gains(real, w)
        g = paper().replace(**{k: jnp.asarray(v) for k, v in r.items()})
        cfg = mode("JD+CFS", nric=True, start="held")
        res = {"gains": r, "table1_FDC+SPD": _row(_fdc(nominal, g, ns, cfg, real)[0]),
               "table1_Hinf_K=Ka": _hinf(nominal, baselines.default_gains("hinf").replace(K=jnp.asarray(r["Ka"])),
                                        ns, real)}
        if w == 400.0:
            run = jax.jit(jax.vmap(lambda tr: simulate(nominal, g, tr, cfg, paper_limits(), real=real,
                                                       decimation=EVERY)[0]))
            m = jax.device_get(run(stacked))
            res["fig8"] = {n: _row(jax.tree_util.tree_map(lambda x: x[i], m)) for i, n in enumerate(sp)}
        out[f"w={w:g}/s"] = res
    return out


def explicit_damping_stability(nominal, gains, log) -> tuple[np.ndarray, np.ndarray]:
    """Along logged nominal states: lambda_max(dt Mbar^-1 (J^T (D + dt K) J + b I)), Mbar = M + dt J^T D J
    (the explicit form's velocity update is stable below 2), and 2 lambda_min(Mbar) / dt [N m s/rad]."""
    def one(q, qd, b):
        t = robot_terms(nominal, q, qd)
        Mbar = t.M + DT * (t.J.T * gains.D) @ t.J
        Li = jnp.linalg.inv(jnp.linalg.cholesky(Mbar))
        S = (t.J.T * (gains.D + DT * gains.K)) @ t.J + b * jnp.eye(nominal.nv)
        return jnp.linalg.eigvalsh(DT * Li @ S @ Li.T)[-1], 2 * jnp.linalg.eigvalsh(Mbar)[0] / DT
    lam, blim = jax.jit(jax.vmap(one))(jnp.asarray(log.q_n), jnp.asarray(log.qd_n), jnp.asarray(log.b))
    return np.asarray(lam), np.asarray(blim)


def damping_forms(nominal, real, paths) -> dict:
    """Eq. (16) implicit vs explicit, JD+CFS, on each path (Fig. 5 nominal; Fig. 8 real, held)."""
    out = {}
    for b0 in (50.0, 166.0):
        g = paper().replace(b0=jnp.asarray(b0))
        for name, (traj, plant) in paths.items():
            cfg = mode("JD+CFS", nric=plant is not None, start="held")
            res = {}
            for form in ("implicit", "explicit"):
                m, log = _fdc(nominal, g, traj, cfg.replace(damping_form=form), plant, every=10)
                res[form] = _row(m)
                if form == "explicit":
                    lam, blim = explicit_damping_stability(nominal, g, log)
                    res[form] |= {"lambda_max": round(float(np.nanmax(lam)), 4),
                                  "b_limit_min": round(float(np.nanmin(blim)), 2)}
            res["explicit_over_implicit_minus_1"] = {
                k: round(res["explicit"][k] / res["implicit"][k] - 1, 5) if res["implicit"][k] else None
                for k in ("pos_err_max_mm", "pos_err_mean_mm", "qd_ratio_max", "qdd_ratio_max")}
            out[f"b0={b0:g}/{name}"] = res
            print(f"b0={b0:g} {name}: diverged {res['explicit']['diverged']}, lambda_max "
                  f"{res['explicit']['lambda_max']}", flush=True)
    return out
