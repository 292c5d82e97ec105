"""The gains the library recommends, with or without the joint limits the motion must keep.

Without limits: the paper's eqs. (23)-(25) with f_cut = 300 N and the JD+CFS controller (what
`fdc-jax simulate` uses unless given --gains). With limits (`fdc-jax gains --limits LIMITS.json`):
the same gains, with the acceleration governor of `fdc_jax.control.governor` keeping the nominal
motion inside 0.95 x the limits at every step (its guarantee, for any gains and path).

Why the paper's gains and not tuned ones: with the governor on, the tuners of
`studies/compare_tuners.py` (config compare_tuners_scale.toml, results in
studies/results/compare_tuners_scale: 64 training paths, crossings and figure-eights, log errors)
track better than these gains on the nominal plant (held-out objective 0.4-0.7 lower in log
error: mostly in orientation and away from singularities; within 1-10 % in position on the
crossings). On the real plant through NRIC with payloads 0-3 kg (studies/results/holdout_tuners:
600 held-out crossings of 4 s), every one of their picks keeps only 71-85 % inside 0.5 x and 0.75 x eq. (24),
against 99.2 % and 99.7 % for these gains with the governor: the stiffer springs they choose drive
the governed motion into the limits, and the real plant overshoots there under NRIC. Tuned on the
real plant itself (compare_tuners_nric.toml, 0.5 x eq. (24), studies/results/holdout_tuners_nric),
the best sweep pick matches these gains' 99.2 % at 0.9 mm less error but keeps fewer held-out
figure-eights inside (95 % against 99.5 %), and the gradient tuner's pick keeps 80 %. On 8 s
crossings (studies/results/holdout) these gains with the governor keep 100 % inside at the error
of the paper's gains without it. The limit scale of the limits given is reported (`limit_scale`),
not used to change the gains.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fdc_jax.control.config import ControllerConfig, mode
from fdc_jax.control.gains import F_CUT_DEFAULT, NV, Gains, paper
from fdc_jax.control.limits import (
    PAPER_QD_MAX_DEG,
    PAPER_QDD_MAX_DEG,
    Limits,
    make_limits,
)

RECOMMENDED_MODE = "JD+CFS"
LIMITS_SATURATION = "continuous"  # the spring-force saturation with limits (the paper's, continuous)
LIMITS_GOVERNOR = "clip"  # eq. (3) imposed on the nominal acceleration, joint by joint
LIMITS_MARGIN = 0.95  # the governor keeps 0.95 x the limits: room for the real plant's NRIC transient


class Recommendation(NamedTuple):
    """Gains, the controller they are meant for, and the limits it keeps."""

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
    "qdd_max_deg": [...]}) on `robot` (default: the Indy7); the module docstring says why."""
    nv = NV if robot is None else robot.nv  # the NRIC gains follow the arm (`nric_defaults`)
    if limits is None:
        return Recommendation(paper(f_cut=F_CUT_DEFAULT, nv=nv), mode(RECOMMENDED_MODE), None, None,
                              "the paper's gains, JD+CFS with f_cut = 300 N (no limits given)")
    lim = _as_limits(limits, nv)
    # Another arm's limits are its own scale (1): eq. (24) is the Indy7's.
    s = limit_scale(lim) if lim.qd_max.shape[0] == len(PAPER_QD_MAX_DEG) else 1.0
    gains = paper(f_cut=F_CUT_DEFAULT, nv=nv)
    note = f"limit scale {s:.3g} x eq. (24)"
    config = mode(RECOMMENDED_MODE, saturation=LIMITS_SATURATION, governor=LIMITS_GOVERNOR, margin=LIMITS_MARGIN)
    return Recommendation(gains, config, lim, s, note)


def recommended_gains(limits=None, robot=None) -> Gains:
    """The gains of `recommendation(limits, robot)`; without limits, eq. (23)-(25) and f_cut = 300 N."""
    return recommendation(limits, robot).gains
