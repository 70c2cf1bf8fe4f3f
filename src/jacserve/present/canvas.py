"""Matplotlib figures on the Agg canvas, made without pyplot: files only, no window, nothing registered.

The report's and the CLI's PNGs need a :class:`matplotlib.figure.Figure` and the Agg renderer,
nothing of pyplot's state machine: :func:`figure` and :func:`subplots` make them as pyplot's
``figure``/``subplots`` would (the same rcParams, so the same pixels) without importing pyplot (its
style library is read from disk on import) or keeping the figure in pyplot's list of open figures.
:func:`close` releases a figure either way (one pyplot made, in ``jacserve bench``, is closed there).
"""

from __future__ import annotations

import sys

__all__ = ["close", "colormap", "figure", "subplots"]


def figure(**kwargs):
    """A :class:`~matplotlib.figure.Figure` (``figsize`` [in], ``layout``, …) with an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def subplots(nrows: int = 1, ncols: int = 1, *, squeeze: bool = True, **kwargs):
    """``(figure, axes)`` as ``pyplot.subplots(nrows, ncols, squeeze=…, **figure_kwargs)`` gives them."""
    fig = figure(**kwargs)
    return fig, fig.subplots(nrows, ncols, squeeze=squeeze)


def close(fig) -> None:
    """Release ``fig``: pyplot's close where pyplot is loaded (a figure it made), else nothing to do."""
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close(fig)


def colormap(name: str):
    """Matplotlib's registered colormap ``name`` (``"viridis"``), as ``pyplot.get_cmap`` returns it."""
    import matplotlib

    return matplotlib.colormaps[name]
