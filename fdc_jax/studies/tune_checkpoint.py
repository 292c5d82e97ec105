"""Checkpoints of a tuning run: what `fdc-jax tune --resume` continues from.

One .npz per run, rewritten atomically (temp file, fsync, rename) after every
`tune.checkpoint_every` steps: the parameters, the optimiser state, the multipliers and the
normalisation as array leaves, and the host-side state (steps done, history, the epoch's
violations, each training path's latest excess) as JSON. The data order is fixed up front from
the seed (`tune_run`), so a resumed run replays the same batches and ends with the files of an
uninterrupted one, bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.common.files import atomic_write_bytes

CHECKPOINT = "checkpoint.npz"
FORMAT = "fdc_jax.tune-checkpoint/1"


@dataclasses.dataclass
class RunState:
    """The host-side state of a run between two steps."""

    step: int  # gradient steps done
    history: list  # one dict per step done (history.csv)
    prev_g: float | None  # last epoch's total violation (the rho growth test)
    epoch_g: list  # this epoch's aggregated violations so far
    member_g: np.ndarray  # (n_train, 2) each training path's latest peak excesses


def save_checkpoint(path: Path, chash: str, arrays_tree, run: RunState) -> None:
    """`arrays_tree` (theta, opt_state, multipliers, refs) and `run`, in one atomically written .npz."""
    leaves = jax.tree_util.tree_leaves(arrays_tree)
    meta = {"format": FORMAT, "config_hash": chash, "step": run.step, "history": run.history,
            "prev_g": run.prev_g, "epoch_g": run.epoch_g}
    arrays = {f"leaf_{i:04d}": np.asarray(jax.device_get(x)) for i, x in enumerate(leaves)}
    arrays["member_g"] = np.asarray(run.member_g)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    atomic_write_bytes(path, lambda f: np.savez(f, **arrays))


def checkpoint_step(path: Path) -> int:
    """Steps done in the checkpoint at `path` (0 if there is none or it is unreadable)."""
    try:
        with np.load(path) as z:
            return int(json.loads(z["meta"].tobytes().decode())["step"])
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile):  # a truncated, empty or foreign file
        return 0


def load_checkpoint(path: Path, chash: str, template):
    """(arrays_tree shaped like `template`, RunState) from a checkpoint of the same config and paths."""
    if not path.is_file():
        raise ValueError(f"cannot resume: {path} does not exist (start without --resume)")
    try:
        with np.load(path) as z:
            meta = json.loads(z["meta"].tobytes().decode())
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # truncated or foreign: a checkpoint is always written whole
        raise ValueError(f"cannot resume: {path} is not a readable tuning checkpoint ({exc})") from None
    if meta.get("format") != FORMAT or meta.get("config_hash") != chash:
        raise ValueError(f"cannot resume: {path} belongs to another config or training set "
                         f"(hash {meta.get('config_hash')}, this run's {chash})")
    leaves, treedef = jax.tree_util.tree_flatten(template)
    new = [jnp.asarray(arrays[f"leaf_{i:04d}"], dtype=jnp.asarray(x).dtype) for i, x in enumerate(leaves)]
    run = RunState(step=int(meta["step"]), history=meta["history"], prev_g=meta["prev_g"],
                   epoch_g=meta["epoch_g"], member_g=np.asarray(arrays["member_g"]))
    return jax.tree_util.tree_unflatten(treedef, new), run
