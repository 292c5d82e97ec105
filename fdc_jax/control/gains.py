"""The gains of the FDC controller: the `Gains` pytree, its validated constructor, the paper's values.

Every field of `Gains` is a traced array leaf, so `jax.vmap` and `jax.grad` reach it. The
constructor validates in Python, before tracing, and raises a ValueError naming the field.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import DT, IMPEDANCES, Impedance, check_choice, check_dt

NV = 6  # joints of the paper's Indy7 (the default arm)
TASK_DIM = 6  # task space: 3 position, 3 orientation, whatever the arm

# The NRIC gains of eq. (25).
NRIC_KA = (400.0, 400.0, 400.0, 400.0, 600.0, 600.0)  # [N m s/rad]
NRIC_KP = (10.0, 10.0, 10.0, 10.0, 20.0, 20.0)  # [1/s]
NRIC_KI = 8.0  # [1/s^2]


def nric_defaults(nv: int = NV) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """Eq. (25)'s NRIC gains (Ka, Kp, Ki) for an nv-joint arm.

    The paper gives the Indy7 `NRIC_KA`, `NRIC_KP`, `NRIC_KI`: 400 N m s/rad and 10 1/s on J1-J4,
    600 and 20 on the light wrist joints J5-J6, Ki = 8 1/s^2. Another arm keeps 600 and 20 on its
    last two joints and 400 and 10 on every other, so nv = 6 gives eq. (25) exactly.

    Args:
      nv: joints of the arm.

    Returns:
      (Ka (nv,) [N m s/rad], Kp (nv,) [1/s], Ki [1/s^2]) as Python floats.

    Raises:
      ValueError: if nv < 2.
    """
    if nv < 2:
        raise ValueError(f"nv must be >= 2, got {nv}")
    ka = (NRIC_KA[0],) * (nv - 2) + NRIC_KA[-2:]
    kp = (NRIC_KP[0],) * (nv - 2) + NRIC_KP[-2:]
    return ka, kp, NRIC_KI

# f_cut is not given in the paper. 300 N is the default: with the other gains of eq. (23) it is the
# largest of 30, 100, 300, 1000, 3000 N that keeps the nominal robot within the limits of eq. (24)
# on the Fig. 5 path and all three Fig. 8 paths (the peak ratios: docs/paper.md, Fig. 8, `f_cut_choice`).
# ||Ke|| mixes N and N m, so 300 N is reached at 0.3 mm of position error or 0.5 deg of orientation
# error; the sweeps refine the choice.
F_CUT_DEFAULT = 300.0  # [N]


def _vec(name: str, value, n: int | None, positive: bool = True, allow_zero: bool = False,
         kind: str = "gain"):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{kind} '{name}' must be a number or a list of numbers, got {value!r}") from None
    if n is not None:
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        if arr.shape != (n,):
            raise ValueError(f"{kind} '{name}' must have shape ({n},) or be a scalar, got shape {arr.shape}")
    elif arr.shape != ():
        raise ValueError(f"{kind} '{name}' must be a scalar, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{kind} '{name}' must be finite, got {arr.tolist()}")
    if positive and allow_zero and np.any(arr < 0):
        raise ValueError(f"{kind} '{name}' must be >= 0, got {arr.tolist()}")
    if positive and not allow_zero and np.any(arr <= 0):
        raise ValueError(f"{kind} '{name}' must be > 0, got {arr.tolist()}")
    return jnp.asarray(arr)


def pytree_dataclass(cls):
    """A frozen dataclass registered as a pytree whose every field is an array leaf.

    Args:
      cls: the class to decorate.

    Returns:
      The frozen, registered dataclass.
    """
    cls = dataclasses.dataclass(frozen=True)(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    return jax.tree_util.register_dataclass(cls, data_fields=names, meta_fields=[])


@pytree_dataclass
class Gains:
    """Every tunable of the FDC controller; diagonal matrices are stored as their diagonals."""

    K: jax.Array  # (6,) task stiffness: [N/m] x3, [N m/rad] x3 (eqs. 10, 23)
    D: jax.Array  # (6,) task damping: [N s/m] x3, [N m s/rad] x3
    b0: jax.Array  # () peak selective joint damping [N m s/rad] (eq. 17)
    a: jax.Array  # () width of the damping peak in det J (w for nv > 6) [m^3] (eq. 17)
    f_cut: jax.Array  # () spring-force saturation [N] (eq. 18)
    Ka: jax.Array  # (nv,) NRIC gain [N m s/rad] (eq. 6)
    Kp: jax.Array  # (nv,) NRIC proportional [1/s]
    Ki: jax.Array  # (nv,) NRIC integral [1/s^2]

    @property
    def nv(self) -> int:
        """Joints of the arm these gains are for (the length of the NRIC vectors)."""
        return int(self.Ka.shape[-1])

    def replace(self, **fields) -> "Gains":
        """A copy with fields replaced (no validation: for traced values inside jit/vmap)."""
        return dataclasses.replace(self, **fields)


def make_gains(K, D=None, *, damping_ratio=None, b0=50.0, a=1 / 25, f_cut=F_CUT_DEFAULT,
               Ka=None, Kp=None, Ki=None, dt: float = DT, impedance: str = "spd",
               nv: int = NV) -> Gains:
    """Validated `Gains` for an nv-joint arm. Give D directly, or `damping_ratio` r for D = r dt K.

    Args:
      K: (6,) task stiffness [N/m] x3, [N m/rad] x3 (eqs. 10, 23).
      D: (6,) task damping [N s/m] x3, [N m s/rad] x3; or None with `damping_ratio`.
      damping_ratio: r of D = r dt K, or None with `D`.
      b0: () peak selective joint damping [N m s/rad] (eq. 17).
      a: () width of the damping peak in det J [m^3] (eq. 17).
      f_cut: () spring-force saturation [N] (eq. 18).
      Ka: NRIC gain [N m s/rad], (nv,) or one value for all (default `nric_defaults(nv)`, eq. (25)
        for nv = 6).
      Kp: NRIC proportional gain [1/s], likewise.
      Ki: NRIC integral gain [1/s^2], likewise.
      dt: control period [s].
      impedance: "spd" or "explicit".
      nv: joints of the arm.

    Returns:
      The `Gains`, every field an array.

    Raises:
      ValueError: naming the field for wrong shapes, non-finite or non-positive values, and for
        D <= dt K with the stable PD (eq. 12 needs D > dt K).
    """
    dka, dkp, dki = nric_defaults(nv)
    Ka, Kp, Ki = dka if Ka is None else Ka, dkp if Kp is None else Kp, dki if Ki is None else Ki
    check_dt(dt)
    check_choice("impedance", impedance, IMPEDANCES)
    K = _vec("K", K, TASK_DIM)
    if (D is None) == (damping_ratio is None):
        raise ValueError("give exactly one of 'D' and 'damping_ratio'")
    if D is None:
        r = float(_vec("damping_ratio", damping_ratio, None))
        D = r * dt * K
    D = _vec("D", D, TASK_DIM)
    if impedance == Impedance.SPD and np.any(np.asarray(D) <= dt * np.asarray(K)):
        raise ValueError(f"gain 'D' must exceed dt*K for the stable PD (D > {dt}*K), got D/(dt K) = "
                         f"{(np.asarray(D) / (dt * np.asarray(K))).round(3).tolist()}")
    return Gains(K=K, D=D, b0=_vec("b0", b0, None, allow_zero=True), a=_vec("a", a, None),
                 f_cut=_vec("f_cut", f_cut, None), Ka=_vec("Ka", Ka, nv, allow_zero=True),
                 Kp=_vec("Kp", Kp, nv, allow_zero=True), Ki=_vec("Ki", Ki, nv, allow_zero=True))


PAPER_K = 1e6 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30])  # eq. (23)


def paper(dt: float = DT, f_cut: float = F_CUT_DEFAULT, nv: int = NV) -> Gains:
    """The paper's gains: eq. (23) (K, D = 30 dt K, b0 = 50, a = 1/25), eq. (25) (`nric_defaults`).

    Args:
      dt: control period [s].
      f_cut: spring-force saturation [N] (eq. 18).
      nv: joints of the arm.

    Returns:
      The `Gains`.
    """
    return make_gains(PAPER_K, damping_ratio=30.0, b0=50.0, a=1 / 25, f_cut=f_cut, dt=dt, nv=nv)


def paper_fdc(dt: float = DT, nv: int = NV) -> Gains:
    """Gains of the explicit-Euler FDC of Table I: K = 1000 diag(1,1,1,1/30,1/30,1/30), D = 100 dt K.

    Args:
      dt: control period [s].
      nv: joints of the arm.

    Returns:
      The `Gains` (b0 = 0, impedance "explicit").
    """
    return make_gains(1e3 * np.array([1, 1, 1, 1 / 30, 1 / 30, 1 / 30]), damping_ratio=100.0,
                      b0=0.0, dt=dt, impedance="explicit", nv=nv)


GAIN_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Gains))  # K, D, b0, a, f_cut, Ka, Kp, Ki
