"""The static configuration of a controller step: modes, time step, backend.

`ControllerConfig` holds what changes the compiled program (each value compiles its own). The mode
switches are `StrEnum`s (their members compare equal to the strings of a TOML file or a call) with
their choices listed once here, validated and converted once, in `ControllerConfig.__post_init__`;
`mode()` names the paper's variants.
"""

from __future__ import annotations

import dataclasses
import math
from enum import StrEnum

from fdc_jax.model.terms import Backend, check_backend

# Defaults of the null-space posture term of a redundant arm (fdc_jax.control.nullspace uses them).
NULL_STIFFNESS = 10.0  # [N m/rad] k of the pull to the rest posture
NULL_DAMPING = 5.0  # [N m s/rad] d (explicit: stable while dt d / M_ii < 2)

DT = 0.0005  # [s] control period, 2 kHz (paper section IV)
JERK_TIME = 0.05  # [s] governor "jerk": an acceleration ramps from 0 to its limit in this time (control.governor)


class Impedance(StrEnum):
    """The impedance law of the nominal plant."""

    SPD = "spd"  # the stable PD, eqs. (10)-(12)
    EXPLICIT = "explicit"  # the explicit-Euler PD of [12], eq. (22)


class Saturation(StrEnum):
    """The spring-force saturation, eq. (18) and its variants."""

    NONE = "none"
    PAPER = "paper"  # eq. (18) as printed
    CONTINUOUS = "continuous"
    SMOOTH = "smooth"
    CONSTRAINT = "constraint"  # ours: the largest spring force keeping eq. (3) (control/constraint.py)
    CONSTRAINT_SMOOTH = "constraint_smooth"


class ModeName(StrEnum):
    """The paper's controller variants (`mode`)."""

    SIMPLE = "Simple"
    JD = "JD"
    JD_CFS = "JD+CFS"
    FDC = "FDC"


class DampingForm(StrEnum):
    """Selective joint damping, eq. (16), at the next velocity or explicit as printed."""

    IMPLICIT = "implicit"
    EXPLICIT = "explicit"


class Start(StrEnum):
    """The NRIC integral at t = 0: zero, or the real plant holding q0 (`held_integral`)."""

    REST = "rest"
    HELD = "held"


class Governor(StrEnum):
    """Ours, not the paper's: eq. (3) imposed on the nominal acceleration (control/governor.py)."""

    NONE = "none"
    CLIP = "clip"
    SCALE = "scale"
    SMOOTH = "smooth"
    JERK = "jerk"


IMPEDANCES: tuple[str, ...] = tuple(Impedance)
SATURATIONS: tuple[str, ...] = tuple(Saturation)
MODES: tuple[str, ...] = tuple(ModeName)
DAMPING_FORMS: tuple[str, ...] = tuple(DampingForm)
STARTS: tuple[str, ...] = tuple(Start)
GOVERNORS: tuple[str, ...] = tuple(Governor)
CONSTRAINT_SATURATIONS = (Saturation.CONSTRAINT, Saturation.CONSTRAINT_SMOOTH)  # need eq. (3)'s limits in the step


def needs_limits(config: "ControllerConfig") -> bool:
    """Whether the step reads the limits of eq. (3): a constraint saturation or a governor."""
    return config.saturation in CONSTRAINT_SATURATIONS or config.governor != Governor.NONE


def require_limits(config: "ControllerConfig", limits) -> None:
    """Raise (one line) if the step reads the limits of eq. (3) (`needs_limits`) and none were given."""
    if needs_limits(config) and limits is None:
        what = f"governor '{config.governor}'" if config.governor != Governor.NONE else f"saturation '{config.saturation}'"
        raise ValueError(f"{what} needs the limits of eq. (3): pass limits to fdc()")


def check_choice(kind: str, value, choices) -> None:
    """Check `value` against `choices` (the mode check of fdc_jax).

    Args:
      kind: what is chosen, named in the message ("impedance", "mode", ...).
      value: the choice given.
      choices: the allowed values.

    Raises:
      ValueError: (one line) if `value` is not one of `choices`.
    """
    if value not in choices:
        raise ValueError(f"unknown {kind} '{value}': expected one of {', '.join(choices)}")


