"""`save_figure` lays out and writes a figure without pyplot, and leaves a figure's own layout engine alone."""

import warnings

from matplotlib.figure import Figure
from PIL import Image

from fdc_jax.common.figures import save_figure


def _figure(**kw) -> Figure:
    fig = Figure(figsize=(3, 2), **kw)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("a label that tight_layout must make room for")
    return fig


def test_a_constrained_figure_keeps_its_layout_without_a_warning(tmp_path):
    fig = _figure(layout="constrained")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib warns when tight_layout replaces the engine
        save_figure(fig, tmp_path / "c.png", dpi=50)
    assert type(fig.get_layout_engine()).__name__ == "ConstrainedLayoutEngine"
    with Image.open(tmp_path / "c.png") as im:
        assert im.size == (150, 100)


def test_a_plain_figure_is_laid_out_tight(tmp_path):
    fig = _figure()
    before = fig.subplotpars.bottom
    save_figure(fig, tmp_path / "p.png", dpi=50)
    assert fig.subplotpars.bottom != before  # tight_layout moved the axes to fit the label
    assert (tmp_path / "p.png").stat().st_size > 0
