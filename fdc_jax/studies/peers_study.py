"""FDC (governor) beside its peers on random singular crossings of the Indy7, UR5e and Panda: the
paths (`crossings`) and one arm's rows (`run_arm`) of `studies/peers_compare.py`.

Per arm, kind and speed (one pass of 1.0, 0.6 or 0.3 s in 1.2 s), `singular_line`s through singular
postures of the models' comments (Indy7: its random family's), at 0.5x and 1x the arm's limits, on
the nominal plant or on the arm's real plant (`real_plant_for`) driven through NRIC toward each
controller's joint reference (FDC's: its nominal robot). FDC: `recommendation` for the limits
(JD+CFS, governor "clip", margin 0.95); QP peers: 0.95 x the same limits, on the real plant FDC's
NRIC gains (`qp_peer_gains`); the other peers their documented gains for the plant. Wall per path:
a vmapped batch / its size, compile apart; Pink and Drake path by path (Python loop plus replay).
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

from fdc_jax.control import baselines as B
from fdc_jax.control.baselines.qp_ik import joint_ranges
from fdc_jax.control.limits import limits_beside, load_limits, paper_limits
from fdc_jax.model.real_plant import real_plant_for
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.model.terms import robot_terms
from fdc_jax.sim.metrics import within_limits
from fdc_jax.sim.qp_peers import simulate_qp, simulate_recorded
from fdc_jax.sim.rollout import simulate, simulate_baseline
from fdc_jax.sim.trajectories import KINDS, SingularSpec, nonsingular, random_singular_specs, singular_line, stack
from fdc_jax.sim.trajectories.arm_paths import arm_families
from fdc_jax.studies.peer_gains import qp_peer_gains
from fdc_jax.studies.recommended import recommendation

DT, DURATION, MOVES, SCALES = 5e-4, 1.2, (1.0, 0.6, 0.3), (0.5, 1.0)  # [s], [s], [s] per pass, x limits
SPEEDS = (0.3, 0.6, 0.9)  # another arm's crossings: peak joint rate / its limits


def _ur_shoulder(q, a2=-0.425, a3=-0.3922, d5=0.0997):  # q2 zeroing a2 c2 + a3 c23 + d5 s234 (models/ur5e.xml)
    A = a2 + a3 * np.cos(q[2]) + d5 * np.sin(q[2] + q[3])  # A cos q2 + B sin q2 = 0, DH numbers [m]
    B_ = -a3 * np.sin(q[2]) + d5 * np.cos(q[2] + q[3])
    q[1] = np.arctan2(A, -B_)
    return q


POSTURES = {  # singular postures (models/*.xml comments): kind -> (set the singular joints, crossing joint)
    "ur5e": {"elbow": (lambda q: q.__setitem__(2, 0.0) or q, 2), "wrist": (lambda q: q.__setitem__(4, 0.0) or q, 4),
             "shoulder": (_ur_shoulder, 1)},
    "panda": {"elbow": (lambda q: (q.__setitem__(3, -np.arctan(0.0825 / 0.316) - np.arctan(0.0825 / 0.384)),
                                   q.__setitem__(4, 0.0)) and q, 3),  # q4 = -26.757 deg exactly: the stretch
              "shoulder": (lambda q: (q.__setitem__(1, 0.0), q.__setitem__(2, np.sign(q[2]) * np.pi / 2),
                                      q.__setitem__(4, 0.0)) and q, 1)},
}
FREE = {"ur5e": [(-90, 90), (-150, -30), (-150, 150), (-150, 150), (30, 150), (-90, 90)],
        "panda": [(-90, 90), (-60, 60), (-60, 60), (-150, -60), (-60, 60), (30, 150), (-90, 90)]}  # [deg]


def crossings(arm, robot, kinds, n, rng):
    out, (lo, hi) = [], joint_ranges(robot)
    for kind in kinds:
        for t_move in MOVES:
            t0, got = round((DURATION - t_move) / 2 / DT) * DT, 0
            while got < n:
                if kind == "none":  # away from singularities: a figure-eight about home, 0.6 / t_move x its size
                    amp, tilt = np.array([.04, .075, .02]) * rng.uniform(.5, 1.2, 3) * .6 / t_move, rng.uniform(2, 10, 2)
                    out.append((kind, t_move, nonsingular(robot, DURATION, DT, tuple(amp), tuple(tilt), 0.3)))
                    got += 1
                    continue
                if arm == "indy7":
                    spec = random_singular_specs(int(rng.integers(1 << 30)), 1, DURATION, DT, robot, (kind,))[0]
                    spec = spec._replace(c=np.zeros(6))
                else:
                    setter, j = POSTURES[arm][kind]
                    q = setter(np.deg2rad([rng.uniform(*b) for b in FREE[arm]]))
                    sv = np.linalg.svd(np.asarray(robot_terms(robot, q, 0 * q).J), compute_uv=False)
                    if sv[-1] > 1e-9 * sv[0]:
                        continue  # not singular (guards the posture rules; w = sqrt(det J J^T) is ~1e-8 there)
                    d = np.deg2rad(rng.uniform(-15, 15, robot.nv))
                    d[j] = np.deg2rad(rng.choice([-1, 1]) * rng.uniform(15, 30))
                    spec = SingularSpec(kind, q, d, np.zeros(robot.nv), 0.0, 1.0, 1)
                try:
                    traj = singular_line(robot, spec._replace(t_start=t0, t_move=t_move, passes=1), DURATION, DT)
                except ValueError:
                    continue  # start out of reach: redraw
                if np.any(traj.q0 < lo + 0.05) or np.any(traj.q0 > hi - 0.05):
                    continue  # starts outside (or within 3 deg of) the joint ranges: redraw
                out.append((kind, t_move, traj))
                got += 1
    return out


def own_arm_crossings(robot, limits, n, seed):
    """Any other arm: `n` crossings of each singular kind `find_singularities` finds (at most four), at
    each fraction of `SPEEDS` of its limits (`arm_families`), as (kind, speed fraction, path)."""
    return [(p.kind, f, p.traj) for f in SPEEDS
            for p in arm_families(robot, limits, seed, per_kind=n, duration=DURATION, speed_fraction=f, dt=DT,
                                  families=("crossing",))]


def arm_model(arm: str) -> Path:
    """The model file of `arm`: an MJCF or URDF path as given, else the name of a model in `models/`."""
    return Path(arm) if arm.endswith((".xml", ".urdf")) else MODELS_DIR / f"{arm}.xml"


def run_arm(arm, n, rng, names, kinds, plant="nominal"):
    """One arm's rows: `arm` a name of `POSTURES` or "indy7" (the written-out crossings), or the path of
    any arm's MJCF or URDF with `<model>_limits.json` beside it (`own_arm_crossings`)."""
    own = arm.endswith((".xml", ".urdf"))
    robot = load_robot(arm_model(arm))
    real = real_plant_for(robot)[0] if plant == "real" else None
    base = paper_limits() if arm == "indy7" else load_limits(limits_beside(robot.path), nv=robot.nv)
    if own:
        paths, arm = own_arm_crossings(robot, base, n, int(rng.integers(1 << 30))), Path(arm).stem
    else:
        paths = crossings(arm, robot, [k for k in kinds if k in ("none", *(POSTURES.get(arm) or KINDS))], n, rng)
    trajs = stack([p[2] for p in paths for _ in SCALES])
    lim = jax.tree_util.tree_map(lambda *x: np.stack(x), *(lims := [base.scaled(s) for _ in paths for s in SCALES]))
    rows, b, T = [], len(lims), int(trajs.t.shape[-1])  # decimation T: one log sample, all metrics
    for name in names:
        if name == "fdc+governor":
            recs = [recommendation(x, robot) for x in lims]
            g = jax.tree_util.tree_map(lambda *x: np.stack(x), *[r.gains for r in recs])
            config = recs[0].config.replace(nric=real is not None)
            f = jax.vmap(lambda g, tr, li: simulate(robot, g, tr, config, li, real=real, decimation=T)[0])
        elif name == "qp":
            g = jax.tree_util.tree_map(lambda *x: np.stack(x), *[qp_peer_gains(x, robot, real is not None) for x in lims])
            f = jax.vmap(lambda g, tr, li: simulate_qp(robot, g, tr, li, real=real, decimation=T)[0])
        elif name not in ("pink", "drake"):
            g0 = B.default_gains(name, plant=plant, robot=robot)
            g = jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (b,) + np.shape(x)), g0)
            f = jax.vmap(lambda g, tr, li, nm=name: simulate_baseline(nm, robot, g, tr, li, real=real, decimation=T)[0])
        if name in ("pink", "drake"):  # a Python loop per path, then the jitted replay
            ms, wall, comp = [], 0.0, 0.0
            for i, x in enumerate(lims):
                tr = jax.tree_util.tree_map(lambda a: a[i], trajs)
                t = time.perf_counter()
                gx = qp_peer_gains(x, robot, real is not None)
                ms.append(jax.device_get(simulate_recorded(name, robot, gx, tr, x, real=real, decimation=T)[0]))
                (comp := comp + (time.perf_counter() - t)) if i == 0 else (wall := wall + time.perf_counter() - t)
            m = jax.tree_util.tree_map(lambda *x: np.stack(x), *ms)
            per_path = wall / max(b - 1, 1)
        else:
            t = time.perf_counter()
            compiled = jax.jit(f).lower(g, trajs, lim).compile()
            comp, t = time.perf_counter() - t, time.perf_counter()
            m = jax.block_until_ready(compiled(g, trajs, lim))
            per_path = (time.perf_counter() - t) / b
        inside = within_limits((m := jax.device_get(m)).diverged, m.qd_ratio_max, m.qdd_ratio_max)
        for i, (kind, t_move, _) in enumerate(p for p in paths for _ in SCALES):
            speed = {"speed_fraction": t_move, "t_move_s": None} if own else {"t_move_s": t_move}
            rows.append(dict(arm=arm, plant=plant, controller=name, kind=kind, **speed, scale=SCALES[i % len(SCALES)],
                             inside=bool(inside[i]), diverged=bool(m.diverged[i]),
                             pos_mean_mm=float(m.pos_err_mean_mm[i]), pos_max_mm=float(m.pos_err_max_mm[i]),
                             rot_mean_deg=float(m.rot_err_mean_deg[i]), time_outside_s=float(m.time_outside_s[i]),
                             peak_ratio=float(max(m.qd_ratio_max[i], m.qdd_ratio_max[i])),
                             wall_per_path_s=per_path, compile_s=comp))
        print(f"{arm} {plant} {name}: {inside.mean():.0%} inside, {np.mean(m.pos_err_mean_mm):.2f} mm mean, "
              f"{per_path * 1e3:.1f} ms/path (compile {comp:.0f} s)", flush=True)
    return rows
