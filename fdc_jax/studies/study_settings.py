"""The settings of a one-command gain study (`fdc_jax.studies.study.run_study`, `fdc-jax study`).

One frozen dataclass; each field declares its type, default, unit and bounds once (its
`metadata`), and `validate` checks them all before anything is traced, with a one-line
ValueError naming the field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal, get_args, get_type_hints


def _f(default, lo=None, hi=None, lo_open=False, doc=""):
    return dataclasses.field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": lo_open, "doc": doc})


@dataclasses.dataclass(frozen=True)
class StudySettings:
    """What a study runs; the default budget is sized for a 7-joint arm on a 2-core CPU."""

    seed: int = _f(0, 0, doc="every draw: the paths, the payloads, the Sobol scramble, the data order")
    duration: float = _f(2.0, 0.05, 60.0, doc="[s] length of every path")
    n_train: int = _f(6, 1, 4096, doc="training crossings (one figure-eight is added)")
    n_holdout: int = _f(16, 1, 4096, doc="held-out crossings (one figure-eight is added)")
    n_sweep: int = _f(31, 1, 1 << 20, doc="Sobol gain sets of the sweep (the derived gains are one more)")
    sweep_batch: int = _f(8, 1, 4096, doc="gain sets per judged batch: a kill loses at most one")
    span: float = _f(10.0, 1.0, 1e4, lo_open=True, doc="[x] sweep box per gain: derived / span .. derived x span")
    k_span: float = _f(1.0, 1.0, 100.0, doc="[x] K (and D) scale box 1/k_span .. k_span; 1: K is not swept")
    refine_epochs: int = _f(1, 0, 1000, doc="epochs of gradient refinement from the sweep's pick; 0: none")
    grad_batch: int = _f(4, 1, 4096, doc="paths per gradient step")
    learning_rate: float = _f(0.05, 0.0, 10.0, lo_open=True, doc="adam's step on the log-parameters")
    mu: float = _f(100.0, 0.0, 1e9, doc="weight of the per-path excess in J")
    limit_scale: float = _f(1.0, 0.0, 10.0, lo_open=True, doc="fraction of the given limits the study keeps")
    payload_lo_kg: float = _f(0.0, 0.0, 1000.0, doc="[kg] least held-out payload")
    payload_hi_kg: float = _f(3.0, 0.0, 1000.0, doc="[kg] largest held-out payload")
    margin: float = _f(0.95, 0.0, 1.0, lo_open=True, doc="the governor keeps margin x the limits")
    train_plant: Literal["nominal", "real"] = _f("nominal", doc="plant of the sweep and refinement")
    chunk: int = _f(100, 1, 1 << 20, doc="[steps] checkpointed segment of the gradient rollouts")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


QUICK = dict(duration=0.1, n_train=2, n_holdout=2, n_sweep=3, sweep_batch=4, refine_epochs=1, grad_batch=2,
             chunk=50)  # `--quick`: seconds of rollouts, for tests


def field_docs() -> dict[str, str]:
    """name -> its one-line description with unit and default (for --help)."""
    return {f.name: f"{f.metadata['doc']} (default {f.default}; --quick {QUICK.get(f.name, f.default)})"
            for f in dataclasses.fields(StudySettings)}


def validate(settings: StudySettings) -> StudySettings:
    """`settings`, checked field by field against its declared type and bounds.

    Raises:
      ValueError: one line naming the first bad field, its value and what is allowed.
    """
    hints = get_type_hints(StudySettings)
    for f in dataclasses.fields(StudySettings):
        v, typ, md = getattr(settings, f.name), hints[f.name], f.metadata
        if getattr(typ, "__origin__", None) is Literal:
            if v not in get_args(typ):
                raise ValueError(f"study setting {f.name} must be one of {', '.join(get_args(typ))}, got {v!r}")
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float) if typ is float else int):
            raise ValueError(f"study setting {f.name} must be {'a number' if typ is float else 'a whole number'}, "
                             f"got {v!r}")
        if not math.isfinite(v):
            raise ValueError(f"study setting {f.name} must be finite, got {v!r}")
        lo, hi, lo_open = md["lo"], md["hi"], md["lo_open"]
        if (lo is not None and (v <= lo if lo_open else v < lo)) or (hi is not None and v > hi):
            left = "(" if lo_open else "["
            raise ValueError(f"study setting {f.name} must be in {left}{lo}, {hi}], got {v!r}")
    if settings.payload_lo_kg > settings.payload_hi_kg:
        raise ValueError(f"study setting payload_lo_kg ({settings.payload_lo_kg}) must be <= payload_hi_kg "
                         f"({settings.payload_hi_kg})")
    return settings


def make_settings(quick: bool = False, **overrides) -> StudySettings:
    """Validated settings: the defaults (or `QUICK`), then `overrides` (unknown names are errors)."""
    names = {f.name for f in dataclasses.fields(StudySettings)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown study setting {unknown[0]!r}; known: {', '.join(sorted(names))}")
    return validate(StudySettings(**{**(QUICK if quick else {}), **overrides}))
