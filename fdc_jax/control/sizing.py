"""Gains sized to an arm and its limits: OUR rule, not the paper's (the paper gives the Indy7's values only).

The rule reads the arm's model (its task-space inertia, joint inertias and the distribution of its
singularity measure |J| over the joint ranges) and its joint limits, and sizes every gain of eqs.
(10)-(18) and (6) from them. With Lambda = (J M^-1 J^T)^-1 and M at the home posture, |J| = |det J|
(6-DOF) or w = sqrt(det J J^T) (nv > 6) over postures q drawn uniformly in the joint ranges,
Lambda-bar the mean of Lambda's position (orientation) diagonal at home, Lambda~ the median over the
drawn q of the geometric mean of Lambda(q)'s position (orientation) diagonal, and qd_max, qdd_max
the limits (min / max over joints):

.. math::

    K_{pos} = \\omega^2 \\min(\\bar\\Lambda_{pos}, \\tilde\\Lambda_{pos}), \\quad
    K_{rot} = \\omega^2 \\min(\\bar\\Lambda_{rot}, \\tilde\\Lambda_{rot}), \\quad D = r\\,\\Delta t\\,K

    a = c_a\\, Q_p(|J|), \\qquad
    f_{cut} = c_f\\, \\bar\\Lambda_{pos} \\min_i \\ddot q_{max,i}, \\qquad
    b_0 = c_b\\, \\max_i M_{ii}\\, \\frac{\\min_i \\ddot q_{max,i}}{\\min_i \\dot q_{max,i}}

    K_{a,i} = s\\, g_i\\, \\frac{\\tilde m_i}{\\Delta t}, \\quad
    g_i = \\min\\Big(w_n \\Delta t \\frac{M_{ii}(q_h)}{\\tilde m_i}, \\rho_j\\Big), \\quad
    s = \\min\\Big(1, \\frac{\\rho}{\\kappa \\max_i g_i}\\Big), \\quad
    \\tilde m_i = \\min_q \\frac{1}{(M(q)^{-1})_{ii}}, \\quad
    \\kappa = \\max_q \\lambda_{max}\\big(D_q^{1/2} M(q)^{-1} D_q^{1/2}\\big), \\quad
    D_q = \\mathrm{diag}\\big(1 / (M(q)^{-1})_{ii}\\big)

    K_p = w_n / 10, \\quad K_i = K_p^2 / 4

- K, D: a task-space bandwidth omega on the arm's end-effector inertia at home (a spring of natural
  frequency omega on it), capped at its typical inertia over the workspace Lambda~; D = r dt K keeps
  the stable PD's condition D > dt K of eq. (12) for r > 1. Lambda grows without bound towards a
  singularity, so at a home near one (a model whose keyframe is singular, `fdc_jax.model.home`) it
  would size a stiffness several times the arm's typical one; the cap holds K there.
- a: the width of eq. (17)'s bump in the arm's own units of |J| [m^3 for 6 DOF], a multiple of a
  quantile of |J| over the workspace, so b = b0 exp(-|J|^2/a^2) acts only near singular postures.
- f_cut: the force of eq. (18) that gives the end-effector's own inertia Lambda_pos the acceleration
  the tightest joint allows at a lever of c_f [m] (Lambda_pos qdd_min c_f): the saturated spring
  then asks for an acceleration in proportion to the limits (half the limits, half the force).
- b0: the joint damping that stops the arm's heaviest joint (inertia max M_ii) from the tightest
  speed limit within the time qd_min / qdd_min the tightest acceleration limit allows, times c_b.
  It follows the limits' ratio only: the same b0 at 0.5x the limits.
- NRIC (eq. 6): the H-infinity-PID tuning rule of docs/paper.md's Table I section, one velocity-loop
  bandwidth w_n on every joint, Ka = w_n M_ii(q_h) with M the inertia of the plant NRIC drives: a
  real-plant model where one is given, else the real plant derived from the nominal model
  (`fdc_jax.model.real_plant`). (Sized to the nominal M, a wrist whose real inertia is several
  times the model's, a payload on a light flange, gets a loop of a few rad/s.) The loop is
  explicit: per period the velocity error maps as I - dt A^-1 Ka, A = M(q) plus the implicit
  friction slope (A >= M), so it is stable while dt lambda_max(M(q)^-1 Ka) < 2. Two bounds keep it
  there, over the postures drawn for |J| and home, on the plant and on it with its payload body
  emptied (m~ and kappa, `ArmSizing.m_eff` and `nric_coupling`): each joint's loop gain at its
  lightest, dt Ka_i / m~_i, is at most rho_j = `NRIC_JOINT_GAIN` (0.5), so a joint whose
  inertia the payload multiplies keeps a stable gain without it and the other joints keep theirs;
  then a common scale s for the coupling. Guarantee: lambda_max(M^-1 Ka) = lambda_max(H N H) with
  N = D^1/2 M^-1 D^1/2 and H^2 = diag(Ka_i (M^-1)_ii), so dt lambda_max(M(q)^-1 Ka) <= kappa
  max_i dt Ka_i / m~_i <= rho = `NRIC_LOOP_GAIN` (1.0) at every drawn posture. Kp = w_n / 10,
  Ki = Kp^2 / 4 (critically damped, inside Kp^2 > 2 Ki).

The constants (omega, r, c_a, p, c_f, c_b, w_n) are ours, fitted on studies of several arms
(studies/sizing_fit.py); `RULE` names the version, and every output that uses the rule says so.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import DT
from fdc_jax.control.gains import Gains, make_gains
from fdc_jax.control.limits import Limits
from fdc_jax.model.home import joint_ranges
from fdc_jax.model.robot import Robot
from fdc_jax.model.terms import robot_terms

RULE = "fdc_jax.sizing/3"  # the rule's version, recorded in every gains file (2: Ka's loop bound; 3: K capped at Lambda~)
NRIC_LOOP_GAIN = 1.0  # rho: the largest dt lambda_max(M(q)^-1 Ka) allowed over the workspace (stable below 2)
NRIC_JOINT_GAIN = 0.5  # rho_j: the largest dt Ka_i (M(q)^-1)_ii of one joint, at its lightest
NRIC_INPUTS = ("m_nric", "m_eff", "nric_coupling")  # the `ArmSizing` fields of the plant NRIC drives (Ka only)
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)  # quantiles of |J| the sizing records
N_SAMPLES = 512  # postures drawn in the joint ranges
SEED = 0  # of the posture draw


class SizingConstants(NamedTuple):
    """The free constants of the rule (ours, fitted on several arms)."""

    bandwidth: float  # omega [rad/s]
    damping_ratio: float  # r of D = r dt K (> 1)
    a_quantile: float  # p of Q_p(|J|)
    a_scale: float  # c_a
    f_cut_scale: float  # c_f [m]
    b0_scale: float  # c_b
    nric_bandwidth: float  # w_n [1/s]


# omega: the paper's K_pos = 1e6 N/m of eq. (23) over the Indy7's mean Lambda_pos at home (9.8 kg),
# rounded; r = 30 as eq. (23); w_n = 400 1/s, the NRIC bandwidth of the Table I error budget
# (docs/paper.md); c_a, c_f, c_b fitted by studies/sizing_fit.py (the fit and its cross-validation:
# docs/studies.md, question 8).
FITTED = SizingConstants(bandwidth=320.0, damping_ratio=30.0, a_quantile=0.5, a_scale=0.595,
                         f_cut_scale=7.5, b0_scale=1.78, nric_bandwidth=400.0)


class ArmSizing(NamedTuple):
    """What the rule reads from an arm and its limits (NumPy float64)."""

    lambda_home: np.ndarray  # (6,) diag of Lambda at home: [kg] x3, [kg m^2] x3
    lambda_typical: np.ndarray  # (2,) Lambda~: median over the drawn postures of the geometric mean of Lambda's
    # position and orientation diagonals [kg], [kg m^2] (postures where J M^-1 J^T is singular left out)
    m_home: np.ndarray  # (nv,) diag of M at home [kg m^2]
    m_nric: np.ndarray  # (nv,) diag of M at home of the plant NRIC drives (real if given) [kg m^2]
    m_eff: np.ndarray  # (nv,) that plant's least effective joint inertia, min over postures of 1 / (M(q)^-1)_ii
    nric_coupling: float  # kappa: max over postures of lambda_max of M(q)^-1 scaled to a unit diagonal (1 to nv)
    accel_per_force: np.ndarray  # (nv,) |(M^-1 J^T)_{i,1:3}| at home [rad/s^2 / N] (recorded, unused in v1)
    measure_quantiles: np.ndarray  # (len(QUANTILES),) of |J| over the drawn postures
    measure_min: float  # smallest |J| drawn
    q_least: np.ndarray  # (nv,) the drawn posture of smallest |J| [rad]
    qd_max: np.ndarray  # (nv,) [rad/s]
    qdd_max: np.ndarray  # (nv,) [rad/s^2]
    q_home: np.ndarray  # (nv,) [rad]

    def to_dict(self) -> dict:
        """JSON-ready inputs (lists of floats)."""
        d = {k: np.asarray(v, dtype=float).tolist() for k, v in self._asdict().items()}
        d["quantiles"] = list(QUANTILES)
        return d


@jax.jit
def _terms_at(robot: Robot, q: jax.Array):
    t = robot_terms(robot, q, jnp.zeros_like(q), backend="chain")
    return t.J, t.M, t.det_J


_terms_many = jax.jit(jax.vmap(_terms_at, in_axes=(None, 0)))


def plant_inertias(robot: Robot, Q) -> np.ndarray:
    """M(q) (len(Q), nv, nv) of `robot` at the rows of Q by MuJoCo C (`mujoco_terms`: float64, rotor
    inertia included, no program to compile per plant), and again with its body "payload" emptied where it
    has one."""
    import copy

    import mujoco

    from fdc_jax.model.mujoco_reference import mujoco_terms
    models = [robot.mj_model()]
    pid = mujoco.mj_name2id(models[0], mujoco.mjtObj.mjOBJ_BODY, "payload")
    if pid >= 0:
        models.append(copy.deepcopy(models[0]))
        models[1].body_mass[pid], models[1].body_inertia[pid] = 0.0, 0.0
    Q = np.atleast_2d(Q)
    return np.concatenate([mujoco_terms(m, Q, np.zeros_like(Q), robot.site).M for m in models])


def loop_gain(M: np.ndarray, Ka, dt: float = DT) -> float:
    """max over the inertias M (k, nv, nv) of dt lambda_max(M^-1 diag(Ka)): NRIC's explicit velocity loop is
    stable below 2 (module docstring)."""
    return float(np.max(np.linalg.eigvals(dt * np.linalg.solve(M, np.diag(np.asarray(Ka, np.float64)))).real))


def nric_loop_inputs(M: np.ndarray) -> tuple[np.ndarray, float]:
    """(m_eff, kappa) of the inertias M (k, nv, nv): m_eff_i = min_k 1 / (M_k^-1)_ii, the least inertia
    joint i presents with the others free; kappa = max_k lambda_max(D_k^1/2 M_k^-1 D_k^1/2), D_k =
    diag(1 / (M_k^-1)_ii): M^-1 scaled to a unit diagonal, 1 for decoupled joints, at most nv."""
    Minv = np.linalg.inv(M)
    d = np.sqrt(np.einsum("kii->ki", Minv))
    kappa = float(np.max(np.linalg.eigvalsh(Minv / (d[:, :, None] * d[:, None, :]))))
    return 1.0 / np.max(d ** 2, axis=0), kappa


def typical_inertia(J: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Lambda~ (2,): over the postures of J (k, 6, nv) and M (k, nv, nv), the median of the geometric mean of
    Lambda = (J M^-1 J^T)^-1's position and orientation diagonals [kg], [kg m^2]; postures where J M^-1 J^T
    is singular (condition number over 1e12) are left out.

    Raises:
      ValueError: where every posture is singular.
    """
    JMJ = J @ np.linalg.solve(M, np.swapaxes(J, 1, 2))
    ok = np.linalg.cond(JMJ) < 1e12
    if not ok.any():
        raise ValueError("J M^-1 J^T is singular at every drawn posture: the arm cannot move its end effector in 6-D")
    diag = np.log(np.einsum("kii->ki", np.linalg.inv(JMJ[ok])))
    return np.exp(np.median([diag[:, :3].mean(1), diag[:, 3:].mean(1)], axis=1))


