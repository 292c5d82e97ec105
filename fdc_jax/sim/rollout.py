"""Roll any `Controller` out over a trajectory with `lax.scan`: `simulate` and `rollout`.

`simulate(controller, traj, limits)` rolls out any controller of `fdc_jax.control` (FDC and its
peers alike); `rollout(step, state0, traj, limits, dt, ...)` is the scan underneath, for any step
with the signature `(state, TargetSample) -> (state, StepLog)`.
It accumulates `Metrics` at every step, keeps one log sample every `decimation` steps, freezes
a rollout at the first non-finite or blown-up state (flagged `diverged`, so a vmapped batch is
never poisoned by one bad member), and with `checkpoint=True` rematerialises each chunk of
`decimation` steps in the backward pass so gradients of 20,000-step rollouts fit in memory.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from fdc_jax.common.scalarize import scalarize
from fdc_jax.control.baselines import BaselineConfig, controller as baseline_controller
from fdc_jax.control.controller import Controller, StepLog
from fdc_jax.control.fdc import fdc
from fdc_jax.control.config import ControllerConfig
from fdc_jax.control.gains import Gains
from fdc_jax.control.limits import Limits
from fdc_jax.sim.metrics import Metrics, accumulate, blew_up, finalize, init_acc
from fdc_jax.model.robot import Robot
from fdc_jax.model.linalg import full_precision
from fdc_jax.control.targets import Trajectory


@full_precision
def rollout(step: Callable, state0, traj: Trajectory, limits: Limits, dt: float,
            decimation: int = 1, checkpoint: bool = False, unroll: int = 1,
            path: jax.Array | None = None, scalar: bool = False) -> tuple[Metrics, StepLog]:
    """Scan `step` over `traj`; return (metrics over every step, the logs of steps 0, d, 2d, ...).

    Any length T works: the last chunk is padded with the final target and the padded steps
    change neither the state nor the metrics. Log sample i is the log of step i * decimation,
    at time `traj.t[::decimation][i]`.

    Args:
      step: step(state, target) -> (state, StepLog), pure.
      state0: the controller state at t = 0.
      traj: the `Trajectory`, T samples.
      limits: the `Limits` of eq. (3).
      dt: control period [s].
      decimation: d, keep the log of every d-th step.
      checkpoint: rematerialise each chunk in the backward pass (less memory under grad).
      unroll: steps per iteration of the compiled loop within a chunk (`lax.scan`'s unroll): fewer
        loop iterations, and on accelerators fewer kernel launches, for a larger program; the
        arithmetic of each step is unchanged.
      path: None: `traj` is the trajectory. An integer index: `traj` is a stack of trajectories
        (leading axis) and the rollout follows `traj[path]`, reading each step's target from the
        stack inside the loop, so a vmap over `path` shares one copy of the stack instead of
        gathering a whole trajectory per batch member. The targets, and so the results, are the
        same.
      scalar: trace `step` entry by entry (`fdc_jax.common.scalarize`): the same values up to the order of
        sums, as one fused program a step under vmap, several times faster on a GPU and slower on a CPU
        (benchmarks/RESULTS.md). Forward only: not for rollouts that are differentiated.

    Returns:
      (`Metrics`, `StepLog` with leading axis ceil(T / d)).

    Raises:
      ValueError: if `decimation` or `unroll` < 1.
    """
    T = traj.t.shape[-1]
    if decimation < 1:
        raise ValueError(f"decimation must be a positive integer, got {decimation}")
    if isinstance(unroll, bool) or not isinstance(unroll, int) or unroll < 1:
        raise ValueError(f"unroll must be a positive integer, got {unroll!r}")
    step = scalarize(step) if scalar else step
    n_chunks = -(-T // decimation)
    pad = n_chunks * decimation - T

    def chunked(x):
        x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]) if pad else x
        return x.reshape((n_chunks, decimation) + x.shape[1:])

    index = jnp.arange(n_chunks * decimation).reshape(n_chunks, decimation)
    if path is None:
        targets = jax.tree_util.tree_map(chunked, traj.samples())
        target_at = lambda target, k: target
    else:  # padded steps (k >= T) read the final target, as `chunked` repeats it
        targets, stack = None, traj.samples()
        target_at = lambda _, k: jax.tree_util.tree_map(lambda x: x[path, jnp.minimum(k, T - 1)], stack)

    def one(carry, xs):
        state, acc = carry
        target, k = xs
        target = target_at(target, k)
        active = k < T
        new, log = step(state, target)
        valid = ~acc.diverged & ~blew_up(new)
        new = jax.tree_util.tree_map(lambda a, b: jnp.where(valid & active, a, b), new, state)
        acc_next = accumulate(acc, log, limits, valid, k)
        acc = jax.tree_util.tree_map(lambda a, b: jnp.where(active, a, b), acc_next, acc)
        return (new, acc), log

    def chunk(carry, xs):
        carry, logs = jax.lax.scan(one, carry, xs, unroll=min(unroll, decimation))
        return carry, jax.tree_util.tree_map(lambda x: x[0], logs)

    if checkpoint:
        chunk = jax.checkpoint(chunk)
    acc0 = init_acc(traj.q0.shape[-1], traj.p.dtype)
    (_, acc), logs = jax.lax.scan(chunk, (state0, acc0), (targets, index))
    return finalize(acc, dt), logs


def simulate(controller, traj: Trajectory, limits: Limits, *args, decimation: int = 1,
             checkpoint: bool = False, unroll: int = 1, path: jax.Array | None = None, scalar: bool = False,
             **kwargs) -> tuple[Metrics, StepLog]:
    """Run one controller over one trajectory; vmap over gains or trajectories to batch.

    Two forms::

        simulate(controller, traj, limits, decimation=1, checkpoint=False)
        simulate(nominal, gains, traj, config, limits, real=None, decimation=1, checkpoint=False)

    The first takes any `Controller` (`fdc_jax.control.fdc.fdc`, `fdc_jax.control.baselines.hinf`,
    ...); the second is shorthand for ``simulate(fdc(nominal, real, gains, config, limits), traj,
    limits)``: the constraint saturations keep the limits the motion is judged by.

    Args:
      controller: a `Controller` built inside the traced function (so its gains are traced).
      traj: one `Trajectory`; limits: the `Limits` of eq. (3) the motion is judged by.
      decimation: keep one log sample every `decimation` steps.
      checkpoint: rematerialise each chunk of `decimation` steps in the backward pass.
      unroll: steps per compiled loop iteration (`rollout`); static.
      path: None, or the index of the trajectory to follow in a stack `traj` (`rollout`).
      scalar: trace the step entry by entry (`rollout`); static, forward only.

    Returns:
      (`Metrics` over every step, `StepLog` of steps 0, d, 2d, ...).
    """
    if not isinstance(controller, Controller):
        return _simulate_fdc(controller, traj, limits, *args, decimation=decimation, checkpoint=checkpoint,
                             unroll=unroll, path=path, scalar=scalar, **kwargs)
    if args or kwargs:
        raise TypeError("simulate(controller, traj, limits, decimation=..., checkpoint=..., unroll=..., path=..., "
                        "scalar=...) takes no other arguments")
    q0 = traj.q0 if path is None else traj.q0[path]
    return rollout(controller.step, controller.init(q0), traj, limits, controller.dt, decimation, checkpoint,
                   unroll, path, scalar)


def _simulate_fdc(nominal: Robot, gains: Gains, traj: Trajectory, config: ControllerConfig,
                  limits: Limits, real: Robot | None = None, decimation: int = 1,
                  checkpoint: bool = False, unroll: int = 1, path: jax.Array | None = None,
                  scalar: bool = False) -> tuple[Metrics, StepLog]:
    return simulate(fdc(nominal, real, gains, config, limits), traj, limits, decimation=decimation,
                    checkpoint=checkpoint, unroll=unroll, path=path, scalar=scalar)


simulate_jit = jax.jit(_simulate_fdc, static_argnames=("config", "decimation", "checkpoint", "unroll", "scalar"))
simulate_jit.__doc__ = """`simulate(nominal, gains, traj, config, limits, real=None, ...)` (FDC), jitted."""


def simulate_baseline(name: str, nominal: Robot, gains, traj: Trajectory, limits: Limits,
                      real: Robot | None = None, config: BaselineConfig | None = None, decimation: int = 1,
                      checkpoint: bool = False) -> tuple[Metrics, StepLog]:
    """Run peer `name` ("hinf", "dls", "dls_adaptive", "jt") over one trajectory for one gain set.

    Args:
      name: a key of `BASELINES`.
      nominal: the nominal arm (the controller's model).
      gains: the peer's gains, or None for its defaults.
      traj: the `Trajectory`.
      limits: the `Limits` of eq. (3).
      real: the real plant, or None.
      config: the peer's `BaselineConfig`, or None for its default.
      decimation: keep the log of every d-th step.
      checkpoint: rematerialise each chunk in the backward pass.

    Returns:
      (`Metrics`, decimated `StepLog`).

    Raises:
      ValueError: for an unknown `name` or a bad `decimation`.
    """
    return simulate(baseline_controller(name, nominal, real, gains, config), traj, limits,
                    decimation=decimation, checkpoint=checkpoint)


simulate_baseline_jit = jax.jit(simulate_baseline, static_argnames=("name", "config", "decimation", "checkpoint"))
