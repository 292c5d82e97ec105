"""Budgets in rollout steps: what a sweep spends, and how many gradient steps the same buys.

The unit is one controller step on one path ("row step"): a sweep of N gain sets on n paths of T
samples spends N n T. A checkpointed gradient step on m paths costs about (3 + k + h + c) m T: a
forward pass, its recomputation and the backward pass, k line-search trials, h = 1 where the
trials are judged on the next step's paths (the step's start judged there too), c = 1 for the
common descent's second backward pass.
"""

from __future__ import annotations

from typing import NamedTuple


class GradientBudget(NamedTuple):
    """The gradient tuner's share of a budget, in whole epochs."""

    steps: int  # gradient steps (epochs x steps_per_epoch)
    epochs: int
    steps_per_epoch: int  # ceil(paths / batch)
    cost: int  # rollouts per step and path
    row_steps: int  # rollout steps the steps spend: cost x steps x batch x T


def step_cost(line_search: int = 0, next_paths: bool = False, common: bool = False) -> int:
    """Rollouts per gradient step and path: 3 + line_search + next_paths + common."""
    return 3 + int(line_search) + bool(next_paths) + bool(common)


def sweep_row_steps(n_sets: int, n_paths: int, samples: int) -> int:
    """Rollout steps of n_sets gain sets on n_paths paths of `samples` samples each."""
    return int(n_sets) * int(n_paths) * int(samples)


def gradient_budget(row_steps: int, n_paths: int, batch: int, samples: int, cost: int) -> GradientBudget:
    """The whole epochs of `batch`-path steps over `n_paths` paths that `row_steps` buys.

    Raises:
      ValueError: where the budget buys no whole epoch.
    """
    steps = int(row_steps) // (cost * batch * samples) if row_steps > 0 else 0
    per_epoch = -(-int(n_paths) // int(batch))
    if steps < per_epoch:  # whole epochs only: a partial one would overrun the budget
        raise ValueError(f"the gradient tuner's budget buys {steps} steps of {batch} paths, less than one epoch of "
                         f"its {n_paths} paths ({per_epoch} steps): fewer gradient_paths or a smaller grad_batch")
    epochs = steps // per_epoch
    return GradientBudget(epochs * per_epoch, epochs, per_epoch, cost, cost * epochs * per_epoch * batch * samples)
