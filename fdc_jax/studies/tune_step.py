"""The jitted tuning step: one gradient step of a `TuneProblem`, with its line search (ours).

`make_step` binds a problem and an optimiser to one module-level jitted update, the problem a traced
argument (`fdc_jax.studies.tune.TuneProblem` is a pytree), so that every problem of the same arm,
settings and shapes shares one trace and one program in a process. The objective, its gradient and
the line search are those of `fdc_jax.studies.tune` (its module docstring).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from fdc_jax.studies.tune import TuneProblem


def make_step(problem: TuneProblem, optimizer: optax.GradientTransformation) -> "Step":
    """The jitted update (theta, opt_state, mult, trajs, refs, payload=None, check=None) -> (theta,
    opt_state, loss, aux, grads, ok); payload (n,) [kg] is the real plant's on each path of the batch.

    loss, aux and grads are those at the incoming theta; aux.step_taken is the fraction of adam's
    update u that the step applied. Without a line search it is 1; with `problem.line_search` k it
    is the best of 1, 1/2, ..., 2^-(k-1) by the objective L on the same batch (same multipliers),
    or 0 where none lowers L without a new diverged member (`fdc_jax.studies.tune`'s docstring). With
    `problem.line_search_paths` "next", `check` = (trajs, mult, payload) of other paths judges the
    trials instead, against L and the diverged count of theta itself on them; with
    `problem.line_search_keep_inside` a trial with more members outside `limits` than theta on the
    judging paths is refused as well. A step whose loss or
    gradient is not finite leaves theta and the optimiser state unchanged (ok = False, taken 0).
    """
    # The problem's arrays uncommitted (a loaded model's are committed to its device): a committed
    # argument commits the step's outputs, so its second call would see new argument types and compile again.
    return Step(jax.tree_util.tree_map(lambda x: jnp.asarray(np.asarray(x)), problem), optimizer)


def _step(problem: TuneProblem, optimizer, theta, opt_state, mult, trajs, refs, payload=None, check=None):
    """`make_step`'s update, `problem` a traced argument."""
    held = problem.checks_on_next
    if held and check is None:
        raise ValueError('line_search_paths = "next" needs the check batch (trajs, mult, payload)')
    (loss, aux), grads = problem.value_and_grad(theta, trajs, mult, refs, payload)
    leaves = jax.tree_util.tree_leaves(grads)
    ok = jnp.isfinite(loss) & jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves]))
    updates, new_state = optimizer.update(grads, opt_state, theta)
    taken = jnp.ones((), loss.dtype)
    if problem.line_search:
        fracs = 0.5 ** jnp.arange(problem.line_search, dtype=loss.dtype)
        if held:  # theta itself is judged on the check paths too: the first trial, at fraction 0
            fracs = jnp.concatenate([jnp.zeros(1, fracs.dtype), fracs])
        c_trajs, c_mult, c_kg = check if held else (trajs, mult, payload)
        cands = jax.vmap(lambda c: jax.tree_util.tree_map(lambda x, u: x + c * u, theta, updates))(fracs)
        trial, trial_aux = jax.vmap(lambda th: problem.objective(th, c_trajs, c_mult, refs, c_kg))(cands)
        ref, ref_div = (trial[0], trial_aux.n_diverged[0]) if held else (loss, aux.n_diverged)
        fair = jnp.isfinite(trial) & (trial_aux.n_diverged <= ref_div)
        if problem.descent == "common":  # the tail on the judging paths no worse than theta's there
            fair &= trial_aux.tail <= (trial_aux.tail[0] if held else aux.tail)
        if problem.line_search_keep_inside:  # members outside the (training) limits: no more than theta's
            n_out = lambda a: jnp.sum(jnp.any(a.member_violation > 0, axis=-1), axis=-1)
            fair &= n_out(trial_aux) <= (n_out(trial_aux)[0] if held else n_out(aux))
        trial = jnp.where(fair, trial, jnp.inf)
        best = jnp.argmin(trial)
        taken = jnp.where(trial[best] < ref, fracs[best], 0.0)
    taken = jnp.where(ok, taken, 0.0)
    new_theta = jax.tree_util.tree_map(lambda x, u: (x + taken * u).astype(x.dtype), theta, updates)
    keep = lambda a, b: jax.tree_util.tree_map(lambda x, y: jnp.where(ok, x, y), a, b)  # 0 x NaN is NaN
    return keep(new_theta, theta), keep(new_state, opt_state), loss, aux._replace(step_taken=taken), grads, ok


_jitted_step = jax.jit(_step, static_argnums=1)  # one trace per problem structure and optimiser, per process


class Step(NamedTuple):
    """The update of `make_step`: `_jitted_step` with its problem and optimiser bound.

    Problems of equal structure (the same arm, settings and shapes) and the same optimiser object share
    one trace and one program, so a second tuning run in the process does not trace again.
    """

    problem: TuneProblem
    optimizer: optax.GradientTransformation

    def __call__(self, theta, opt_state, mult, trajs, refs, payload=None, check=None):
        return _jitted_step(self.problem, self.optimizer, theta, opt_state, mult, trajs, refs, payload, check)

    def lower(self, theta, opt_state, mult, trajs, refs, payload=None, check=None) -> "LoweredStep":
        """The update lowered for these arguments (those of a call), to compile ahead of time."""
        args = theta, opt_state, mult, trajs, refs, payload, check  # all given: one signature, one trace
        return LoweredStep(_jitted_step.lower(self.problem, self.optimizer, *args), self.problem)


class LoweredStep(NamedTuple):
    """`Step.lower`'s program; `compile()` gives one called as the step is."""

    lowered: object
    problem: TuneProblem

    def compile(self) -> "CompiledStep":
        return CompiledStep(self.lowered.compile(), self.problem)


class CompiledStep(NamedTuple):
    """A compiled `Step`, called as the step is; `memory_analysis` is XLA's."""

    compiled: object
    problem: TuneProblem

    def __call__(self, theta, opt_state, mult, trajs, refs, payload=None, check=None):
        return self.compiled(self.problem, theta, opt_state, mult, trajs, refs, payload, check)

    def memory_analysis(self):
        return self.compiled.memory_analysis()
