"""The numbers of a compiled arm model, checked before anything is traced, and MuJoCo's warnings
kept off the terminal.

MuJoCo compiles a model with a NaN or an infinity in many fields (a joint's damping, a body's
position, an inertia given as ``inf``) and with a negative armature, damping or friction loss; it
only warns, on stdout and in a ``MUJOCO_LOG.TXT`` written to the working directory (or through
Python's `warnings`). The dynamics FDC reads would then be NaN or indefinite (a negative armature
makes M(q) indefinite, eq. (1)), and a rollout silently NaN; a joint range given upper first is
taken as no range at all. `check_numbers` refuses such a model
with one line naming the field and the joint or body; `mujoco_warnings` collects what MuJoCo says
while a model is read and compiled, so that it can be reported in one note instead.
"""

from __future__ import annotations

import contextlib
import warnings

import mujoco
import numpy as np

# (field of MjModel, object it is indexed by, test the values must pass, what the test means)
_FINITE = "finite"
_NONNEG = "finite and >= 0"
_NOT_NAN = "a number (not NaN)"
_FIELDS = (
    ("body_pos", mujoco.mjtObj.mjOBJ_BODY, _FINITE), ("body_quat", mujoco.mjtObj.mjOBJ_BODY, _FINITE),
    ("body_ipos", mujoco.mjtObj.mjOBJ_BODY, _FINITE), ("body_iquat", mujoco.mjtObj.mjOBJ_BODY, _FINITE),
    ("body_mass", mujoco.mjtObj.mjOBJ_BODY, _NONNEG), ("body_inertia", mujoco.mjtObj.mjOBJ_BODY, _NONNEG),
    ("jnt_pos", mujoco.mjtObj.mjOBJ_JOINT, _FINITE), ("jnt_axis", mujoco.mjtObj.mjOBJ_JOINT, _FINITE),
    ("jnt_range", mujoco.mjtObj.mjOBJ_JOINT, _FINITE), ("jnt_actfrcrange", mujoco.mjtObj.mjOBJ_JOINT, _NOT_NAN),
    ("dof_armature", mujoco.mjtObj.mjOBJ_DOF, _NONNEG), ("dof_damping", mujoco.mjtObj.mjOBJ_DOF, _NONNEG),
    ("dof_frictionloss", mujoco.mjtObj.mjOBJ_DOF, _NONNEG),
    ("site_pos", mujoco.mjtObj.mjOBJ_SITE, _FINITE), ("site_quat", mujoco.mjtObj.mjOBJ_SITE, _FINITE),
)
_PASS = {_FINITE: np.isfinite, _NONNEG: lambda x: np.isfinite(x) & (x >= 0), _NOT_NAN: lambda x: ~np.isnan(x)}


def check_numbers(m: mujoco.MjModel, where: str) -> None:
    """Refuse a model whose dynamics would be NaN or indefinite (module docstring).

    Args:
      m: the compiled model.
      where: names the model in the message ("model path/to/arm.xml").

    Raises:
      ValueError: (one line) naming the first bad field, its element and value, and what it must be.
    """
    for field, obj, rule in _FIELDS:
        x = np.asarray(getattr(m, field), dtype=np.float64)
        bad = ~_PASS[rule](x.reshape(x.shape[0], -1)).all(axis=1) if x.size else np.zeros(0, bool)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            kind = {mujoco.mjtObj.mjOBJ_DOF: "joint", mujoco.mjtObj.mjOBJ_BODY: "body",
                    mujoco.mjtObj.mjOBJ_SITE: "site"}.get(obj, "joint")
            k = int(m.dof_jntid[i]) if obj == mujoco.mjtObj.mjOBJ_DOF else i
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT if obj == mujoco.mjtObj.mjOBJ_DOF else obj, k)
            value = np.round(x[i], 6).tolist()
            raise ValueError(f"{where}: {kind} '{name or f'#{k}'}' has {field.split('_', 1)[1]} {value}; "
                             f"it must be {rule}")
    rng = np.asarray(m.jnt_range, dtype=np.float64)
    reversed_ = np.flatnonzero(rng[:, 0] > rng[:, 1]) if m.njnt else np.zeros(0, int)
    if reversed_.size:  # MuJoCo's autolimits take such a joint as unlimited, silently
        j = int(reversed_[0])
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
        raise ValueError(f"{where}: joint '{name}' has range {np.round(rng[j], 6).tolist()}, lower above upper; "
                         f"give it as 'lower upper' (or no range for an unlimited joint)")
    g = np.asarray(m.opt.gravity)
    if not np.isfinite(g).all():
        raise ValueError(f"{where}: option gravity {g.tolist()} must be finite")


@contextlib.contextmanager
def mujoco_warnings():
    """Collect MuJoCo's warnings (its C handler and Python's `warnings`) in a list, printed nowhere.

    Yields:
      The list, filled with one string per warning (first line, whitespace collapsed).
    """
    said: list[str] = []
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: said.append(" ".join(str(msg).split())))
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield said
        said.extend(" ".join(str(w.message).split()) for w in caught)
    finally:
        mujoco.set_mju_user_warning(old)
