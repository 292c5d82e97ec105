"""Rows of the tuner comparison's results: the reference rows, the bar one pick must clear, gain keys."""

from __future__ import annotations

from fdc_jax.studies.judge import PARAMS

PAPER_ROWS = ("paper (JD+CFS)", "paper (study controller)")  # the rows of the paper's gains in results.csv


def beats(a, b) -> bool:
    """The bar of docs/studies.md: lower held-out crossing error at an equal or higher fraction of them inside."""
    return bool(a.err_mm_all < b.err_mm_all and a.inside_all >= b.inside_all)


def gain_key(df):
    """Each row's gains, to 9 significant digits: one key per gain set."""
    return df[list(PARAMS)].apply(lambda r: tuple(float(f"{v:.9g}") for v in r), axis=1)
