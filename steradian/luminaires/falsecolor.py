"""False colour of an image layer: which figure each pixel shows, and in which unit.

Public API
----------
- :func:`scalar_image` ``(data, channels, channel=None) -> (image, description)``: one figure
  per pixel of a (H, W, C) layer: the named channel, the only one, or for R, G, B the
  Rec. 709 weighted sum 0.2126 R + 0.7152 G + 0.0722 B (ITU-R BT.709-6 luminance
  coefficients, :func:`steradian.photometry.luminance_weights`), in the layer's unit.
- :func:`read_layer` ``(path, layer=None, channel=None) -> FalseColorLayer``: that figure from a
  steradian EXR (:func:`steradian.exr.read`; the unit from its header). EXR files are untrusted:
  a bad file, a missing layer or channel, or an image beyond :data:`MAX_PIXELS` is a one-line
  :class:`~steradian.errors.SteradianError` naming the file and the layer, listing the layers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SteradianError

__all__ = ["MAX_PIXELS", "FalseColorLayer", "read_layer", "scalar_image"]

#: Largest image drawn (bounded work and memory: 4 bytes x 3 channels x this is 805 MB).
MAX_PIXELS = 1 << 26


@dataclass
class FalseColorLayer:
    image: np.ndarray  # (H, W) float64
    units: str
    label: str  # the layer and what its pixels show
    nonfinite: int  # pixels that are NaN or inf (drawn black)


def scalar_image(data, channels, channel: str | None = None, where: str = "layer") -> tuple[np.ndarray, str]:
    """(H, W) figures of a (H, W, C) layer and what they are (see the module docstring)."""
    from .. import photometry

    arr = np.asarray(data, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[..., None]
    channels = list(channels)
    if channel is not None:
        if channel not in channels:
            raise SteradianError(f"{where}: no channel {channel!r}; channels available: {', '.join(channels)}")
        return arr[..., channels.index(channel)], f"channel {channel}"
    if len(channels) == 1:
        return arr[..., 0], f"channel {channels[0]}"
    if all(c in channels for c in "RGB"):
        w = photometry.luminance_weights()
        rgb = np.stack([arr[..., channels.index(c)] for c in "RGB"], axis=-1)
        return rgb @ w, "Rec. 709 weighted sum 0.2126 R + 0.7152 G + 0.0722 B"
    raise SteradianError(f"{where}: channels {', '.join(channels)}: name one with --channel")


def _layer_list(layers) -> str:
    return ", ".join(layers) or "none"


def read_layer(path, layer: str | None = None, channel: str | None = None) -> FalseColorLayer:
    """The figure of ``layer`` (default: the file's primary quantity) of the EXR ``path``."""
    import OpenEXR

    from .. import exr
    from ..inputfiles import require_regular_file

    path = Path(path)
    shown = layer or "(the primary layer)"
    require_regular_file(path, "EXR file")
    try:
        window = OpenEXR.File(str(path), header_only=True).header()["dataWindow"]
        h, w = int(window[1][1] - window[0][1] + 1), int(window[1][0] - window[0][0] + 1)
    except Exception as e:  # OpenEXR raises plain Exception subclasses on a bad file
        raise SteradianError(f"{path}: layer {shown}: not a readable EXR file ({' '.join(str(e).split())[:120]}); "
                             "layers available: none") from None
    if h * w > MAX_PIXELS or h <= 0 or w <= 0:
        raise SteradianError(f"{path}: layer {shown}: the image is {w} x {h} pixels; at most {MAX_PIXELS} are drawn")
    try:
        f = exr.read(path)
    except SteradianError as e:
        reason = str(e).removeprefix(f"{path}: ")
        raise SteradianError(f"{path}: layer {shown}: {reason}; layers available: none") from None
    if layer is None:
        layer = f.header.get("quantity") if f.header.get("quantity") in f.layers else next(iter(f.layers))
    if layer not in f.layers:
        raise SteradianError(f"{path}: no layer {layer!r}; layers available: {_layer_list(f.layers)}")
    lay = f.layers[layer]
    image, what = scalar_image(lay.data, lay.channels, channel, where=f"{path}: layer {layer}")
    bad = int((~np.isfinite(image)).sum())
    return FalseColorLayer(image, lay.units or "unit not stated", f"{layer}: {what}", bad)
