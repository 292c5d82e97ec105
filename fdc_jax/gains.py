"""Gains, limits and the static controller configuration.

`Gains` and `Limits` are pytrees whose every field is a traced array leaf, so `jax.vmap` and
`jax.grad` reach them; `ControllerConfig` holds what changes the program (modes, dt, backend)
and is static. Constructors validate in Python, before tracing, and raise a ValueError naming
the field.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

DT = 0.0005  # [s] control period, 2 kHz (paper section IV)
NV = 6

IMPEDANCES = ("spd", "explicit")
SATURATIONS = ("none", "paper", "continuous", "smooth")
MODES = ("Simple", "JD", "JD+CFS", "FDC")

# f_cut is not given in the paper. 300 N is the default: with the other gains of eq. (23) it is the
# largest of 30, 100, 300, 1000, 3000 N that keeps the nominal robot within the limits of eq. (24)
# on the Fig. 5 path and all three Fig. 8 paths (peak |qddot|/limit 0.56, 0.54, 0.87, 0.22 at 300 N;
# 1.8, 2.0, 1.4, 1.1 at 1000 N). ||Ke|| mixes N and N m, so 300 N is reached at 0.3 mm of position
# error or 0.5 deg of orientation error; the sweeps refine the choice.
F_CUT_DEFAULT = 300.0  # [N]


def _vec(name: str, value, n: int | None, positive: bool = True, allow_zero: bool = False):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"gain '{name}' must be a number or a list of numbers, got {value!r}") from None
    if n is not None:
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        if arr.shape != (n,):
            raise ValueError(f"gain '{name}' must have shape ({n},) or be a scalar, got shape {arr.shape}")
    elif arr.shape != ():
        raise ValueError(f"gain '{name}' must be a scalar, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"gain '{name}' must be finite, got {arr.tolist()}")
    if positive and allow_zero and np.any(arr < 0):
        raise ValueError(f"gain '{name}' must be >= 0, got {arr.tolist()}")
    if positive and not allow_zero and np.any(arr <= 0):
        raise ValueError(f"gain '{name}' must be > 0, got {arr.tolist()}")
    return jnp.asarray(arr)


@functools.partial(jax.tree_util.register_dataclass,
                   data_fields=["K", "D", "b0", "a", "f_cut", "Ka", "Kp", "Ki"], meta_fields=[])
@dataclasses.dataclass(frozen=True)
class Gains:
    """Every tunable of the FDC controller; diagonal matrices are stored as their diagonals."""

    K: jax.Array  # (6,) task stiffness: [N/m] x3, [N m/rad] x3 (eqs. 10, 23)
    D: jax.Array  # (6,) task damping: [N s/m] x3, [N m s/rad] x3
    b0: jax.Array  # () peak selective joint damping [N m s/rad] (eq. 17)
    a: jax.Array  # () width of the damping peak in det J [m^3] (eq. 17)
    f_cut: jax.Array  # () spring-force saturation [N] (eq. 18)
    Ka: jax.Array  # (6,) NRIC gain [N m s/rad] (eq. 6)
    Kp: jax.Array  # (6,) NRIC proportional [1/s]
    Ki: jax.Array  # (6,) NRIC integral [1/s^2]

    def replace(self, **fields) -> "Gains":
        """A copy with fields replaced (no validation: for traced values inside jit/vmap)."""
        return dataclasses.replace(self, **fields)


def make_gains(K, D=None, *, damping_ratio=None, b0=50.0, a=1 / 25, f_cut=F_CUT_DEFAULT,
               Ka=(400, 400, 400, 400, 600, 600), Kp=(10, 10, 10, 10, 20, 20), Ki=8.0,
               dt: float = DT, impedance: str = "spd") -> Gains:
    """Validated `Gains`. Give D directly, or `damping_ratio` r for D = r dt K (the paper's form).

    Raises ValueError naming the field for wrong shapes, non-finite or non-positive values, and
    for D <= dt K with the stable PD (eq. 12 needs D > dt K).
    """
    if dt <= 0 or not math.isfinite(dt):
        raise ValueError(f"dt must be a finite positive time step [s], got {dt}")
    if impedance not in IMPEDANCES:
        raise ValueError(f"unknown impedance '{impedance}': expected one of {', '.join(IMPEDANCES)}")
    K = _vec("K", K, NV)
    if (D is None) == (damping_ratio is None):
        raise ValueError("give exactly one of 'D' and 'damping_ratio'")
    if D is None:
        r = float(_vec("damping_ratio", damping_ratio, None))
        D = r * dt * K
    D = _vec("D", D, NV)
    if impedance == "spd" and np.any(np.asarray(D) <= dt * np.asarray(K)):
        raise ValueError(f"gain 'D' must exceed dt*K for the stable PD (D > {dt}*K), got D/(dt K) = "
                         f"{(np.asarray(D) / (dt * np.asarray(K))).round(3).tolist()}")
    return Gains(K=K, D=D, b0=_vec("b0", b0, None, allow_zero=True), a=_vec("a", a, None),
                 f_cut=_vec("f_cut", f_cut, None), Ka=_vec("Ka", Ka, NV, allow_zero=True),
                 Kp=_vec("Kp", Kp, NV, allow_zero=True), Ki=_vec("Ki", Ki, NV, allow_zero=True))


PAPER_K = 1e6 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30])  # eq. (23)


def paper(dt: float = DT, f_cut: float = F_CUT_DEFAULT) -> Gains:
    """The paper's gains: eq. (23) (K, D = 30 dt K, b0 = 50, a = 1/25) and eq. (25) (NRIC)."""
    return make_gains(PAPER_K, damping_ratio=30.0, b0=50.0, a=1 / 25, f_cut=f_cut, dt=dt)


def paper_fdc(dt: float = DT) -> Gains:
    """Gains of the explicit-Euler FDC of Table I: K = 1000 diag(1,1,1,1/30,1/30,1/30), D = 100 dt K."""
    return make_gains(1e3 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30]), damping_ratio=100.0,
                      b0=0.0, dt=dt, impedance="explicit")


