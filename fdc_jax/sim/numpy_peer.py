"""The nominal FDC controller step in plain NumPy over MuJoCo C, one trajectory at a time.

This is the peer that the benchmarks measure fdc_jax against (steps per second) and an independent
cross-check of its numbers on the same inputs. It is written the usual way: a Python loop that calls
the MuJoCo C stages for the robot terms and NumPy for the impedance, and shares no code with the
library's controller (benchmarks/peer_numpy.py runs it from the command line). Each step, at state
(q, qd) and target (p_des, R_des, v_des, w_des):

    e = (p_des - p, log(R_des R^T)),  edot = (v_des, w_des) - J qd,  pdot = J qd
    b = b0 exp(-|J|^2 / a^2)                                            (17)
    f_s = K e, saturated per (18)
    SPD (10)-(12):  (M + dt J^T D J + dt b I) qdd
                      = J^T (f_s - dt K_eff pdot + D (edot - dt Jdot qd)) - C qd - b qd
    explicit (22):  M qdd = J^T (f_s + D edot) - C qd - b qd
    nominal plant (5):  q <- q + dt qd,  qd <- qd + dt qdd

Gravity is compensated exactly in the nominal plant, so only C qd = bias(q, qd) - bias(q, 0) enters.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from fdc_jax.control.targets import Trajectory
from fdc_jax.model.robot import NOMINAL_MODEL

DT = 0.0005  # [s] control period (paper section IV)
SITE = "tcp"
HOME_DEG = (0.0, 0.0, -90.0, 0.0, -90.0, 0.0)  # [deg]
QD_MAX = np.deg2rad([159.0, 159.0, 159.0, 159.0, 179.0, 179.0])  # [rad/s], eq. (24)
QDD_MAX = np.deg2rad(np.full(6, 2000.0))  # [rad/s^2], eq. (24)
IMPEDANCES = ("spd", "explicit")
SATURATIONS = ("none", "paper", "continuous")




class PeerTerms(NamedTuple):
    """Everything the impedance needs at one (q, qd), world frame."""

    p: np.ndarray  # (3,) site position [m]
    R: np.ndarray  # (3, 3) site orientation
    J: np.ndarray  # (6, nv) [jacp; jacr]
    Jdot_qd: np.ndarray  # (6,) [jacDot_p qd; jacDot_r qd]
    M: np.ndarray  # (nv, nv) joint-space inertia
    C_qd: np.ndarray  # (nv,) Coriolis and centrifugal torque
    gravity: np.ndarray  # (nv,) gravity torque (not used by the step; for checks)
    det_J: float


class MujocoTerms:
    """Robot terms at (q, qd) from the MuJoCo C pipeline stages, with preallocated buffers."""

    def __init__(self, model_path=None, site: str = SITE):
        self.m = mujoco.MjModel.from_xml_path(str(model_path or NOMINAL_MODEL))
        self.d = mujoco.MjData(self.m)
        self.site_id = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SITE, site)
        if self.site_id < 0:
            raise ValueError(f"site: no site named {site!r} in {model_path or NOMINAL_MODEL}")
        self.site_body = int(self.m.site_bodyid[self.site_id])
        nv = self.m.nv
        if self.m.nq != nv:
            raise ValueError(f"model_path: needs nq == nv (hinge chain), got nq={self.m.nq} nv={nv}")
        self.nv = nv
        self._jacp = np.zeros((3, nv))
        self._jacr = np.zeros((3, nv))
        self._jdp = np.zeros((3, nv))
        self._jdr = np.zeros((3, nv))
        self._M = np.zeros((nv, nv))
        self._g = np.zeros(nv)
        self._bias = np.zeros(nv)

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> PeerTerms:
        m, d = self.m, self.d
        # Position stages: kinematics, COM frames, composite inertia (M).
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_fullM(m, d, self._M)
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site_id)
        # Bias at zero velocity: gravity only.
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._g)
        # Velocity stages at qd: bias = C qd + g, and the Jacobian rate.
        d.qvel[:] = qd
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        p = d.site_xpos[self.site_id].copy()
        mujoco.mj_jacDot(m, d, self._jdp, self._jdr, p, self.site_body)
        J = np.vstack((self._jacp, self._jacr))
        Jdot_qd = np.concatenate((self._jdp @ qd, self._jdr @ qd))
        return PeerTerms(
            p=p,
            R=d.site_xmat[self.site_id].reshape(3, 3).copy(),
            J=J,
            Jdot_qd=Jdot_qd,
            M=self._M.copy(),
            C_qd=self._bias - self._g,
            gravity=self._g.copy(),
            det_J=float(np.linalg.det(J)),
        )




def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector w, |w| in [0, pi], with exp([w]x) = R.

    Series near 0, w = theta / (2 sin theta) vee(R - R^T) in between, and near pi the axis from the
    symmetric part (R + R^T) / 2 - cos(theta) I = (1 - cos(theta)) a a^T, signed by vee(R - R^T).
    """
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # 2 sin(th) a
    cos = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    sin = 0.5 * np.linalg.norm(v)
    th = np.arctan2(sin, cos)
    if th < 1e-5:
        return 0.5 * (1.0 + th * th / 6.0) * v
    if cos > -0.9:
        return (0.5 * th / sin) * v
    S = 0.5 * (R + R.T) - cos * np.eye(3)
    k = int(np.argmax(np.diag(S)))
    axis = S[:, k] / np.linalg.norm(S[:, k])
    if axis @ v < 0.0:
        axis = -axis
    return th * axis


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix exp([w]x) (Rodrigues)."""
    th = float(np.linalg.norm(w))
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + (np.sin(th) / th) * W + ((1.0 - np.cos(th)) / th**2) * (W @ W)




def selective_damping(det_J: float, b0: float, a: float) -> float:
    """Selective joint damping b = b0 exp(-|J|^2 / a^2), eq. (17)."""
    return b0 * np.exp(-(det_J * det_J) / (a * a))


def spring_force(K: np.ndarray, e: np.ndarray, f_cut: float, saturation: str):
    """Spring force f_s and the stiffness K_eff of the implicit -dt K pdot term, eq. (18).

    'none': K e. 'paper' (as printed): K e if ||K e|| < f_cut else f_cut e / ||e||, K_eff = K.
    'continuous': s K e and K_eff = s K with s = min(1, f_cut / ||K e||).
    """
    Ke = K @ e
    if saturation == "none":
        return Ke, K
    n = float(np.linalg.norm(Ke))
    if saturation == "paper":
        if n < f_cut:
            return Ke, K
        return f_cut * e / np.linalg.norm(e), K
    s = 1.0 if n <= f_cut else f_cut / n
    return s * Ke, s * K


def stable_pd_acceleration(t: PeerTerms, qd, f_s, K_eff, D, edot, b, dt):
    """qdd of the SPD controller with implicit joint damping, eqs. (10)-(12), (16)."""
    J = t.J
    pdot = J @ qd
    Mbar = t.M + dt * (J.T @ D @ J)
    Mbar.flat[:: len(qd) + 1] += dt * b  # + dt b I
    rhs = J.T @ (f_s - dt * (K_eff @ pdot) + D @ (edot - dt * t.Jdot_qd)) - t.C_qd - b * qd
    return np.linalg.solve(Mbar, rhs)


def explicit_pd_acceleration(t: PeerTerms, qd, f_s, D, edot, b):
    """qdd of the explicit-Euler PD controller, eq. (22), with joint damping (16)."""
    return np.linalg.solve(t.M, t.J.T @ (f_s + D @ edot) - t.C_qd - b * qd)




def _as_gain(x, name: str, n: int = 6) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape == (n,):
        x = np.diag(x)
    if x.shape != (n, n):
        raise ValueError(f"{name}: expected shape ({n},) or ({n}, {n}), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: contains NaN or inf")
    return x


def _as_series(x, name: str, shape: tuple) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != len(shape) + 1 or x.shape[1:] != shape:
        raise ValueError(f"{name}: expected shape (T, {', '.join(map(str, shape))}), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: contains NaN or inf")
    return x


def peer_rollout(q0, p_des, R_des, v_des, w_des, K, D, b0, a, f_cut, impedance="spd",
                 joint_damping=True, saturation="none", dt=DT, model_path=None, qd0=None,
                 terms: MujocoTerms | None = None) -> dict:
    """Run the nominal FDC loop over T target samples; return the per-step log and the metrics.

    Targets are (T, 3), (T, 3, 3), (T, 3), (T, 3) in the world frame. K and D are (6,) diagonals or
    (6, 6). Entry k of the log is the state (q, qd) the step k sees, its qdd, pose error and |J|.
    A rollout that goes non-finite stops there: the rest of its log is NaN, so are the error and
    ratio metrics, and `diverged` is True.
    """
    if impedance not in IMPEDANCES:
        raise ValueError(f"impedance: expected one of {IMPEDANCES}, got {impedance!r}")
    if saturation not in SATURATIONS:
        raise ValueError(f"saturation: expected one of {SATURATIONS}, got {saturation!r}")
    if not dt > 0:
        raise ValueError(f"dt: must be positive, got {dt}")
    if saturation != "none" and not f_cut > 0:
        raise ValueError(f"f_cut: must be positive with saturation={saturation!r}, got {f_cut}")
    if joint_damping and not (b0 >= 0 and a > 0):
        raise ValueError(f"b0, a: need b0 >= 0 and a > 0, got b0={b0}, a={a}")
    K = _as_gain(K, "K")
    D = _as_gain(D, "D")
    p_des = _as_series(p_des, "p_des", (3,))
    T = len(p_des)
    R_des = _as_series(R_des, "R_des", (3, 3))
    v_des = _as_series(v_des, "v_des", (3,))
    w_des = _as_series(w_des, "w_des", (3,))
    for name, x in (("R_des", R_des), ("v_des", v_des), ("w_des", w_des)):
        if len(x) != T:
            raise ValueError(f"{name}: has {len(x)} samples, p_des has {T}")
    terms = terms or MujocoTerms(model_path)
    nv = terms.nv
    q = np.array(q0, dtype=float)
    qd = np.zeros(nv) if qd0 is None else np.array(qd0, dtype=float)
    if q.shape != (nv,) or qd.shape != (nv,):
        raise ValueError(f"q0, qd0: expected shape ({nv},), got {q.shape}, {qd.shape}")

    log = {k: np.full((T, n), np.nan) for k, n in
           (("q", nv), ("qd", nv), ("qdd", nv), ("e_pos", 3), ("e_rot", 3))}
    log["det_J"] = np.full(T, np.nan)
    log["b"] = np.full(T, np.nan)
    log["spring_force_norm"] = np.full(T, np.nan)
    diverged = False
    with np.errstate(all="ignore"):
        for k in range(T):
            t = terms(q, qd)
            e = np.concatenate((p_des[k] - t.p, so3_log(R_des[k] @ t.R.T)))
            edot = np.concatenate((v_des[k], w_des[k])) - t.J @ qd
            b = selective_damping(t.det_J, b0, a) if joint_damping else 0.0
            f_s, K_eff = spring_force(K, e, f_cut, saturation)
            if impedance == "spd":
                qdd = stable_pd_acceleration(t, qd, f_s, K_eff, D, edot, b, dt)
            else:
                qdd = explicit_pd_acceleration(t, qd, f_s, D, edot, b)
            log["q"][k], log["qd"][k], log["qdd"][k] = q, qd, qdd
            log["e_pos"][k], log["e_rot"][k] = e[:3], e[3:]
            log["det_J"][k], log["b"][k] = t.det_J, b
            log["spring_force_norm"][k] = np.linalg.norm(f_s)
            if not np.isfinite(qdd.sum() + e.sum()):
                diverged = True
                break
            # Nominal plant, explicit Euler, eq. (5).
            q = q + dt * qd
            qd = qd + dt * qdd
    log["q_final"], log["qd_final"] = q, qd
    log["metrics"] = rollout_metrics(log, diverged)
    return log


def peer_rollout_trajectory(traj: Trajectory, K, D, b0, a, f_cut, **kw) -> dict:
    """`peer_rollout` on an fdc_jax `Trajectory` (its q0, p, R, v, w; accelerations unused)."""
    dt = float(traj.t[1] - traj.t[0]) if len(traj.t) > 1 else DT
    kw.setdefault("dt", dt)
    return peer_rollout(np.asarray(traj.q0), np.asarray(traj.p), np.asarray(traj.R),
                        np.asarray(traj.v), np.asarray(traj.w), K, D, b0, a, f_cut, **kw)


def rollout_metrics(log: dict, diverged: bool = False) -> dict:
    """Tracking errors (max and mean over all steps, the first included) and limit ratios (24)."""
    with np.errstate(all="ignore"):
        pos = 1e3 * np.linalg.norm(log["e_pos"], axis=1)  # [mm]
        rot = np.rad2deg(np.linalg.norm(log["e_rot"], axis=1))  # [deg]
        return dict(
            pos_err_max_mm=float(np.max(pos)),
            pos_err_mean_mm=float(np.mean(pos)),
            rot_err_max_deg=float(np.max(rot)),
            rot_err_mean_deg=float(np.mean(rot)),
            qd_ratio_max=float(np.max(np.abs(log["qd"]) / QD_MAX)),
            qdd_ratio_max=float(np.max(np.abs(log["qdd"]) / QDD_MAX)),
            pos_err_final_mm=float(pos[-1]),
            diverged=bool(diverged or not np.all(np.isfinite(pos))),
        )




def paper_gains(f_cut: float = 100.0, dt: float = DT) -> dict:
    """Gains of eq. (23) with selective damping b0 = 50, a = 1/25 and the given f_cut [N]."""
    K = 1e6 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30])
    return dict(K=K, D=30 * dt * K, b0=50.0, a=1 / 25, f_cut=f_cut)


def home_q() -> np.ndarray:
    """The home posture (0, 0, -90, 0, -90, 0) deg, in rad."""
    return np.deg2rad(HOME_DEG)


def regulation_targets(q0, offset, steps: int, terms: MujocoTerms | None = None) -> dict:
    """Constant target: the tcp pose at q0 translated by `offset` [m], orientation unchanged."""
    terms = terms or MujocoTerms()
    t = terms(np.asarray(q0, float), np.zeros(terms.nv))
    p = t.p + np.asarray(offset, float)
    return dict(p_des=np.tile(p, (steps, 1)), R_des=np.tile(t.R, (steps, 1, 1)),
                v_des=np.zeros((steps, 3)), w_des=np.zeros((steps, 3)))


def regulation_run(terms: MujocoTerms | None = None, steps: int = 4000, f_cut: float = 100.0,
                   offset=(0.05, 0.05, 0.05)):
    """The benchmarks' peer problem as a callable: () -> the log of `peer_rollout` of SPD + JD +
    continuous saturation with `paper_gains(f_cut)` from `home_q` to the tcp pose moved by `offset` [m]."""
    terms = terms or MujocoTerms()
    q0 = home_q()
    tgt = regulation_targets(q0, offset, steps, terms)
    g = paper_gains(f_cut)
    return lambda: peer_rollout(q0, **tgt, **g, impedance="spd", joint_damping=True, saturation="continuous",
                                terms=terms)
