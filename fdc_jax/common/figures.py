"""Saving matplotlib figures without pyplot, so the caller's backend (or a notebook's) is left alone."""

from __future__ import annotations

import os

from matplotlib.backends.backend_agg import FigureCanvasAgg


def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> str:
    """Lay out a figure (tight, unless it has a layout engine of its own) and write it without pyplot.

    Args:
      fig: a `matplotlib.figure.Figure`.
      path: the file; its suffix gives the format (.png, .pdf, .svg).
      dpi: resolution of raster formats.

    Returns:
      `path` as a string.
    """
    FigureCanvasAgg(fig)
    if fig.get_layout_engine() is None:  # a figure made with a layout engine (constrained) keeps it
        fig.tight_layout()
    fig.savefig(os.fspath(path), dpi=dpi)
    return os.fspath(path)
