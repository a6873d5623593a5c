"""Radiometric EXR files: layers with units, provenance in the header, atomic writes.

Convention (every steradian output follows it)
----------------------------------------------
- Channels are named ``<layer>.<channel>``: ``radiance.R``, ``radiance.G``,
  ``radiance.B`` in RGB variants, ``radiance.Y`` in mono variants. The standard
  error of a layer estimated from independent passes is the layer
  ``<layer>_stderr`` (``radiance_stderr.R`` ...), in the layer's units.
- Header attributes, all prefixed ``steradian:`` and stored as JSON text so
  that every value (ints, float64, lists) round-trips exactly:
  ``steradian:quantity`` (the primary layer), ``steradian:units`` (its unit),
  ``steradian:layers`` (``{layer: unit}`` for every layer in the file), plus
  provenance: spp, passes, seed, variant, integrator, scene, scene_sha256,
  versions, render_seconds, and flags such as ``steradian:interrupted`` or
  ``steradian:nonphysical``.
- Pixel values are float32 and round-trip bit-exactly (lossless ZIP).
- Files are written to a temporary file beside the target and renamed over
  it: a failure never leaves a truncated file nor destroys an earlier one.

Public API: :data:`UNITS`, :func:`write`, :func:`read`, :class:`Layer`,
:class:`ExrFile`. Writes go through :func:`steradian.outputs.atomic_path`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SteradianError
from . import outputs  # the one home of atomic writes (temporary names, modes, output sets)
from .spectral import UNITS, channel_names  # UNITS: re-exported, the EXR convention writes them

__all__ = ["PREFIX", "UNITS", "ExrFile", "Layer", "channel_names", "read", "write"]

PREFIX = "steradian:"


@dataclass
class Layer:
    """One quantity: ``data`` is (height, width, channels) float32."""

    name: str
    data: np.ndarray
    channels: list[str]
    units: str

    @property
    def quantity(self) -> str:
        return self.name.removesuffix("_stderr")


@dataclass
class ExrFile:
    layers: dict[str, Layer]
    header: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> Layer:
        return self.layers[name]


def write(path: str | os.PathLike, layers: dict[str, np.ndarray], units: dict[str, str] | None = None,
          header: dict | None = None, channels: dict[str, list[str]] | None = None) -> Path:
    """Write ``layers`` ({name: (H, W[, C]) array}) to the EXR ``path`` atomically.

    ``units`` maps a layer name to its unit; by default the unit comes from
    :data:`UNITS` by the layer's quantity (``radiance_stderr`` -> radiance's).
    ``header`` values are stored as JSON under ``steradian:<key>``.
    """
    import OpenEXR

    if not layers:
        raise ValueError("no layers to write")
    units = dict(units or {})
    pixels: dict[str, np.ndarray] = {}
    layer_units: dict[str, str] = {}
    shape = None
    for name, data in layers.items():
        arr = np.asarray(data, dtype=np.float32)
        if arr.ndim == 2:
            arr = arr[..., None]
        if arr.ndim != 3:
            raise ValueError(f"layer {name!r} must be (H, W) or (H, W, C), got shape {arr.shape}")
        if shape is None:
            shape = arr.shape[:2]
        elif arr.shape[:2] != shape:
            raise ValueError(f"layer {name!r} is {arr.shape[:2]}, other layers are {shape}")
        names = (channels or {}).get(name) or channel_names(arr.shape[2])
        for i, c in enumerate(names):
            pixels[f"{name}.{c}"] = np.ascontiguousarray(arr[..., i])
        quantity = name.removesuffix("_stderr")
        layer_units[name] = units.get(name) or units.get(quantity) or UNITS.get(quantity, "")
    primary = next(iter(layers))
    meta = {"quantity": primary.removesuffix("_stderr"), "units": layer_units[primary], "layers": layer_units}
    meta.update(header or {})
    hdr = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for key, value in meta.items():
        hdr[PREFIX + key] = json.dumps(value, default=_json_default)
    with outputs.atomic_path(path) as tmp:
        OpenEXR.File(hdr, pixels).write(tmp)
    return Path(path)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot store {type(value).__name__} in an EXR header")


def read(path: str | os.PathLike) -> ExrFile:
    """Read a steradian EXR: layers (with channel order and units) and the header.

    Channels named ``<layer>.<channel>`` are grouped per layer; the header's
    ``steradian:*`` attributes are decoded from JSON and returned without the
    prefix (other attributes are returned as OpenEXR gives them).
    """
    import OpenEXR

    from .inputfiles import require_regular_file

    path = require_regular_file(path, "EXR file")
    try:
        f = OpenEXR.File(str(path), separate_channels=True)
        # A file cut inside its pixel data opens, then has no parts: reading them raises ValueError.
        raw_header, raw_channels = f.header(), f.channels()
    except Exception as e:  # OpenEXR raises plain Exception subclasses
        raise SteradianError(f"{path}: not a readable EXR file, or a truncated one ({' '.join(str(e).split())})") from None
    header: dict = {}
    for key, value in raw_header.items():
        if key.startswith(PREFIX):
            header[key[len(PREFIX):]] = _header_value(path, key, value)
        else:
            header[key] = value
    layer_units = header.get("layers", {})
    if not (isinstance(layer_units, dict) and all(isinstance(u, str) for u in layer_units.values())):
        raise SteradianError(f"{path}: header {PREFIX}layers must be a JSON object of layer units, "
                             f"got {str(raw_header[PREFIX + 'layers'])[:60]!r}")
    grouped: dict[str, dict[str, np.ndarray]] = {}
    for cname, ch in raw_channels.items():
        layer, _, c = cname.rpartition(".")
        grouped.setdefault(layer or cname, {})[c or cname] = ch.pixels
    layers = {}
    for name, chans in grouped.items():
        order = _channel_order(list(chans))
        data = np.stack([chans[c] for c in order], axis=-1).astype(np.float32, copy=False)
        quantity = name.removesuffix("_stderr")
        layers[name] = Layer(name, data, order, layer_units.get(name, UNITS.get(quantity, "")))
    # Layers in the order the header lists them (EXR stores channels sorted).
    ordered = {n: layers[n] for n in layer_units if n in layers}
    ordered.update({n: l for n, l in layers.items() if n not in ordered})
    return ExrFile(ordered, header)


def _finite_float(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):  # a literal such as 1e999: json would turn it into inf silently
        raise ValueError(f"number {text[:30]} overflows a float64")
    return value


def _header_value(path: Path, key: str, value):
    """A ``steradian:`` attribute decoded from the JSON text steradian writes; one-line error otherwise."""
    if not isinstance(value, str):  # an attribute of another EXR type: keep what OpenEXR gives
        return value
    try:
        return json.loads(value, parse_float=_finite_float)
    except (ValueError, RecursionError) as e:
        reason = " ".join(str(e).split())[:120] or type(e).__name__
        raise SteradianError(f"{path}: header attribute {key} is not valid JSON ({reason})") from None


def _channel_order(names: list[str]) -> list[str]:
    for canon in (["R", "G", "B", "A"], ["R", "G", "B"], ["Y"]):
        if sorted(names) == sorted(canon):
            return canon
    return sorted(names)
