"""fdc_jax: forward dynamics-based task-space control near kinematic singularities, in JAX/MJX.

The stable-PD impedance, selective joint damping, spring-force saturation and NRIC of the paper
as pure functions over MJX state, rolled out with `lax.scan` and batched with `vmap` for gain
studies. See README.md.
"""

__version__ = "0.1.0"

from fdc_jax.controller import ControllerState, StepLog, fdc_step, init_state
from fdc_jax.dynamics import RobotTerms, forward_dynamics, robot_terms, site_pose
from fdc_jax.gains import (ControllerConfig, Gains, Limits, make_gains, make_limits, mode, paper,
                           paper_fdc, paper_limits)
from fdc_jax.impedance import (explicit_pd_acceleration, joint_damping, pose_error,
                               saturate_spring_force, stable_pd_acceleration)
from fdc_jax.metrics import Metrics
from fdc_jax.nominal import nominal_plant_step
from fdc_jax.nric import nric_auxiliary_torque, real_plant_step
from fdc_jax.recommended import recommended_gains
from fdc_jax.robot import NOMINAL_MODEL, REAL_MODEL, Robot, load_robot, with_payload
from fdc_jax.rollout import rollout, simulate, simulate_jit
from fdc_jax.targets import TargetSample, Trajectory

__all__ = [
    "ControllerConfig",
    "ControllerState",
    "Gains",
    "Limits",
    "Metrics",
    "NOMINAL_MODEL",
    "REAL_MODEL",
    "Robot",
    "RobotTerms",
    "StepLog",
    "TargetSample",
    "Trajectory",
    "explicit_pd_acceleration",
    "fdc_step",
    "forward_dynamics",
    "init_state",
    "joint_damping",
    "load_robot",
    "make_gains",
    "make_limits",
    "mode",
    "nominal_plant_step",
    "nric_auxiliary_torque",
    "paper",
    "paper_fdc",
    "paper_limits",
    "pose_error",
    "real_plant_step",
    "recommended_gains",
    "robot_terms",
    "rollout",
    "saturate_spring_force",
    "simulate",
    "simulate_jit",
    "site_pose",
    "stable_pd_acceleration",
    "with_payload",
]
