"""The path sets of the gain studies, and the one scheme of seeds they are drawn from.

A study's seed s fixes every path it judges; each set has its own offset from s, so that sets
never share a draw and a subset of kinds draws the same paths as the whole:

=====================  ==========================  ===========================================
set                    seed                        what
=====================  ==========================  ===========================================
training crossings     s + 11                      random singular crossings, kinds mixed
training figure-8s     s + 13                      random non-singular figure-eights
gradient extras        s + 17, s + 19              more of the training mix (gradient steps only)
held-out crossings     s + 101 + k                 kind k of `KINDS`, one seed per kind
held-out figure-8s     s + 201                     random non-singular figure-eights
held-out (holdout.py)  s + 1000 + k                kind k, payloads from default_rng(s)
=====================  ==========================  ===========================================

Payloads [kg] per path come from `fdc_jax.studies.designs.path_payloads` with the set's seed.
"""

from __future__ import annotations

import numpy as np

from fdc_jax.sim.trajectories import KINDS

TRAIN_SEED, TRAIN_NONSINGULAR_SEED = 11, 13
EXTRA_SEED, EXTRA_NONSINGULAR_SEED = 17, 19
HOLDOUT_SEED, HOLDOUT_NONSINGULAR_SEED = 101, 201
HOLDOUT_SCRIPT_SEED = 1000
HOLDOUT_KINDS = KINDS  # held-out crossings, kind k drawn from seed + HOLDOUT_SEED + k


def _concat(*batches):
    import jax
    return jax.tree_util.tree_map(lambda *x: np.concatenate([np.asarray(a) for a in x]), *batches)


def study_paths(cfg: dict, kinds=HOLDOUT_KINDS, nonsingular_holdout: bool = True, robot=None) -> dict:
    """The tuner comparison's paths (keys of `cfg`: seed, duration, n_train, holdout_per_kind,
    nonsingular_train, holdout_nonsingular, gradient_paths, payload_kg), each set with its payloads
    where the config has `payload_kg`.

    "train_b": the training trajectories, stacked (n_train random crossings, then
    `nonsingular_train` figure-eights); "train": those with the gradient tuner's payload draw
    (seed); "holdout": kind -> `holdout_per_kind` crossings of that kind (only `kinds`, each from
    its own seed, so a subset draws the same paths); "holdout_nonsingular": the
    `holdout_nonsingular` figure-eights, or None; "gradient_b": the gradient tuner's paths, train_b
    followed, with `gradient_paths` N, by N - len(train_b) more in the training mix.
    robot: the arm (default: the Indy7, whose singular families `random_singular` draws)."""
    import jax
    import jax.numpy as jnp
    from fdc_jax.sim.trajectories import random_nonsingular, random_singular
    from fdc_jax.studies.designs import path_payloads
    dur, seed = cfg["duration"], cfg["seed"]
    kg_range = tuple(cfg["payload_kg"]) if "payload_kg" in cfg else None

    def loaded(batch, kg_seed):  # the paths with a payload each (the gradient tuner's draw), or bare
        b = jax.tree_util.tree_map(jnp.asarray, batch)
        kg = path_payloads(kg_range, int(b.t.shape[0]), kg_seed)
        return b if kg is None else (b, jnp.asarray(kg))

    train_b = random_singular(seed + TRAIN_SEED, cfg["n_train"], duration=dur, robot=robot)
    if cfg.get("nonsingular_train"):  # figure-eights away from singularities, so accuracy there counts too
        train_b = _concat(train_b, random_nonsingular(seed + TRAIN_NONSINGULAR_SEED, cfg["nonsingular_train"],
                                                      duration=dur, robot=robot))
    hold = {kind: loaded(random_singular(seed + HOLDOUT_SEED + k, cfg["holdout_per_kind"], duration=dur,
                                         kinds=(kind,), robot=robot), seed + HOLDOUT_SEED + k)
            for k, kind in enumerate(HOLDOUT_KINDS) if kind in kinds}
    hold_ns = None
    if nonsingular_holdout and cfg.get("holdout_nonsingular"):  # held-out figure-eights, as training mixes them in
        hold_ns = loaded(random_nonsingular(seed + HOLDOUT_NONSINGULAR_SEED, cfg["holdout_nonsingular"],
                                            duration=dur, robot=robot), seed + HOLDOUT_NONSINGULAR_SEED)
    grad_b = train_b
    extra = int(cfg.get("gradient_paths") or 0) - int(train_b.t.shape[0])
    if extra > 0:  # more paths of the same families and mix, for the gradient tuner's steps only
        n_ns = int(cfg.get("nonsingular_train", 0))
        more_ns = round(extra * n_ns / (cfg["n_train"] + n_ns))
        more = [random_singular(seed + EXTRA_SEED, extra - more_ns, duration=dur, robot=robot)] \
            if extra > more_ns else []
        more += [random_nonsingular(seed + EXTRA_NONSINGULAR_SEED, more_ns, duration=dur, robot=robot)] \
            if more_ns else []
        grad_b = _concat(train_b, *more)
    return {"train_b": train_b, "train": loaded(train_b, seed), "holdout": hold, "holdout_nonsingular": hold_ns,
            "gradient_b": grad_b}


def holdout_paths(seed: int, per_kind: int, duration: float, payload_kg, robot=None):
    """studies/holdout.py's held-out set: (stacked trajectories, kinds (n,), payloads (n,) [kg]),
    `per_kind` crossings of each of `KINDS` from seed + 1000 + k, payloads uniform in payload_kg
    from one default_rng(seed) stream, kind by kind."""
    import jax.numpy as jnp
    import jax
    from fdc_jax.sim.trajectories import random_singular
    rng = np.random.default_rng(seed)
    lo_kg, hi_kg = payload_kg
    paths, kinds, payloads = [], [], []
    for k, kind in enumerate(KINDS):
        paths.append(random_singular(seed + HOLDOUT_SCRIPT_SEED + k, per_kind, duration=duration, kinds=(kind,),
                                     robot=robot))
        kinds += [kind] * per_kind
        payloads.append(rng.uniform(lo_kg, hi_kg, per_kind))
    held = jax.tree_util.tree_map(lambda *x: jnp.concatenate([jnp.asarray(v) for v in x]), *paths)
    return held, kinds, np.concatenate(payloads)
