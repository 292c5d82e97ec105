"""Symmetric joint velocity and acceleration limits of eq. (3), the paper's values, eq. (24), and
limits files of any arm; optionally the arm's joint ranges and torque limits.

The paper's limits are eq. (3)'s. An arm also has joint position ranges and torque limits: `Limits`
carries them as optional fields (None where unknown; inf in a joint that has none), read from the
model (`with_model_limits`, from `fdc_jax.model.arm_limits`) and overridden by a limits file
(``q_min_deg``, ``q_max_deg``, ``tau_max``). The metrics report them and the governor can keep the
nominal robot inside them (`fdc_jax.control.governor_limits`, our addition); nothing else reads them.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.gains import NV, _vec, pytree_dataclass

PAPER_QD_MAX_DEG = (159.0, 159.0, 159.0, 159.0, 179.0, 179.0)  # eq. (24) [deg/s]
PAPER_QDD_MAX_DEG = (2000.0,) * 6  # eq. (24) [deg/s^2]
LIMITS_KEYS = ("qd_max_deg", "qdd_max_deg")  # the keys of a limits file and of a study's [limits]
JOINT_LIMITS_KEYS = ("q_min_deg", "q_max_deg", "tau_max")  # optional keys of a limits file [deg, deg, N m]


@pytree_dataclass
class Limits:
    """Symmetric joint velocity and acceleration limits of eq. (3)."""

    qd_max: jax.Array  # (nv,) [rad/s]
    qdd_max: jax.Array  # (nv,) [rad/s^2]
    q_min: jax.Array | None = None  # (nv,) joint range, lower end [rad] (-inf: none), or None: unknown
    q_max: jax.Array | None = None  # (nv,) upper end [rad] (inf: none)
    tau_max: jax.Array | None = None  # (nv,) |tau_i| <= tau_max_i [N m] (inf: none)

    @property
    def nv(self) -> int:
        return int(self.qd_max.shape[-1])

    def scaled(self, s) -> Limits:
        """The limits of eq. (3) times s (a limit scale such as 0.5 x eq. (24), or 1 - a margin);
        joint ranges and torque limits unchanged."""
        return dataclasses.replace(self, qd_max=self.qd_max * s, qdd_max=self.qdd_max * s)


def make_limits(qd_max_deg, qdd_max_deg, nv: int | None = None, q_min_deg=None, q_max_deg=None,
                tau_max=None) -> Limits:
    """Validated `Limits` from degrees: |qdot_i| <= qd_max_i, |qddot_i| <= qdd_max_i (eq. 3), and
    optionally q_min_i <= q_i <= q_max_i, |tau_i| <= tau_max_i.

    Args:
      qd_max_deg: joint velocity limits [deg/s], one per joint or one for all.
      qdd_max_deg: joint acceleration limits [deg/s^2], likewise.
      nv: joints of the arm (default: the length of the lists, 6 if both are scalars).
      q_min_deg, q_max_deg: joint range [deg] (-inf / inf: none), or None: unknown.
      tau_max: torque limits [N m] (inf: none), or None: unknown.

    Returns:
      The `Limits` in [rad/s], [rad/s^2], [rad], [N m].

    Raises:
      ValueError: naming the field for other lengths, non-finite or values <= 0, NaN, or a range
        with q_min >= q_max.
    """
    if nv is None:
        sizes = {int(np.size(x)) for x in (qd_max_deg, qdd_max_deg) if np.ndim(x) > 0}
        if len(sizes) > 1:
            raise ValueError(f"limits 'qd_max' and 'qdd_max' have different lengths {sorted(sizes)}")
        nv = sizes.pop() if sizes else NV
    joint = joint_limit_fields(nv, q_min_deg, q_max_deg, tau_max)
    return Limits(qd_max=jnp.deg2rad(_vec("qd_max", qd_max_deg, nv, kind="limit")),
                  qdd_max=jnp.deg2rad(_vec("qdd_max", qdd_max_deg, nv, kind="limit")), **joint)


def _joint_vec(name: str, value, nv: int, allow) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"limit '{name}' must be a number or a list of numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise ValueError(f"limit '{name}' must have shape ({nv},) or be a scalar, got shape {arr.shape}")
    if np.any(np.isnan(arr)) or not np.all(allow(arr)):
        raise ValueError(f"limit '{name}' has values out of bounds: {arr.tolist()}")
    return arr


def joint_limit_fields(nv: int, q_min_deg=None, q_max_deg=None, tau_max=None) -> dict:
    """The optional fields of `Limits` from degrees and N m, validated (None stays None).

    One of q_min_deg, q_max_deg alone leaves the other end unbounded. tau_max must be > 0 (inf
    allowed: no limit), a range finite or infinite with q_min < q_max.

    Returns:
      {"q_min": (nv,) [rad] | None, "q_max": ..., "tau_max": (nv,) [N m] | None}.

    Raises:
      ValueError: (one line naming the field) for a wrong length, NaN, tau_max <= 0, q_min >= q_max.
    """
    out = {"q_min": None, "q_max": None, "tau_max": None}
    if q_min_deg is not None or q_max_deg is not None:
        lo = _joint_vec("q_min_deg", -np.inf if q_min_deg is None else q_min_deg, nv, lambda a: a < np.inf)
        hi = _joint_vec("q_max_deg", np.inf if q_max_deg is None else q_max_deg, nv, lambda a: a > -np.inf)
        if np.any(lo >= hi):
            bad = [i for i in range(nv) if lo[i] >= hi[i]]
            raise ValueError(f"limits 'q_min_deg' >= 'q_max_deg' at joints {bad}: {lo[bad].tolist()} >= "
                             f"{hi[bad].tolist()}")
        out["q_min"], out["q_max"] = jnp.asarray(np.deg2rad(lo)), jnp.asarray(np.deg2rad(hi))
    if tau_max is not None:
        out["tau_max"] = jnp.asarray(_joint_vec("tau_max", tau_max, nv, lambda a: a > 0))
    return out


def with_model_limits(limits: Limits, robot) -> Limits:
    """`limits` with the joint ranges and torque limits the arm's model states where `limits` has none.

    A field already set (from a limits file) wins over the model's for every joint; fields the
    model has nothing for in any joint stay None (so a model without ranges or torque limits
    changes no compiled program).

    Args:
      limits: the `Limits` (e.g. of a limits file).
      robot: the `fdc_jax.model.robot.Robot` (its MuJoCo model, `fdc_jax.model.arm_limits`).

    Returns:
      The `Limits`.

    Raises:
      ValueError: if the merged range has q_min >= q_max somewhere.
    """
    from fdc_jax.model.arm_limits import arm_limits
    arm = arm_limits(robot.mj_model())
    fields = {}
    if limits.q_min is None and limits.q_max is None and np.any(np.isfinite(arm.q_min) | np.isfinite(arm.q_max)):
        fields["q_min"], fields["q_max"] = jnp.asarray(arm.q_min), jnp.asarray(arm.q_max)
    if limits.tau_max is None and np.any(np.isfinite(arm.tau_max)):
        fields["tau_max"] = jnp.asarray(arm.tau_max)
    out = dataclasses.replace(limits, **fields)
    if out.q_min is not None and np.any(np.asarray(out.q_min) >= np.asarray(out.q_max)):
        raise ValueError(f"model {robot.path}: a joint range has q_min >= q_max")
    return out


def limits_beside(model_path) -> Path:
    """Where an arm's limits file lies by convention: <model>_limits.json beside its MJCF or URDF file."""
    model_path = Path(model_path)
    return model_path.with_name(model_path.stem + "_limits.json")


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
    joint = read_joint_limits(path, len(qd))
    return make_limits(qd, qdd, **joint)