@functools.partial(jax.tree_util.register_dataclass,
                   data_fields=["qd_max", "qdd_max"], meta_fields=[])
@dataclasses.dataclass(frozen=True)
class Limits:
    """Symmetric joint velocity and acceleration limits of eq. (3)."""

    qd_max: jax.Array  # (6,) [rad/s]
    qdd_max: jax.Array  # (6,) [rad/s^2]


def make_limits(qd_max_deg, qdd_max_deg) -> Limits:
    """Validated `Limits` from degrees: |qdot_i| <= qd_max_i, |qddot_i| <= qdd_max_i."""
    return Limits(qd_max=jnp.deg2rad(_vec("qd_max", qd_max_deg, NV)),
                  qdd_max=jnp.deg2rad(_vec("qdd_max", qdd_max_deg, NV)))


def paper_limits() -> Limits:
    """Eq. (24): 159 deg/s on J1-J4, 179 deg/s on J5-J6, 2000 deg/s^2 on all joints."""
    return make_limits([159, 159, 159, 159, 179, 179], [2000] * 6)


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Static switches of the FDC step (each value compiles its own program)."""

    impedance: str = "spd"  # "spd" (eqs. 10-12) or "explicit" (eq. 22)
    joint_damping: bool = True  # selective joint damping, eqs. (16)-(17)
    saturation: str = "continuous"  # "none", "paper" (eq. 18 as printed), "continuous", "smooth"
    nric: bool = False  # real plant driven through NRIC (eq. 6), else the nominal plant only
    dt: float = DT  # [s]
    backend: str = "auto"  # robot-term backend, see fdc_jax.dynamics
    sharpness: float = 8.0  # exponent n of the smooth saturation

    def __post_init__(self):
        if self.impedance not in IMPEDANCES:
            raise ValueError(f"unknown impedance '{self.impedance}': expected one of {', '.join(IMPEDANCES)}")
        if self.saturation not in SATURATIONS:
            raise ValueError(f"unknown saturation '{self.saturation}': expected one of {', '.join(SATURATIONS)}")
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"dt must be a finite positive time step [s], got {self.dt}")
        if not self.sharpness >= 1:
            raise ValueError(f"sharpness must be >= 1, got {self.sharpness}")
        from fdc_jax.dynamics import BACKENDS
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend '{self.backend}': expected one of {', '.join(BACKENDS)}")

    def replace(self, **fields) -> "ControllerConfig":
        return dataclasses.replace(self, **fields)


def mode(name: str, **overrides) -> ControllerConfig:
    """The paper's controller variants by name.

    "Simple": SPD alone; "JD": SPD + selective joint damping; "JD+CFS": SPD + joint damping +
    spring-force saturation (continuous by default; pass saturation="paper" for eq. 18 as
    printed); "FDC": the explicit-Euler PD of [12] (eq. 22) without reshaping.
    """
    table = {
        "Simple": dict(impedance="spd", joint_damping=False, saturation="none"),
        "JD": dict(impedance="spd", joint_damping=True, saturation="none"),
        "JD+CFS": dict(impedance="spd", joint_damping=True, saturation="continuous"),
        "FDC": dict(impedance="explicit", joint_damping=False, saturation="none"),
    }
    if name not in table:
        raise ValueError(f"unknown mode '{name}': expected one of {', '.join(MODES)}")
    return ControllerConfig(**{**table[name], **overrides})
