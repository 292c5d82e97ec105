"""The gains the library recommends: the paper's in the paper's setting, else gains derived for the arm.

- Without limits (the paper's setting, the Indy7 at eq. (24) as `fdc-jax reproduce` runs it):
  eqs. (23)-(25) with f_cut = 300 N and the JD+CFS controller, the paper's own gains.
- With limits on the Indy7 (models/indy7.xml): the same paper's gains with the acceleration governor
  below (`derive_indy7=True` gives OUR rule's gains for the Indy7 instead). Why the Indy7 keeps the
  paper's gains, with the held-out crossings on the real plant through NRIC that back it and the
  rule's gains against them: docs/studies.md, questions 1, 7 and 8.
- With limits on any other arm (`fdc-jax gains --model M --limits L`, and `fdc-jax simulate` without
  --gains there): gains sized to that arm and those limits by OUR rule,
  `fdc_jax.control.sizing` (not the paper's: its formulas and fitted constants are there), with the
  acceleration governor of `fdc_jax.control.governor` keeping the nominal motion inside 0.95 x the
  limits at every step (its guarantee, for any gains and path). The limit scale changes the gains
  (f_cut follows qdd_max, b0 the ratio qdd_max / qd_max).

`Recommendation.derivation` is what a gains file records to reproduce derived gains: the rule's
version, its constants and inputs, the model file and its hash, the limits; `rederive` rebuilds
the gains from it.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from fdc_jax.control import sizing
from fdc_jax.control.config import DT, ControllerConfig, mode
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
INDY7_NOTE = ("the Indy7 keeps the paper's gains (eqs. 23-25, f_cut = 300 N) with the governor: the path the "
              "governor study validated on the real plant; derived gains are for other arms")
DERIVED_NOTE = ("derived gains: OUR sizing rule (fdc_jax.control.sizing, " + sizing.RULE +
                "), not the paper's; the paper gives the Indy7's gains only")


class Recommendation(NamedTuple):
    """Gains, the controller they are meant for, and the limits it keeps."""

    gains: Gains
    config: ControllerConfig
    limits: Limits | None
    scale: float | None  # tightest limit / eq. (24) for a 6-joint arm, else 1; None without limits
    note: str
    derivation: dict | None = None  # how derived gains were made (None: the paper's gains)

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


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes (the model a derivation was made on)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def recommendation(limits=None, robot=None, constants: sizing.SizingConstants = sizing.FITTED,
                   real=None, derive_indy7: bool = False) -> Recommendation:
    """The recommended gains and controller for `limits` (a `Limits` or {"qd_max_deg": [...],
    "qdd_max_deg": [...]}) on `robot` (default: the Indy7, with models/indy7_real.xml as the plant
    NRIC drives); the module docstring says which. `real`: the real plant whose joint inertia sizes
    the NRIC gains (default: models/indy7_real.xml for models/indy7.xml, else the real plant derived
    from `robot`, `fdc_jax.model.real_plant`, the one `fdc-jax simulate --nric` drives; pass `robot`
    itself to size them to the nominal model).
    `derive_indy7`: derive the Indy7's gains too (by default it keeps the paper's, module docstring).

    Raises:
      ValueError: for bad limits, or limits that do not match the arm.
    """
    if limits is None:
        nv = NV if robot is None else robot.nv  # the NRIC gains follow the arm (`nric_defaults`)
        return Recommendation(paper(f_cut=F_CUT_DEFAULT, nv=nv), mode(RECOMMENDED_MODE), None, None,
                              "the paper's gains, JD+CFS with f_cut = 300 N (no limits given)")
    from fdc_jax.model.robot import NOMINAL_MODEL, load_robot
    robot = load_robot(NOMINAL_MODEL) if robot is None else robot
    lim = _as_limits(limits, robot.nv)
    if lim.nv != robot.nv:
        raise ValueError(f"limits have {lim.nv} joints, the arm {robot.nv}")
    # Another arm's limits are its own scale (1): eq. (24) is the Indy7's.
    s = limit_scale(lim) if lim.nv == len(PAPER_QD_MAX_DEG) else 1.0
    config = mode(RECOMMENDED_MODE, saturation=LIMITS_SATURATION, governor=LIMITS_GOVERNOR, margin=LIMITS_MARGIN)
    if robot.path == str(NOMINAL_MODEL.resolve()) and not derive_indy7:
        return Recommendation(paper(f_cut=F_CUT_DEFAULT, nv=robot.nv), config, lim, s,
                              f"{INDY7_NOTE}; limit scale {s:.3g} x eq. (24)")
    if real is None:  # the plant NRIC drives: the Indy7's hand-written one, else the derived one
        from fdc_jax.model.real_plant import real_plant_for
        real = real_plant_for(robot)[0]
    inputs = sizing.arm_sizing(robot, lim, real=real)
    gains = sizing.sized_gains(inputs, constants)
    derivation = {"rule": sizing.RULE, "note": DERIVED_NOTE, "constants": constants._asdict(), "dt": DT,
                  "model": str(robot.path), "model_sha256": file_sha256(robot.path), "site": robot.site,
                  "nric_plant": str(real.path),
                  "limits_deg": {"qd_max_deg": np.rad2deg(np.asarray(lim.qd_max)).tolist(),
                                 "qdd_max_deg": np.rad2deg(np.asarray(lim.qdd_max)).tolist()},
                  "inputs": inputs.to_dict()}
    note = f"{DERIVED_NOTE}; limit scale {s:.3g} x eq. (24)" if lim.nv == len(PAPER_QD_MAX_DEG) else \
        f"{DERIVED_NOTE}; the arm's own limits"
    return Recommendation(gains, config, lim, s, note, derivation)


def rederive(derivation: dict) -> Gains:
    """The gains a `Recommendation.derivation` record describes, rebuilt from its constants and inputs
    (and the factors of the refinement's pick, `fdc_jax.studies.sizing_refine`, where the record has one).

    Raises:
      ValueError: for a record of another rule version or with missing fields.
    """
    if not isinstance(derivation, dict) or derivation.get("rule") != sizing.RULE:
        got = derivation.get("rule") if isinstance(derivation, dict) else type(derivation).__name__
        raise ValueError(f"derivation: rule must be {sizing.RULE!r}, got {got!r}")
    for key in ("constants", "inputs", "dt"):
        if key not in derivation:
            raise ValueError(f"derivation: missing field '{key}'")
    gains = sizing.sized_gains(sizing.sizing_from_dict(derivation["inputs"]),
                               sizing.constants_from_dict(derivation["constants"]), dt=float(derivation["dt"]))
    if "refined" in derivation:  # `fdc-jax gains` (not --no-refine): the pick, as factors on a, b0, f_cut
        from fdc_jax.studies.sizing_check import scaled_gains
        gains = scaled_gains(gains, derivation["refined"]["factors"])
    return gains


def recommended_gains(limits=None, robot=None) -> Gains:
    """The gains of `recommendation(limits, robot)`; without limits, eq. (23)-(25) and f_cut = 300 N."""
    return recommendation(limits, robot).gains