def check_dt(dt) -> None:
    """Check that `dt` is a finite positive time step.

    Args:
      dt: control period [s], a Python int or float.

    Raises:
      ValueError: (one line) unless `dt` is a finite positive number.
    """
    if not (isinstance(dt, (int, float)) and dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a finite positive time step [s], got {dt}")


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Static switches of the FDC step (each value compiles its own program)."""

    impedance: Impedance = Impedance.SPD  # "spd" (eqs. 10-12) or "explicit" (eq. 22)
    joint_damping: bool = True  # selective joint damping, eqs. (16)-(17)
    saturation: Saturation = Saturation.CONTINUOUS  # "paper" is eq. (18) as printed; "constraint"/
    # "constraint_smooth" the largest spring force keeping eq. (3) (ours, control/constraint.py)
    nric: bool = False  # real plant driven through NRIC (eq. 6), else the nominal plant only
    dt: float = DT  # [s]
    backend: Backend = Backend.AUTO  # robot-term backend, see fdc_jax.model.terms
    sharpness: float = 8.0  # exponent n of the smooth saturations
    null_stiffness: float = NULL_STIFFNESS  # [N m/rad] self-motion pull to the rest posture (nv > 6)
    null_damping: float = NULL_DAMPING  # [N m s/rad] self-motion damping (nv > 6), control.nullspace
    damping_form: DampingForm = DampingForm.IMPLICIT  # eq. (16) at the next velocity, or "explicit" as printed
    start: Start = Start.REST  # "rest": NRIC integral zero; "held": the real plant holding q0 (`held_integral`)
    margin: float = 0.95  # the constraint saturations and the governor keep |qdot|, |qddot| <= margin x eq. (3)
    f_cut_near: float | None = None  # f_cut(|J|) schedule: f_cut x this at |J| = 0 (None: constant f_cut)
    governor: Governor = Governor.NONE  # ours: eq. (3) imposed on the nominal acceleration
    jerk_time: float = JERK_TIME  # [s] governor "jerk": time to ramp an acceleration from 0 to margin x qddot_max
    governor_range_torque: bool = False  # ours: the governor also brakes before the joint ranges and keeps
    # |tau| <= margin x tau_max (Limits.q_min/q_max/tau_max; control.governor_limits)

    def __post_init__(self):
        for name, kind, enum in (("impedance", "impedance", Impedance), ("saturation", "saturation", Saturation),
                                 ("damping_form", "damping form", DampingForm), ("start", "start", Start),
                                 ("governor", "governor", Governor)):
            check_choice(kind, getattr(self, name), tuple(enum))
            object.__setattr__(self, name, enum(getattr(self, name)))  # the member: validated once, here
        check_dt(self.dt)
        if not isinstance(self.governor_range_torque, bool):
            raise ValueError(f"governor_range_torque must be true or false, got {self.governor_range_torque!r}")
        if self.governor_range_torque and self.governor == Governor.NONE:
            raise ValueError("governor_range_torque needs a governor (clip, scale, smooth or jerk)")
        if not self.sharpness >= 1:
            raise ValueError(f"sharpness must be >= 1, got {self.sharpness}")
        for name in ("null_stiffness", "null_damping"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")
        if not (isinstance(self.jerk_time, (int, float)) and math.isfinite(self.jerk_time) and self.jerk_time > 0):
            raise ValueError(f"jerk_time must be a finite number of seconds > 0, got {self.jerk_time}")
        if not (isinstance(self.margin, (int, float)) and 0 < self.margin <= 1):
            raise ValueError(f"margin must be in (0, 1], got {self.margin}")
        if self.saturation in CONSTRAINT_SATURATIONS and self.impedance != Impedance.SPD:
            raise ValueError(f"saturation '{self.saturation}' needs impedance 'spd' (eq. 12), got '{self.impedance}'")
        if self.f_cut_near is not None:
            if not (isinstance(self.f_cut_near, (int, float)) and 0 < self.f_cut_near <= 1):
                raise ValueError(f"f_cut_near must be in (0, 1] (a fraction of f_cut), got {self.f_cut_near}")
            if self.saturation == Saturation.NONE:
                raise ValueError("f_cut_near schedules f_cut, but saturation is 'none'")
        check_backend(self.backend)
        object.__setattr__(self, "backend", Backend(self.backend))

    def replace(self, **fields) -> "ControllerConfig":
        return dataclasses.replace(self, **fields)


def mode(name: str, **overrides) -> ControllerConfig:
    """The paper's controller variants by name.

    "Simple": SPD alone; "JD": SPD + selective joint damping; "JD+CFS": SPD + joint damping +
    spring-force saturation (continuous by default; pass saturation="paper" for eq. 18 as
    printed); "FDC": the explicit-Euler PD of [12] (eq. 22) without reshaping.

    Args:
      name: one of `MODES`.
      **overrides: `ControllerConfig` fields to set instead of the variant's.

    Returns:
      The `ControllerConfig`.

    Raises:
      ValueError: for an unknown `name`.
    """
    table = {
        "Simple": dict(impedance="spd", joint_damping=False, saturation="none"),
        "JD": dict(impedance="spd", joint_damping=True, saturation="none"),
        "JD+CFS": dict(impedance="spd", joint_damping=True, saturation="continuous"),
        "FDC": dict(impedance="explicit", joint_damping=False, saturation="none"),
    }
    check_choice("mode", name, MODES)
    return ControllerConfig(**{**table[name], **overrides})
