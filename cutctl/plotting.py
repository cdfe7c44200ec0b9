"""The one plotting system of cutctl: matplotlib on its Agg canvas, PNG, PDF or SVG.

Every figure cutctl draws (the execution figures of :mod:`cutctl.report.plots`, the
force model's, the optimiser's and model T's) goes through here:

* :func:`pyplot` imports matplotlib with the Agg backend forced (no GUI, no display)
  and the speed settings below, once per process;
* :func:`new_figure` makes a bare ``matplotlib.figure.Figure`` on an Agg canvas: no
  pyplot figure manager, nothing registered, nothing to close;
* :func:`save_figure` writes it atomically (temporary name, then rename) in the format
  of the path's suffix, one of :data:`FIGURE_FORMATS`. A PNG is rendered by Agg and
  encoded by :mod:`cutctl.png` (no row filter, zlib level 1: ~4x less CPU than
  Pillow's encoder for files of the same size); PDF and SVG are matplotlib's vector
  backends, text as text (SVG: ``svg.fonttype = "none"``; PDF: TrueType, type 42), so
  a paper's figure can be edited and scales without loss.

Speed settings (rcParams, set once by :func:`pyplot`): ``path.simplify`` with a
threshold of 1/9 px (vertices that change a line by less are merged before drawing,
the same pixels to the eye); no minor ticks; ``agg.path.chunksize`` 10000 (long
lines drawn in pieces); titles at a fixed height (``axes.titley`` 1.0: matplotlib
otherwise measures every tick label above each axes to place the title, ~15 % of a
figure's time; no figure here has ticks above an axes). Layouts are fixed fractions
(``subplots_adjust``), never ``tight_layout``, in the figures drawn after every run.

``--figures png|pdf|svg`` (:func:`add_figures_argument`) selects the format on every
command that draws; :func:`figure_name` gives a figure's file name in it.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import InputError
from cutctl.files import atomic_path

FIGURE_FORMATS = ("png", "pdf", "svg")
DEFAULT_FORMAT = "png"
PNG_COMPRESS_LEVEL = 1  # zlib level: a few % larger files, several times faster than 6

_SETTINGS: dict[str, Any] = {
    "path.simplify": True,
    "path.simplify_threshold": 1.0 / 9.0,
    "agg.path.chunksize": 10000,
    "axes.titley": 1.0,  # fixed: no search for the ticks' extent above the axes
    "xtick.minor.visible": False,
    "ytick.minor.visible": False,
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
}
_configured = False


def check_format(fmt: str) -> str:
    """``fmt`` if it is one of :data:`FIGURE_FORMATS`.

    Raises:
        InputError: Any other format.
    """
    if fmt not in FIGURE_FORMATS:
        raise InputError(f"--figures must be one of {', '.join(FIGURE_FORMATS)}, got {fmt!r}")
    return fmt


def figure_name(name: str, fmt: str = DEFAULT_FORMAT) -> str:
    """``name`` (a stem, or a file name of any suffix) as a file name in format ``fmt``."""
    return f"{Path(name).stem}.{check_format(fmt)}"


def add_figures_argument(parser: argparse.ArgumentParser) -> None:
    """``--figures png|pdf|svg`` (default png) on a command that draws."""
    parser.add_argument("--figures", choices=FIGURE_FORMATS, default=DEFAULT_FORMAT,
                        help="file format of the figures (default png; pdf and svg are "
                             "vector graphics for papers)")


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend, with the speed settings applied."""
    configure()
    import matplotlib.pyplot as plt

    return plt


def configure() -> None:
    """Select Agg and apply the speed settings (idempotent; imports matplotlib)."""
    global _configured
    import matplotlib

    if not _configured:
        matplotlib.use("Agg")
        params: Any = matplotlib.rcParams  # typed with literal keys only
        params.update(_SETTINGS)
        _configured = True


def new_figure(size: tuple[float, float], dpi: float) -> Any:
    """A bare Figure of ``size`` [in] at ``dpi`` [px/in] on an Agg canvas."""
    configure()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(figure)
    return figure


def render_rgb(figure: Any) -> np.ndarray:
    """The figure drawn by Agg at its own dpi: (H, W, 3) uint8 RGB, a copy."""
    figure.canvas.draw()
    return np.array(figure.canvas.buffer_rgba())[:, :, :3]


def save_figure(figure: Any, path: str | os.PathLike[str], dpi: float | None = None) -> Path:
    """Write ``figure`` atomically in the format of ``path``'s suffix; returns the path.

    Args:
        figure: A matplotlib Figure (from :func:`new_figure` or pyplot).
        path: Target; its suffix is one of :data:`FIGURE_FORMATS`.
        dpi: Resolution of a PNG [px/in] (None: the figure's); vector formats ignore it
            (their size is the figure's in inches).

    Raises:
        InputError: An unknown suffix.
    """
    from cutctl.png import save_png

    target = Path(path)
    fmt = check_format(target.suffix.lstrip("."))
    if fmt == "png":
        if dpi is not None and dpi != figure.dpi:
            figure.set_dpi(dpi)
        save_png(target, render_rgb(figure), PNG_COMPRESS_LEVEL)
        return target
    with atomic_path(target) as tmp, open(tmp, "wb") as stream:
        figure.savefig(stream, format=fmt)
    return target
