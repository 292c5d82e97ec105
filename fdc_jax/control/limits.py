"""Symmetric joint velocity and acceleration limits of eq. (3), the paper's values, eq. (24), and
limits files of any arm."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.gains import NV, _vec, pytree_dataclass

PAPER_QD_MAX_DEG = (159.0, 159.0, 159.0, 159.0, 179.0, 179.0)  # eq. (24) [deg/s]
PAPER_QDD_MAX_DEG = (2000.0,) * 6  # eq. (24) [deg/s^2]
LIMITS_KEYS = ("qd_max_deg", "qdd_max_deg")  # the keys of a limits file and of a study's [limits]


@pytree_dataclass
class Limits:
    """Symmetric joint velocity and acceleration limits of eq. (3)."""

    qd_max: jax.Array  # (nv,) [rad/s]
    qdd_max: jax.Array  # (nv,) [rad/s^2]

    @property
    def nv(self) -> int:
        return int(self.qd_max.shape[-1])

    def scaled(self, s) -> Limits:
        """Both limits times s (a limit scale such as 0.5 x eq. (24), or 1 - a margin)."""
        return Limits(self.qd_max * s, self.qdd_max * s)


def make_limits(qd_max_deg, qdd_max_deg, nv: int | None = None) -> Limits:
    """Validated `Limits` from degrees: |qdot_i| <= qd_max_i, |qddot_i| <= qdd_max_i.

    Args:
      qd_max_deg: joint velocity limits [deg/s], one per joint or one for all.
      qdd_max_deg: joint acceleration limits [deg/s^2], likewise.
      nv: joints of the arm (default: the length of the lists, 6 if both are scalars).

    Returns:
      The `Limits` in [rad/s], [rad/s^2].

    Raises:
      ValueError: naming the field for other lengths, non-finite or values <= 0.
    """
    if nv is None:
        sizes = {int(np.size(x)) for x in (qd_max_deg, qdd_max_deg) if np.ndim(x) > 0}
        if len(sizes) > 1:
            raise ValueError(f"limits 'qd_max' and 'qdd_max' have different lengths {sorted(sizes)}")
        nv = sizes.pop() if sizes else NV
    return Limits(qd_max=jnp.deg2rad(_vec("qd_max", qd_max_deg, nv, kind="limit")),
                  qdd_max=jnp.deg2rad(_vec("qdd_max", qdd_max_deg, nv, kind="limit")))


def load_limits(path, nv: int | None = None) -> Limits:
    """`Limits` of a limits file (`read_limits_deg`).

    Args:
      path: limits JSON file.
      nv: joints of the arm, or None.

    Returns:
      The `Limits`.

    Raises:
      ValueError: as `read_limits_deg`.
    """
    qd, qdd = read_limits_deg(path, nv)
    return make_limits(qd, qdd)


def read_limits_deg(path, nv: int | None = None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Joint limits in degrees from a limits JSON file ``{"qd_max_deg": [...], "qdd_max_deg": [...]}``.

    The file gives one value per joint or one for all. Other keys whose values are text
    (``"note"``, ``"source"``) document the file and are ignored.

    Args:
      path: limits JSON file.
      nv: joints of the arm; with it, a list of another length is refused.

    Returns:
      (qd_max_deg, qdd_max_deg), one value per joint [deg/s, deg/s^2].

    Raises:
      ValueError: (one line naming the file and the key) for a missing or unreadable file, missing
        or unknown keys, wrong lengths, non-finite or non-positive values.
    """
    where = f"limits file {path}"
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{where}: not found")
    try:
        obj = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{where}: not valid JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected an object with keys {', '.join(LIMITS_KEYS)}")
    missing = [k for k in LIMITS_KEYS if k not in obj]
    unknown = [k for k, v in obj.items() if k not in LIMITS_KEYS and not isinstance(v, str)]
    if missing or unknown:
        raise ValueError(f"{where}: missing keys {missing}, unknown keys {unknown} "
                         f"(expected {', '.join(LIMITS_KEYS)}; text keys such as 'note' are allowed)")
    number = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool)  # noqa: E731
    for k in LIMITS_KEYS:
        v = obj[k]
        if not (number(v) or (isinstance(v, list) and v and all(number(x) for x in v))):
            raise ValueError(f"{where}: key '{k}' must be a number or a non-empty list of numbers, got {v!r}")
        if nv is not None and isinstance(v, list) and len(v) != nv:
            raise ValueError(f"{where}: key '{k}' has {len(v)} values, the arm has {nv} joints")
    try:
        lim = make_limits(obj["qd_max_deg"], obj["qdd_max_deg"], nv)  # validates lengths and signs
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    n = lim.nv
    return tuple(np.broadcast_to(np.asarray(obj["qd_max_deg"], float), (n,)).tolist()), \
        tuple(np.broadcast_to(np.asarray(obj["qdd_max_deg"], float), (n,)).tolist())


def paper_limits() -> Limits:
    """Eq. (24): 159 deg/s on J1-J4, 179 deg/s on J5-J6, 2000 deg/s^2 on all joints.

    Returns:
      The Indy7's `Limits`.
    """
    return make_limits(PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG)