def arm_sizing(robot: Robot, limits: Limits, n_samples: int = N_SAMPLES, seed: int = SEED,
               q_home=None, real: Robot | None = None) -> ArmSizing:
    """The rule's inputs for `robot` and `limits` (home posture: `fdc_jax.model.ik.home_posture`).

    Args:
      robot: the arm.
      limits: its joint limits.
      n_samples: postures drawn uniformly in the joint ranges for the quantiles of |J|.
      seed: of that draw.
      q_home: (nv,) home posture [rad] (default: the model's).
      real: the plant NRIC drives, whose joint inertia at home sizes Ka (default: the nominal `robot`;
        `fdc_jax.studies.recommended.recommendation` passes the real plant).

    Returns:
      The `ArmSizing`.

    Raises:
      ValueError: if the limits do not match the arm or the home posture is singular.
    """
    from fdc_jax.model.ik import home_posture
    if limits.nv != robot.nv:
        raise ValueError(f"limits have {limits.nv} joints, the arm {robot.nv}")
    if n_samples < 16:
        raise ValueError(f"n_samples must be >= 16, got {n_samples}")
    qh = np.asarray(home_posture(robot) if q_home is None else q_home, dtype=np.float64)
    J, M, _ = (np.asarray(x, dtype=np.float64) for x in _terms_at(robot, jnp.asarray(qh)))
    G = np.linalg.solve(M, J.T)  # (nv, 6) joint acceleration per unit task force
    JMJ = J @ G
    if np.linalg.cond(JMJ) > 1e12:
        raise ValueError(f"the home posture q = {np.round(np.rad2deg(qh), 1).tolist()} deg is singular: Lambda = "
                         f"(J M^-1 J^T)^-1 does not exist there; give the model a keyframe named 'home' at a "
                         f"posture away from its singularities (fdc_jax.model.home)")
    lam = np.linalg.inv(JMJ)
    lo, hi = joint_ranges(robot)
    Q = np.random.default_rng(seed).uniform(lo, hi, size=(n_samples, robot.nv))
    JQ, MQ, det = (np.asarray(x, dtype=np.float64)
                   for x in _terms_many(robot, jnp.asarray(Q, dtype=jnp.asarray(J).dtype)))
    measure = np.abs(det)
    i = int(np.argmin(measure))
    plant = robot if real is None else real
    M_plant = plant_inertias(plant, np.vstack([qh, Q]))  # home first
    m_eff, kappa = nric_loop_inputs(M_plant)
    return ArmSizing(lambda_home=np.diag(lam).copy(), lambda_typical=typical_inertia(JQ, MQ),
                     m_home=np.diag(M).copy(), m_nric=np.diag(M_plant[0]).copy(),
                     m_eff=m_eff, nric_coupling=kappa,
                     accel_per_force=np.linalg.norm(G[:, :3], axis=1),
                     measure_quantiles=np.quantile(measure, QUANTILES), measure_min=float(measure[i]),
                     q_least=Q[i], qd_max=np.asarray(limits.qd_max, dtype=np.float64),
                     qdd_max=np.asarray(limits.qdd_max, dtype=np.float64), q_home=qh)


