"""fdc_jax: forward dynamics-based task-space control near kinematic singularities, in JAX/MJX.

The stable-PD impedance, selective joint damping, spring-force saturation and NRIC of the paper
as pure functions over MJX state, rolled out with `lax.scan` and batched with `vmap` for gain
studies. The package is layered, each layer importing only those before it:

    common -> model -> control -> sim -> studies -> paper -> cli

This module re-exports the public API. See README.md.
"""

__version__ = "0.1.0"

# common: the host CPU's split into XLA devices (before the first JAX computation)
from fdc_jax.common.devices import set_cpu_devices

# model: robots and their terms
from fdc_jax.model.arm_limits import ArmLimits
from fdc_jax.model.arm_limits import arm_limits
from fdc_jax.model.chain import site_pose
from fdc_jax.model.robot import NOMINAL_MODEL
from fdc_jax.model.robot import REAL_MODEL
from fdc_jax.model.robot import Robot
from fdc_jax.model.robot import RobotTerms
from fdc_jax.model.robot import load_robot
from fdc_jax.model.robot import with_payload
from fdc_jax.model.singularities import SingularKind
from fdc_jax.model.singularities import find_singularities
from fdc_jax.model.terms import forward_dynamics
from fdc_jax.model.terms import robot_terms

# control: one step of FDC and its peers
from fdc_jax.control import baselines
from fdc_jax.control.baselines import dls
from fdc_jax.control.baselines import hinf
from fdc_jax.control.baselines import jt
from fdc_jax.control.config import ControllerConfig
from fdc_jax.control.config import mode
from fdc_jax.control.controller import Controller
from fdc_jax.control.controller import StepLog
from fdc_jax.control.fdc import ControllerState
from fdc_jax.control.fdc import fdc
from fdc_jax.control.fdc import fdc_step
from fdc_jax.control.fdc import init_state
from fdc_jax.control.gains import Gains
from fdc_jax.control.gains import make_gains
from fdc_jax.control.gains import paper
from fdc_jax.control.gains import paper_fdc
from fdc_jax.control.impedance import explicit_pd_acceleration
from fdc_jax.control.impedance import pose_error
from fdc_jax.control.impedance import stable_pd_acceleration
from fdc_jax.control.limits import Limits
from fdc_jax.control.limits import make_limits
from fdc_jax.control.limits import paper_limits
from fdc_jax.control.limits import with_model_limits
from fdc_jax.control.nric import nric_auxiliary_torque
from fdc_jax.control.plants import nominal_plant_step
from fdc_jax.control.plants import real_plant_step
from fdc_jax.control.reshaping import joint_damping
from fdc_jax.control.reshaping import saturate_spring_force
from fdc_jax.control.targets import TargetSample
from fdc_jax.control.targets import Trajectory

# sim: rollouts, metrics, trajectories
from fdc_jax.sim import trajectories
from fdc_jax.sim.metrics import Metrics
from fdc_jax.sim.rollout import rollout
from fdc_jax.sim.rollout import simulate
from fdc_jax.sim.rollout import simulate_baseline
from fdc_jax.sim.rollout import simulate_jit
from fdc_jax.sim.trajectories.arm_paths import ArmPath
from fdc_jax.sim.trajectories.arm_paths import arm_families
from fdc_jax.sim.trajectories.files import load_npz as load_trajectory

# studies
from fdc_jax.studies.front_report import FrontReport
from fdc_jax.studies.front_report import measure_front
from fdc_jax.studies.hypervolume import hypervolume
from fdc_jax.studies.hypervolume import igd_plus
from fdc_jax.studies.pareto import nondominated
from fdc_jax.studies.recommended import recommended_gains

__all__ = [
    "ArmLimits",
    "ArmPath",
    "Controller",
    "ControllerConfig",
    "ControllerState",
    "FrontReport",
    "Gains",
    "Limits",
    "Metrics",
    "NOMINAL_MODEL",
    "REAL_MODEL",
    "Robot",
    "RobotTerms",
    "SingularKind",
    "StepLog",
    "TargetSample",
    "Trajectory",
    "arm_families",
    "arm_limits",
    "baselines",
    "dls",
    "explicit_pd_acceleration",
    "fdc",
    "fdc_step",
    "find_singularities",
    "forward_dynamics",
    "hinf",
    "hypervolume",
    "igd_plus",
    "init_state",
    "joint_damping",
    "jt",
    "load_robot",
    "load_trajectory",
    "make_gains",
    "set_cpu_devices",
    "make_limits",
    "measure_front",
    "mode",
    "nominal_plant_step",
    "nondominated",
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
    "simulate_baseline",
    "simulate_jit",
    "site_pose",
    "stable_pd_acceleration",
    "trajectories",
    "with_model_limits",
    "with_payload",
]