def read_joint_limits(path, nv: int) -> dict:
    """The optional keys ``q_min_deg``, ``q_max_deg`` [deg] and ``tau_max`` [N m] of a limits file.

    Args:
      path: limits JSON file (valid for `read_limits_deg`).
      nv: joints of the arm.

    Returns:
      {"q_min_deg": ..., "q_max_deg": ..., "tau_max": ...} with the keys the file has (values as
      written, validated by `joint_limit_fields`).

    Raises:
      ValueError: (one line naming the file and the key) for wrong lengths, NaN, tau_max <= 0 or
        q_min >= q_max.
    """
    read_limits_deg(path, nv)  # validates the file, these keys included
    obj = json.loads(Path(path).read_text())
    return {k: obj[k] for k in JOINT_LIMITS_KEYS if k in obj}


def read_limits_deg(path, nv: int | None = None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Joint limits in degrees from a limits JSON file ``{"qd_max_deg": [...], "qdd_max_deg": [...]}``.

    The file gives one value per joint or one for all. The optional keys ``q_min_deg``,
    ``q_max_deg`` and ``tau_max`` are read by `read_joint_limits`. Other keys whose values are text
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
    unknown = [k for k, v in obj.items() if k not in LIMITS_KEYS + JOINT_LIMITS_KEYS and not isinstance(v, str)]
    if missing or unknown:
        raise ValueError(f"{where}: missing keys {missing}, unknown keys {unknown} "
                         f"(expected {', '.join(LIMITS_KEYS)}, optionally {', '.join(JOINT_LIMITS_KEYS)}; "
                         f"text keys such as 'note' are allowed)")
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
    try:
        joint_limit_fields(n, **{k: obj[k] for k in JOINT_LIMITS_KEYS if k in obj})
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return tuple(np.broadcast_to(np.asarray(obj["qd_max_deg"], float), (n,)).tolist()), \
        tuple(np.broadcast_to(np.asarray(obj["qdd_max_deg"], float), (n,)).tolist())


def paper_limits() -> Limits:
    """Eq. (24): 159 deg/s on J1-J4, 179 deg/s on J5-J6, 2000 deg/s^2 on all joints.

    Returns:
      The Indy7's `Limits`.
    """
    return make_limits(PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG)
