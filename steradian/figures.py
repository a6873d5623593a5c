"""matplotlib for every chart and picture of steradian: one headless pyplot, PNG bytes, a scale bar.

The one home of the code the chart modules share (``steradian.compare.charts``, the studies'
reports, ``steradian.luminaires.charts``): matplotlib is imported when a chart is drawn, not when
a module that draws is imported, and always with the Agg backend (no display needed: CI, ssh).

Public API
----------
- :func:`pyplot`: ``matplotlib.pyplot`` with the Agg backend.
- :func:`png_bytes` ``(image) -> bytes``: PNG bytes from bytes, a path, a uint8/float (H, W[, C])
  array or a matplotlib figure (110 dpi, tight bounding box).
- :func:`figure_png` ``(fig) -> bytes``: a figure's PNG bytes; the figure is closed.
- :func:`close` ``(fig)``: free a figure.
- :func:`scale_bar` ``(fig, ax, mappable)``: a colour scale bar as tall as the image, in its own axes.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

__all__ = ["close", "figure_png", "png_bytes", "pyplot", "scale_bar"]


def pyplot():
    """``matplotlib.pyplot``, the Agg backend selected first (headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def close(fig) -> None:
    pyplot().close(fig)


def png_bytes(image) -> bytes:
    """PNG bytes from bytes, a path, a uint8/float (H, W[, C]) array or a matplotlib figure."""
    if isinstance(image, (bytes, bytearray)):
        return bytes(image)
    if isinstance(image, (str, Path)):
        return Path(image).read_bytes()
    buf = io.BytesIO()
    if hasattr(image, "savefig"):
        image.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    else:
        import matplotlib.image

        arr = np.asarray(image)
        if arr.dtype != np.uint8:
            arr = np.clip(arr, 0, 1)
        matplotlib.image.imsave(buf, arr, format="png")
    return buf.getvalue()


def figure_png(fig) -> bytes:
    """PNG bytes of a matplotlib figure; the figure is closed."""
    try:
        return png_bytes(fig)
    finally:
        close(fig)


def scale_bar(fig, ax, mappable):
    """A colour scale bar as tall as the image (its own axes beside it)."""
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    cax = make_axes_locatable(ax).append_axes("right", size="4%", pad=0.12)
    return fig.colorbar(mappable, cax=cax)
