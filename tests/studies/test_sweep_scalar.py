"""`sweep.scalar`: off by default and then out of the config hash (sweeps started without it resume), and a
one-line error for a bad value or a backend it cannot trace (the rollout itself: tests/sim/test_rollout_scalar.py)."""

from __future__ import annotations

import pytest

from fdc_jax.studies.config_reader import as_config
from test_sweep import SWEEP


def _with(scalar, backend="chain", **sweep):
    return {**SWEEP, "study": {**SWEEP["study"], "backend": backend},
            "sweep": {**SWEEP["sweep"], "scalar": scalar, **sweep}}


def test_scalar_reads_and_keeps_the_hash_at_its_default():
    plain = as_config({**SWEEP, "study": {**SWEEP["study"], "backend": "chain"}}, "sweep")
    off, on = as_config(_with(False), "sweep"), as_config(_with(True), "sweep")
    assert (plain.scalar, off.scalar, on.scalar) == (False, False, True)
    assert plain.hash() == off.hash() != on.hash()


@pytest.mark.parametrize("bad, backend, words", [(1, "chain", "true or false"), ("yes", "chain", "true or false"),
                                                 (True, "auto", "needs study.backend = 'chain'"),
                                                 (True, "mjx", "needs study.backend = 'chain'")])
def test_bad_scalar_is_one_line(bad, backend, words):
    with pytest.raises(ValueError, match=r"sweep\.scalar") as e:
        as_config(_with(bad, backend), "sweep")
    assert words in str(e.value) and "\n" not in str(e.value)
