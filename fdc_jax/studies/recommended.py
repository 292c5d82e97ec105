"""The gains the library recommends, with or without the joint limits the motion must keep.

Without limits: the paper's eqs. (23)-(25) with f_cut = 300 N and the JD+CFS controller (what
`fdc-jax simulate` uses unless given --gains). With limits (`fdc-jax gains --limits LIMITS.json`):
the acceleration governor of `fdc_jax.control.governor` keeps the nominal motion inside margin x
the limits at every step, for any gains (its guarantee), and (f_cut, b0, a) come from the tuning
study `studies/compare_tuners.py` (`TUNED`), interpolated in the tightest limit scale
s = min_i min(qd_max_i / 159-179 deg/s, qddot_max_i / 2000 deg/s^2) against eq. (24).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fdc_jax.control.config import ControllerConfig, mode
from fdc_jax.control.gains import F_CUT_DEFAULT, NV, PAPER_K, Gains, make_gains, paper
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG, Limits, make_limits

RECOMMENDED_MODE = "JD+CFS"
LIMITS_SATURATION = "continuous"  # the spring-force saturation with limits (the paper's, continuous)
LIMITS_GOVERNOR = "clip"  # eq. (3) imposed on the nominal acceleration, joint by joint
LIMITS_MARGIN = 0.95  # the governor keeps 0.95 x the limits: room for the real plant's NRIC transient

# (limit scale s, f_cut [N], b0 [N m s/rad], a [m^3]): at each scale the pick with the lowest
# training objective among the four tuners of studies/results/compare_tuners (Indy7, nominal
# plant, JD + constraint_smooth, margin 0.95; 8 training crossings of 1 s): the Sobol sweep's at
# both. On that study's held-out crossings it kept 33 % (s = 0.5) and 67 % (s = 0.75) inside the
# limits, against 8 % and 25 % for the paper's gains, at 5-6 mm on the Fig. 7 path where the
# paper's gains give 0.2 mm: short of the targets (see the study's results.md).
TUNED = (
    (0.5, 930.2617829694291, 237.5407425843654, 0.17530101863618752),
    (0.75, 930.2617829694291, 237.5407425843654, 0.17530101863618752),
)


class Recommendation(NamedTuple):
    """Gains, the controller they were tuned for, and the limits it keeps."""

    gains: Gains
    config: ControllerConfig
    limits: Limits | None
    scale: float | None  # tightest limit / eq. (24); None without limits
    note: str

    @property
    def controller(self) -> dict:
        """The controller fields a gains file records ("mode", "saturation", "governor", "margin")."""
        return {"mode": RECOMMENDED_MODE, "saturation": self.config.saturation, "governor": self.config.governor,
                "margin": self.config.margin}


def limit_scale(limits: Limits) -> float:
    """The tightest ratio of `limits` to eq. (24) over joints, velocities and accelerations."""
    qd = np.rad2deg(np.asarray(limits.qd_max)) / np.asarray(PAPER_QD_MAX_DEG)
    qdd = np.rad2deg(np.asarray(limits.qdd_max)) / np.asarray(PAPER_QDD_MAX_DEG)
    return float(min(qd.min(), qdd.min()))


def _as_limits(limits, nv: int = NV) -> Limits:
    if isinstance(limits, Limits):
        return limits
    if isinstance(limits, dict):
        unknown = set(limits) - {"qd_max_deg", "qdd_max_deg"}
        if unknown or len(limits) != 2:
            raise ValueError(f"limits need exactly 'qd_max_deg' and 'qdd_max_deg', got {sorted(limits)}")
        return make_limits(limits["qd_max_deg"], limits["qdd_max_deg"], nv=nv)
    raise ValueError(f"limits must be a Limits or a dict with qd_max_deg, qdd_max_deg; got {type(limits).__name__}")


def recommendation(limits=None, robot=None) -> Recommendation:
    """The recommended gains and controller for `limits` (a `Limits` or {"qd_max_deg": [...],
    "qdd_max_deg": [...]}) on `robot` (default: the Indy7 the table was tuned on)."""
    nv = NV if robot is None else robot.nv  # the NRIC gains follow the arm (`nric_defaults`)
    if limits is None:
        return Recommendation(paper(f_cut=F_CUT_DEFAULT, nv=nv), mode(RECOMMENDED_MODE), None, None,
                              "the paper's gains, JD+CFS with f_cut = 300 N (no limits given)")
    lim = _as_limits(limits, nv)
    # Another arm's limits are its own scale (1): the table was tuned against eq. (24) on the Indy7.
    s = limit_scale(lim) if lim.qd_max.shape[0] == len(PAPER_QD_MAX_DEG) else 1.0
    table = np.asarray(TUNED)
    ls = np.log(table[:, 0])
    x = float(np.clip(math.log(s), ls[0], ls[-1]))
    f_cut, b0, a = (float(np.exp(np.interp(x, ls, np.log(table[:, k])))) for k in (1, 2, 3))
    gains = make_gains(PAPER_K, damping_ratio=30.0, b0=b0, a=a, f_cut=f_cut, nv=nv)  # eq. (23) K and D
    note = f"limit scale {s:.3g} x eq. (24)"
    if not table[0, 0] <= s <= table[-1, 0]:
        note += f" (outside the tuned {table[0, 0]:g}-{table[-1, 0]:g}: the nearest row is used)"
    if robot is not None and getattr(robot, "name", "indy7") not in ("indy7", "indy7_real"):
        note += f"; tuned on the Indy7, not on '{robot.name}': the governor still keeps its limits"
    config = mode(RECOMMENDED_MODE, saturation=LIMITS_SATURATION, governor=LIMITS_GOVERNOR, margin=LIMITS_MARGIN)
    return Recommendation(gains, config, lim, s, note)


def recommended_gains(limits=None, robot=None) -> Gains:
    """The gains of `recommendation(limits, robot)`; without limits, eq. (23)-(25) and f_cut = 300 N."""
    return recommendation(limits, robot).gains