def sized_values(s: ArmSizing, c: SizingConstants = FITTED, dt: float = DT) -> dict:
    """The formulas of the module docstring on `s` at control period dt (Python floats / lists, no validation)."""
    p = list(QUANTILES).index(c.a_quantile) if c.a_quantile in QUANTILES else None
    q = s.measure_quantiles[p] if p is not None else None
    if q is None:
        raise ValueError(f"a_quantile must be one of {QUANTILES}, got {c.a_quantile}")
    home = np.mean(s.lambda_home[:3]), np.mean(s.lambda_home[3:])  # capped at the typical inertia
    k_pos, k_rot = (c.bandwidth ** 2 * float(min(h, t)) for h, t in zip(home, s.lambda_typical))  # [N/m], [N m/rad]
    lam_pos = float(home[0])
    f_acc = lam_pos * float(np.min(s.qdd_max))  # [N] per m of lever
    b_rate = float(np.max(s.m_home)) * float(np.min(s.qdd_max)) / float(np.min(s.qd_max))
    kp = c.nric_bandwidth / 10.0
    g = np.minimum(c.nric_bandwidth * dt * s.m_nric / s.m_eff, NRIC_JOINT_GAIN)  # each joint's loop gain, lightest
    ka = g * s.m_eff / dt * min(1.0, NRIC_LOOP_GAIN / (float(np.max(g)) * float(s.nric_coupling)))  # the coupling
    return {"K": [k_pos] * 3 + [k_rot] * 3, "damping_ratio": c.damping_ratio, "a": c.a_scale * float(q),
            "f_cut": c.f_cut_scale * f_acc, "b0": c.b0_scale * b_rate,
            "Ka": ka.tolist(), "Kp": kp, "Ki": kp ** 2 / 4.0}


