"""`sweep.unroll`: read once, validated in one line, and left out of the config hash at its default
(sweeps started without it resume), in it otherwise."""

from __future__ import annotations

import pytest

from fdc_jax.studies.config_reader import as_config
from test_sweep import SWEEP


def _with_unroll(value):
    return {**SWEEP, "sweep": {**SWEEP["sweep"], "unroll": value}}


def test_unroll_reads_and_keeps_the_hash_at_its_default():
    plain, one, four = as_config(SWEEP, "sweep"), as_config(_with_unroll(1), "sweep"), as_config(_with_unroll(4), "sweep")
    assert (plain.unroll, one.unroll, four.unroll) == (1, 1, 4)
    assert plain.hash() == one.hash() != four.hash()


@pytest.mark.parametrize("bad", [0, -2, 1.5, "4", True])
def test_bad_unroll_is_one_line(bad):
    with pytest.raises(ValueError, match=r"sweep\.unroll") as e:
        as_config(_with_unroll(bad), "sweep")
    assert "\n" not in str(e.value)
