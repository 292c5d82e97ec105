"""The arm options of `fdc-jax simulate`, `gains` and `terms`: --model, --site, --limits, --real-model.

    --model FILE        nominal model, MJCF (.xml) or URDF (.urdf); default models/indy7.xml
    --site NAME         end effector: a site, or a body / URDF link of that name (default tcp)
    --limits FILE.json  {"qd_max_deg": [...], "qdd_max_deg": [...]}, one value per joint or one for all,
                        optionally "q_min_deg", "q_max_deg" (joint ranges) and "tau_max" [N m], which
                        override the model's own (jnt_range, actuator force ranges);
                        default: <model>_limits.json beside the model if there is one, else eq. (24)
                        for a 6-DOF arm (the paper's Indy7 limits, with a warning for another arm)
    --real-model FILE   real plant for --nric, and the plant whose joint inertia sizes derived NRIC
                        gains; default: for models/indy7.xml its hand-written models/indy7_real.xml,
                        for any other arm a real plant derived from the nominal model
                        (fdc_jax.model.real_plant)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, NamedTuple

# The library is imported inside the functions: building the parser must not import JAX before
# `fdc_jax.cli._setup_jax` has chosen the precision.


def add_arm_options(parser: argparse.ArgumentParser, limits: bool = True, real: bool = False) -> None:
    """Add --model, --site (and --limits, --real-model) to a sub-command's parser.

    Args:
      parser: the sub-command's parser.
      limits: add --limits.
      real: add --real-model.
    """
    parser.add_argument("--model", help="nominal model, MJCF or URDF (default models/indy7.xml)")
    parser.add_argument("--site", default="tcp", help="end-effector site, or body / URDF link (default tcp)")
    if limits:
        parser.add_argument("--limits", help="LIMITS.json with qd_max_deg, qdd_max_deg, optionally q_min_deg, "
                            "q_max_deg, tau_max over the model's own (default: <model>_limits.json beside "
                            "the model, else eq. (24) for 6 joints)")
    if real:
        parser.add_argument("--real-model", help="real plant model for --nric, whose joint inertia sizes derived "
                            "NRIC gains (default: derived from --model by fdc_jax.model.real_plant's rules; "
                            "models/indy7_real.xml for models/indy7.xml)")


class Arm(NamedTuple):
    """The arm a command runs on."""

    nominal: Any  # fdc_jax.model.robot.Robot
    limits: Any  # fdc_jax.control.limits.Limits (with the model's joint ranges and torque limits where the
    # limits file gives none), None where the command takes no limits
    limits_source: str  # the limits file, or "eq. (24)"


def load_arm(args, dtype=None, need_limits: bool = True) -> Arm:
    """The nominal robot and its limits from the parsed options.

    Args:
      args: the parsed options (model, site, and limits where the command has them).
      dtype: float dtype of the model (default: JAX's default float).
      need_limits: False for a command that only shows the limits (`terms`): an arm of other than 6
        joints without a limits file then gets none (limits None, source "none given") instead of
        the error.

    Returns:
      `Arm` (nominal, limits, limits_source).

    Raises:
      ValueError: naming bad input (a model that does not load or has fewer than 6 joints; a
        non-6-joint arm without --limits; a bad limits file).
    """
    from fdc_jax.control.gains import TASK_DIM
    from fdc_jax.model.published import notes_line
    from fdc_jax.model.robot import NOMINAL_MODEL, load_robot
    model = getattr(args, "model", None)
    robot = load_robot(model or NOMINAL_MODEL, site=args.site, dtype=dtype)
    if robot.nv < TASK_DIM:
        locked = [n for n in robot.notes if n.startswith("locked the joints")]  # a site before the last joint
        raise ValueError(f"model {robot.path}: {robot.nv} hinge joints move '{args.site}'; a 6-D task (position "
                         f"and orientation) needs at least 6" + (f" ({locked[0]})" if locked else ""))
    arm = _arm_with_limits(args, robot, model, need_limits)
    from fdc_jax.model.home import home_choice
    from fdc_jax.model.robot import float32_note
    home = home_choice(robot)[1] if model is not None else ""
    said = [s for s in (notes_line(robot.notes) if robot.notes else "", home, float32_note(robot)) if s]
    if said:  # one line, once the arm is taken (an error is its one line): what loading dropped, a home chosen
        print(f"fdc-jax: note: model {Path(robot.path).name}: {'; '.join(said)}", file=sys.stderr)
    return arm


def _arm_with_limits(args, robot, model, need_limits: bool) -> Arm:
    """`load_arm`'s limits: --limits, the file beside the model, eq. (24) for 6 joints, or none."""
    from fdc_jax.control.limits import limits_beside, load_limits, paper_limits, with_model_limits
    if not hasattr(args, "limits"):
        return Arm(robot, None, "")
    path = args.limits
    if path is None and model is not None:
        beside = limits_beside(robot.path)
        path = beside if beside.is_file() else None
    if path is not None:
        return Arm(robot, with_model_limits(load_limits(path, robot.nv), robot), str(path))
    stated = _stated_velocities(robot) if model is not None else ""
    if robot.nv != len(paper_limits().qd_max):
        if not need_limits:
            return Arm(robot, None, f"none given (--limits LIMITS.json{stated})")
        raise ValueError(f"model {robot.path} has {robot.nv} joints: give its limits with --limits LIMITS.json"
                         f"{stated}")
    if model is not None:
        print(f"fdc-jax: warning: no --limits for {Path(robot.path).name}: judging it by the Indy7's "
              f"eq. (24){stated}", file=sys.stderr)
    return Arm(robot, with_model_limits(paper_limits(), robot), "eq. (24)")


def _stated_velocities(robot) -> str:
    """A clause (from "; ") quoting the joint velocity limits a URDF model states, and the accelerations
    where it states them too (Drake's ``drake:acceleration``), in the limits file's form; "" for another
    model or a URDF without velocities."""
    import numpy as np
    from fdc_jax.model.arm_limits import urdf_acceleration_limits, urdf_velocity_limits
    m = robot.mj_model()
    names = [m.joint(j).name for j in range(m.njnt)]
    v = urdf_velocity_limits(robot.path, names)
    if v is None:
        return ""
    a = urdf_acceleration_limits(robot.path, names)
    qd = np.round(np.rad2deg(v), 1).tolist()
    if a is not None:
        return (f"; its URDF states joint velocity and (drake:acceleration) acceleration limits: put them in "
                f"--limits, e.g. {{\"qd_max_deg\": {qd}, \"qdd_max_deg\": {np.round(np.rad2deg(a), 1).tolist()}}}")
    return (f"; its URDF states joint velocity limits but no accelerations: put both in "
            f"--limits, e.g. {{\"qd_max_deg\": {qd}, \"qdd_max_deg\": [...]}}")


def real_plant(args, nominal, dtype=None) -> tuple[Any, dict]:
    """The real plant (a `Robot`) and a description of where it came from (for the output).

    Args:
      args: the parsed options (real_model where the command has it).
      nominal: the nominal `Robot`.
      dtype: float dtype of the model (default: JAX's default float).

    Returns:
      (robot, {"source": ..., "rules": [...]}).

    Raises:
      ValueError: as `real_plant_for`.
    """
    from fdc_jax.model.real_plant import real_plant_for
    return real_plant_for(nominal, getattr(args, "real_model", None), dtype=dtype)