def sized_gains(s: ArmSizing, c: SizingConstants = FITTED, dt: float = DT) -> Gains:
    """Validated `Gains` from the rule (module docstring) on the arm's `ArmSizing`.

    Args:
      s: the rule's inputs (`arm_sizing`).
      c: the constants (default `FITTED`).
      dt: control period [s].

    Returns:
      The `Gains` for the stable PD (D = r dt K).

    Raises:
      ValueError: as `make_gains`, naming the field (e.g. r <= 1 makes D <= dt K).
    """
    v = sized_values(s, c, dt)
    return make_gains(v["K"], damping_ratio=v["damping_ratio"], b0=v["b0"], a=v["a"], f_cut=v["f_cut"],
                      Ka=v["Ka"], Kp=v["Kp"], Ki=v["Ki"], dt=dt, nv=len(s.m_home))


def constants_from_dict(d: dict) -> SizingConstants:
    """`SizingConstants` from a gains file's record, every field present and a number."""
    missing = set(SizingConstants._fields) - set(d)
    if missing:
        raise ValueError(f"sizing constants miss {sorted(missing)}")
    return SizingConstants(**{k: float(d[k]) for k in SizingConstants._fields})


def sizing_from_dict(d: dict) -> ArmSizing:
    """`ArmSizing` from its `to_dict` record."""
    missing = set(ArmSizing._fields) - set(d)
    if missing:
        raise ValueError(f"sizing inputs miss {sorted(missing)}")
    return ArmSizing(**{k: (float(d[k]) if k in ("measure_min", "nric_coupling") else np.asarray(d[k], np.float64))
                        for k in ArmSizing._fields})
