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

from fdc_jax.controller import StepLog, fdc_step, init_state
from fdc_jax.gains import ControllerConfig, Gains, Limits
from fdc_jax.metrics import Metrics, accumulate, blew_up, finalize, init_acc
from fdc_jax.robot import Robot
from fdc_jax.targets import Trajectory


def rollout(step: Callable, state0, traj: Trajectory, limits: Limits, dt: float,
            decimation: int = 1, checkpoint: bool = False) -> tuple[Metrics, StepLog]:
    """Scan `step` over `traj`; return (metrics over every step, the logs of steps 0, d, 2d, ...).

    Any length T works: the last chunk is padded with the final target and the padded steps
    change neither the state nor the metrics. Log sample i is the log of step i * decimation,
    at time traj.t[::decimation][i].
    """
    T = traj.t.shape[0]
    if decimation < 1:
        raise ValueError(f"decimation must be a positive integer, got {decimation}")
    n_chunks = -(-T // decimation)
    pad = n_chunks * decimation - T

    def chunked(x):
        x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]) if pad else x
        return x.reshape((n_chunks, decimation) + x.shape[1:])

    targets = jax.tree_util.tree_map(chunked, traj.samples())
    index = jnp.arange(n_chunks * decimation).reshape(n_chunks, decimation)

    def one(carry, xs):
        state, acc = carry
        target, k = xs
        active = k < T
        new, log = step(state, target)
        valid = ~acc.diverged & ~blew_up(new)
        new = jax.tree_util.tree_map(lambda a, b: jnp.where(valid & active, a, b), new, state)
        acc_next = accumulate(acc, log, limits, valid, k)
        acc = jax.tree_util.tree_map(lambda a, b: jnp.where(active, a, b), acc_next, acc)
        return (new, acc), log

    def chunk(carry, xs):
        carry, logs = jax.lax.scan(one, carry, xs)
        return carry, jax.tree_util.tree_map(lambda x: x[0], logs)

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
