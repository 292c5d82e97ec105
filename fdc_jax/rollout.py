"""Roll a controller step out over a trajectory with `lax.scan`; the FDC `simulate` entry point.

`rollout(step, state0, traj, limits, dt, decimation, checkpoint)` works for any step with the
signature `(state, TargetSample) -> (state, StepLog)`: the FDC step and the baselines alike.
It accumulates `Metrics` at every step, keeps one log sample every `decimation` steps, freezes
a rollout at the first non-finite or blown-up state (flagged `diverged`, so a vmapped batch is
never poisoned by one bad member), and with `checkpoint=True` rematerialises each chunk of
`decimation` steps in the backward pass so gradients of 20,000-step rollouts fit in memory.
"""

from __future__ import annotations

import functools
from typing import Callable

import jax
import jax.numpy as jnp

from fdc_jax.controller import ControllerState, StepLog, fdc_step, init_state
from fdc_jax.gains import ControllerConfig, Gains, Limits
from fdc_jax.metrics import Metrics, accumulate, blew_up, finalize, init_acc
from fdc_jax.robot import Robot
from fdc_jax.targets import TargetSample, Trajectory


def rollout(step: Callable, state0, traj: Trajectory, limits: Limits, dt: float,
            decimation: int = 1, checkpoint: bool = False) -> tuple[Metrics, StepLog]:
    """Scan `step` over `traj`; return (metrics over every step, log every `decimation` steps)."""
    T = traj.t.shape[0]
    if decimation < 1 or T % decimation:
        raise ValueError(f"decimation must divide the trajectory length {T}, got {decimation}")
    targets = jax.tree_util.tree_map(lambda x: x.reshape((T // decimation, decimation) + x.shape[1:]),
                                     traj.samples())
    index = jnp.arange(T).reshape(T // decimation, decimation)

    def one(carry, xs):
        state, acc = carry
        target, k = xs
        new, log = step(state, target)
        valid = ~acc.diverged & ~blew_up(new)
        new = jax.tree_util.tree_map(lambda a, b: jnp.where(valid, a, b), new, state)
        acc = accumulate(acc, log, limits, valid, k)
        return (new, acc), log

    def chunk(carry, xs):
        carry, logs = jax.lax.scan(one, carry, xs)
        return carry, jax.tree_util.tree_map(lambda x: x[-1], logs)

    if checkpoint:
        chunk = jax.checkpoint(chunk)
    acc0 = init_acc(traj.q0.shape[-1], traj.p.dtype)
    (_, acc), logs = jax.lax.scan(chunk, (state0, acc0), (targets, index))
    return finalize(acc, dt), logs


def simulate(nominal: Robot, gains: Gains, traj: Trajectory, config: ControllerConfig,
             limits: Limits, real: Robot | None = None, decimation: int = 1,
             checkpoint: bool = False) -> tuple[Metrics, StepLog]:
    """Run FDC over one trajectory for one gain set; vmap over `gains` or `traj` to batch.

    `real` is the real plant (needed when config.nric). Logs hold every `decimation`-th step.
    """
    step = functools.partial(fdc_step, nominal, real, gains, config)
    return rollout(step, init_state(traj.q0), traj, limits, config.dt, decimation, checkpoint)


simulate_jit = jax.jit(simulate, static_argnames=("config", "decimation", "checkpoint"))
