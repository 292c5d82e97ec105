"""`RobotTerms` from MuJoCo C: the independent reference the chain and MJX backends are checked against.

tests/model/test_robot.py checks `robot_terms` against `mujoco_terms` at `random_states`, within
`TOL_F64` in float64 and `RTOL_F32` in float32; benchmarks/gpu/terms_check.py repeats that check on
a GPU. `mujoco_terms` calls MuJoCo C's own stages (mj_forward, mj_jacSite, mj_jacDot, mj_fullM,
qfrc_bias) and shares no code with `fdc_jax.model.terms`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from fdc_jax.model.robot import RobotTerms

Q_MAX = 3.0  # [rad] inside the +-175 deg limits, so no MuJoCo limit constraint is active
QD_MAX = 2.0  # [rad/s] about the rated joint speeds
TOL_F64 = 1e-10  # every RobotTerms field vs MuJoCo C in float64 [m, rad, kg m^2, N m, m/s^2]
RTOL_F32 = 1e-5
"""float32 terms vs float64 MuJoCo C, relative to the largest entry of each term over the batch.

float32 rounds to u = 2^-24 = 6e-8 relative. Each term composes seven link transforms and sums
over eight bodies, and every step rounds relative to its operands, which are as large as the term
itself, so an error of some tens of u is expected. 1e-5, about 170 u, leaves room for other CPUs
and compilers (fused multiply-adds, reassociation) and still catches a term computed with less
than float32 precision (a constant written to four digits, a float16 or bfloat16 step).
"""


def random_states(seed: int, n: int, nv: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """n states (q, qd), each (n, nv), uniform in [-Q_MAX, Q_MAX] and [-QD_MAX, QD_MAX]."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-Q_MAX, Q_MAX, (n, nv)), rng.uniform(-QD_MAX, QD_MAX, (n, nv))


def mujoco_terms(m: mujoco.MjModel, q, qd, site: str = "tcp") -> RobotTerms:
    """The RobotTerms fields from MuJoCo C at the rows of q and qd (numpy, one row per state):
    mj_forward, mj_jacSite, mj_jacDot, mj_fullM, qfrc_bias (det_J: det J, or sqrt(det(J J^T)) for a
    redundant arm)."""
    d = mujoco.MjData(m)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
    nv = m.nv
    rows = []
    for qi, qdi in zip(np.atleast_2d(q), np.atleast_2d(qd)):
        d.qpos[:], d.qvel[:] = qi, qdi
        mujoco.mj_forward(m, d)
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, sid)
        djacp, djacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacDot(m, d, djacp, djacr, d.site_xpos[sid], m.site_bodyid[sid])
        M = np.zeros((nv, nv))
        mujoco.mj_fullM(m, d, M)
        bias = d.qfrc_bias.copy()
        p, R = d.site_xpos[sid].copy(), d.site_xmat[sid].reshape(3, 3).copy()
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        J = np.vstack([jacp, jacr])
        det_J = np.linalg.det(J) if nv == 6 else np.sqrt(max(np.linalg.det(J @ J.T), 0.0))  # round-off < 0 at a singularity
        rows.append(RobotTerms(p=p, R=R, J=J, Jdot_qdot=np.concatenate([djacp @ qdi, djacr @ qdi]),
                               M=M, coriolis=bias - d.qfrc_bias, gravity=d.qfrc_bias.copy(), det_J=det_J))
    return RobotTerms(*(np.stack(f) for f in zip(*rows)))
