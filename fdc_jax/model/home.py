"""The home posture of an arm, and a well-conditioned one where the model's own is singular.

The home posture anchors what is derived for an arm: the task-space inertia Lambda = (J M^-1 J^T)^-1
the derived gains are sized from (`fdc_jax.control.sizing`), the rotor inertia of the derived real
plant, the start of its generated paths. It is the model's keyframe "home", else the Indy7's home
for a 6-DOF arm, else the model's reference posture qpos0. Many models have no keyframe (a URDF
cannot carry one) and their zero posture is singular (a stretched iiwa, a UR arm at zero), or the
Indy7's home is singular or outside the joint ranges of another 6-DOF arm (a PUMA's wrist at
q5 = -90 deg is aligned). There Lambda does not exist and nothing could be derived.

`home_choice` keeps the model's posture when it is inside the joint ranges (a keyframe is kept
as given) and well conditioned: sigma_min(J) at least `SINGULAR_FRACTION` of the arm's median
sigma_min over postures drawn uniformly in its joint ranges. Otherwise (ours) it takes the
posture nearest to it (Euclidean in joint space) among seeded draws around it and in the ranges
whose sigma_min(J) reaches `GOOD_FRACTION` of that median, and says so. The choice is
deterministic (seeded), computed with MuJoCo C on the compiled model and cached per model.
"""

from __future__ import annotations

import mujoco
import numpy as np

HOME = np.deg2rad([0.0, 0.0, -90.0, 0.0, -90.0, 0.0])  # (6,) Indy7 home posture [rad], tcp pointing down
SINGULAR_FRACTION = 0.05  # the model's home is replaced below this fraction of the median sigma_min(J)
SINGULAR_EVERYWHERE = 1e-9  # median sigma_min(J) of an arm whose joints cannot span a 6-D task anywhere
GOOD_FRACTION = 0.5  # a replacement reaches this fraction of the median sigma_min(J)
N_DRAWS = 512  # postures per family of candidates (uniform in the ranges; near the home; farther)
SEED = 0
MARGIN = 0.05  # fraction of each joint range kept clear by a replacement or a clipped default

_CACHE: dict[tuple, tuple[np.ndarray, str]] = {}


def _ranges(m: mujoco.MjModel, nv: int) -> tuple[np.ndarray, np.ndarray]:
    lim = np.asarray(m.jnt_limited, dtype=bool)[:nv]
    return np.where(lim, m.jnt_range[:nv, 0], -np.pi), np.where(lim, m.jnt_range[:nv, 1], np.pi)


def joint_ranges(robot) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) joint ranges [rad] of the model; +-pi where a joint is unlimited."""
    return _ranges(robot.mj_model(), robot.nv)


def _sigma_min(m: mujoco.MjModel, site: int, Q: np.ndarray) -> np.ndarray:
    d = mujoco.MjData(m)
    jac = np.zeros((6, m.nv))
    out = np.empty(len(Q))
    for i, q in enumerate(Q):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], site)
        out[i] = np.linalg.svd(jac, compute_uv=False)[-1]
    return out


def home_choice(robot) -> tuple[np.ndarray, str]:
    """The arm's home posture and, where it is not the model's own, why (module docstring).

    Args:
      robot: the arm (`fdc_jax.model.robot.Robot`).

    Returns:
      ((nv,) joint angles [rad], NumPy float64; "" where the model's own posture is kept, else one
      phrase naming the model's posture, why it was replaced and the replacement).
    """
    m = robot.mj_model()
    key = (robot.path, robot.site, robot.nv, m.nq)
    if key not in _CACHE:
        _CACHE[key] = _choose(m, robot.site_id, robot.nv)
    q, how = _CACHE[key]
    return q.copy(), how


def _choose(m: mujoco.MjModel, site: int, nv: int) -> tuple[np.ndarray, str]:
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    lo, hi = _ranges(m, nv)
    pad = MARGIN * (hi - lo)
    if k >= 0:
        q0, source = np.array(m.key_qpos[k], dtype=np.float64), "keyframe 'home'"
    else:
        q0, source = (HOME.copy(), "the Indy7's home") if nv == len(HOME) else \
            (np.array(m.qpos0, dtype=np.float64), "qpos0")
    why = ""
    if k < 0 and np.any((q0 < lo) | (q0 > hi)):  # a default outside the joint ranges: into them
        q0, why = np.clip(q0, lo + pad, hi - pad), "outside the joint ranges"
    rng = np.random.default_rng(SEED)
    uniform = rng.uniform(lo, hi, (N_DRAWS, nv))
    typical = float(np.median(_sigma_min(m, site, uniform)))
    s0 = float(_sigma_min(m, site, q0[None])[0])
    if s0 >= SINGULAR_FRACTION * typical or typical < SINGULAR_EVERYWHERE:  # (an arm singular everywhere
        # has no better posture: what it cannot do is said where Lambda is needed, control.sizing)
        return q0, (f"home posture: {source} is {why}, clipped into them: "
                    f"{np.round(np.rad2deg(q0), 1).tolist()} deg" if why else "")
    near = np.clip(q0 + rng.normal(0.0, 1.0, (2 * N_DRAWS, nv)) * np.repeat([0.3, 1.0], N_DRAWS)[:, None],
                   lo + pad, hi - pad)
    cand = np.concatenate([near, uniform])
    s = _sigma_min(m, site, cand)
    ok = np.flatnonzero(s >= GOOD_FRACTION * typical)
    i = int(ok[np.argmin(np.linalg.norm(cand[ok] - q0, axis=1))]) if ok.size else int(np.argmax(s))
    return cand[i], (f"home posture: {source} {np.round(np.rad2deg(q0), 1).tolist()} deg is singular "
                     f"(sigma_min(J) {s0:.2g}, the arm's median {typical:.2g}); fdc_jax takes the nearest "
                     f"well-conditioned posture {np.round(np.rad2deg(cand[i]), 1).tolist()} deg (ours); "
                     f"a keyframe 'home' away from its singularities chooses another")
