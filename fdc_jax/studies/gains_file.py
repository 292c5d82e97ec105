"""Gains files (JSON): the format `fdc-jax gains` writes and `--gains` reads."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from fdc_jax.control.config import DT
from fdc_jax.control.gains import Gains, make_gains
from fdc_jax.control.gains import GAIN_FIELDS, NV

_VECTOR_FIELDS = ("K", "D", "Ka", "Kp", "Ki")  # K, D (6,), Ka, Kp, Ki (nv,); the others are scalars
CONTROLLER = "controller"  # optional object: the controller the gains were chosen for
CONTROLLER_KEYS = ("mode", "saturation", "governor", "margin", "jerk_time")  # `control.config.mode` name, fields
DERIVATION = "derivation"  # optional object: how derived gains were made (`studies.recommended.rederive`)
CHECK = "check"  # optional object: how the gains did on held-out paths when they were written


def gains_to_json(gains: Gains, path: str | Path | None = None, controller: dict | None = None,
                  derivation: dict | None = None, check: dict | None = None) -> str:
    """The gains as JSON (vectors as lists of floats, b0, a, f_cut as floats).

    Args:
      gains: one `Gains` (unbatched).
      path: file to write the text to, or None.
      controller: the controller the gains are meant for ({"mode": ..., "saturation": ...,
        "governor": ..., "margin": ..., "jerk_time": ...}, any subset), written as the "controller"
        object; `fdc-jax simulate --gains` applies it.
      derivation: the record of derived gains (`Recommendation.derivation`), written as is.
      check: how the gains did on held-out paths, written as is.

    Returns:
      The JSON text.
    """
    obj = {}
    for k in GAIN_FIELDS:
        v = np.asarray(jax.device_get(getattr(gains, k)), dtype=np.float64)
        obj[k] = v.tolist() if k in _VECTOR_FIELDS else float(v)
    if controller:
        _check_controller(controller)
        obj[CONTROLLER] = dict(controller)
    for key, value in ((DERIVATION, derivation), (CHECK, check)):
        if value is not None:
            obj[key] = value
    text = json.dumps(obj, indent=2, allow_nan=False) + "\n"
    if path is not None:
        Path(path).write_text(text)
    return text


def gains_from_json(source: str | Path, dt: float = DT, impedance: str = "spd", nv: int | None = None) -> Gains:
    """Gains from a JSON text or file written by `gains_to_json`, validated by `make_gains`.

    Args:
      source: JSON text (starting with "{") or a file path.
      dt: control period [s].
      impedance: "spd" or "explicit".
      nv: joints of the arm (default: the length of Ka, or 6).

    Returns:
      The `Gains`.

    Raises:
      ValueError: for a missing file, invalid JSON, unknown or missing fields, or as `make_gains`.
    """
    obj = _read(source)
    unknown = set(obj) - set(GAIN_FIELDS) - {CONTROLLER, DERIVATION, CHECK}
    missing = set(GAIN_FIELDS) - set(obj)
    if unknown or missing:
        raise ValueError(f"gains JSON: unknown fields {sorted(unknown)}, missing fields {sorted(missing)}")
    if nv is None:
        nv = len(obj["Ka"]) if isinstance(obj["Ka"], list) and obj["Ka"] else NV
    return make_gains(obj["K"], obj["D"], b0=obj["b0"], a=obj["a"], f_cut=obj["f_cut"], Ka=obj["Ka"],
                      Kp=obj["Kp"], Ki=obj["Ki"], dt=dt, impedance=impedance, nv=nv)




def controller_from_json(source: str | Path) -> dict:
    """The "controller" object of a gains JSON text or file ({} when it has none).

    Args:
      source: JSON text (starting with "{") or a file path.

    Returns:
      A dict with a subset of `CONTROLLER_KEYS`.

    Raises:
      ValueError: for a missing file, invalid JSON, or unknown controller keys.
    """
    ctrl = _read(source).get(CONTROLLER, {})
    _check_controller(ctrl)
    return dict(ctrl)


def _check_controller(ctrl) -> None:
    if not isinstance(ctrl, dict) or set(ctrl) - set(CONTROLLER_KEYS):
        bad = sorted(set(ctrl) - set(CONTROLLER_KEYS)) if isinstance(ctrl, dict) else type(ctrl).__name__
        raise ValueError(f"gains JSON: '{CONTROLLER}' must be an object with keys among "
                         f"{', '.join(CONTROLLER_KEYS)}, got {bad}")


def _read(source) -> dict:
    text = str(source)
    if not text.lstrip().startswith("{"):
        path = Path(source)
        if not path.is_file():
            raise ValueError(f"gains file not found: {path}")
        text = path.read_text()
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"gains JSON is not valid: {exc}") from None
    if not isinstance(obj, dict):
        raise ValueError("gains JSON must be an object with the fields " + ", ".join(GAIN_FIELDS))
    return obj


def derivation_from_json(source: str | Path) -> dict | None:
    """The "derivation" object of a gains JSON text or file (None for gains not derived by the rule)."""
    return _read(source).get(DERIVATION)
