"""Roll out the limits-aware QP peers: the JAX QP IK (`simulate_qp`), Pink (`simulate_pink`) and
Drake (`simulate_drake`).

All keep FDC's joint limits (their `QPGains` carry them) and are judged by the same `Metrics`
as every controller. The JAX peer is one `lax.scan` like the others; Pink's and Drake's IK run in a
Python loop (`fdc_jax.control.baselines.pink_ik.pink_reference`,
`fdc_jax.control.baselines.drake_ik.drake_reference`) and the plant then follows the recorded
reference in one jitted scan (`replay`).
"""

from __future__ import annotations

import jax

from fdc_jax.control.baselines.common import BaselineConfig
from fdc_jax.control.baselines.drake_ik import DrakeReference, drake_reference
from fdc_jax.control.baselines.pink_ik import PinkReference, pink_reference, replay
from fdc_jax.control.baselines.qp_ik import QPGains, qp_ik
from fdc_jax.control.limits import Limits
from fdc_jax.control.targets import Trajectory
from fdc_jax.model.robot import Robot
from fdc_jax.sim.metrics import Metrics
from fdc_jax.sim.rollout import simulate
from fdc_jax.control.controller import StepLog


def simulate_qp(nominal: Robot, gains: QPGains, traj: Trajectory, limits: Limits, real: Robot | None = None,
                config: BaselineConfig | None = None, decimation: int = 1) -> tuple[Metrics, StepLog]:
    """The JAX QP IK peer over one trajectory (vmap over trajectories or gains to batch).

    Args:
      nominal: the nominal arm.
      gains: the `QPGains` (`make_qp_gains(limits, nominal)`).
      traj: the `Trajectory`.
      limits: the `Limits` the motion is judged by.
      real: the real plant, or None.
      config: static configuration (default `BaselineConfig()`).
      decimation: keep the log of every d-th step.

    Returns:
      (`Metrics`, decimated `StepLog`).
    """
    return simulate(qp_ik(nominal, real, gains, config), traj, limits, decimation=decimation)


simulate_qp_jit = jax.jit(simulate_qp, static_argnames=("config", "decimation"))


def _replay(nominal, gains, traj, limits, q_ref, qd_ref, real, config, decimation):
    return simulate(replay(nominal, real, gains, config, q_ref, qd_ref), traj, limits, decimation=decimation)


_replay_jit = jax.jit(_replay, static_argnames=("config", "decimation"))


def simulate_recorded(peer: str, nominal: Robot, gains: QPGains, traj: Trajectory, limits: Limits,
                      real: Robot | None = None, config: BaselineConfig | None = None, decimation: int = 1
                      ) -> tuple[Metrics, StepLog, PinkReference | DrakeReference]:
    """A Python-loop peer over one trajectory: its IK ("pink": Pink, "drake": Drake), then the plant over its reference.

    Pink: a QP without a solution at step k leaves the reference NaN from k on, and the rollout
    reports it as diverged there. Drake: such a period brakes (`drake_reference`).

    Args:
      peer: "pink" or "drake".
      nominal: the nominal arm.
      gains: the `QPGains`.
      traj: the `Trajectory`.
      limits: the `Limits` the motion is judged by.
      real: the real plant, or None.
      config: static configuration (default `BaselineConfig()`; its null_gain is Drake's K).
      decimation: keep the log of every d-th step.

    Returns:
      (`Metrics`, decimated `StepLog`, the `PinkReference` or `DrakeReference` with its wall time).

    Raises:
      ImportError: without the optional `peers` (Pink) or `drake` extra.
      ValueError: for another peer.
    """
    config = BaselineConfig() if config is None else config
    if peer == "pink":
        ref = pink_reference(nominal, gains, traj, config.dt)
    elif peer == "drake":
        ref = drake_reference(nominal, gains, traj, config.dt, config.null_gain)
    else:
        raise ValueError(f"unknown recorded peer '{peer}': expected pink or drake")
    metrics, log = _replay_jit(nominal, gains, traj, limits, ref.q, ref.qd, real, config, decimation)
    return metrics, log, ref


def simulate_pink(*args, **kwargs) -> tuple[Metrics, StepLog, PinkReference]:
    """`simulate_recorded("pink", ...)`: the Pink peer."""
    return simulate_recorded("pink", *args, **kwargs)


def simulate_drake(*args, **kwargs) -> tuple[Metrics, StepLog, DrakeReference]:
    """`simulate_recorded("drake", ...)`: the Drake peer."""
    return simulate_recorded("drake", *args, **kwargs)
