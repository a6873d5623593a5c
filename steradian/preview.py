"""PNG previews of radiometric images (display only: the EXR is the result).

The preview applies an exposure (a factor 2^exposure), clips to [0, 1] and
encodes with the sRGB transfer function (IEC 61966-2-1); it is for looking
at, never for measuring.

``exposure="auto"`` maps the log-average luminance of the lit pixels to the
key value 0.18 (middle grey), the photographic exposure of Reinhard, Stark,
Shirley & Ferwerda, "Photographic tone reproduction for digital images",
SIGGRAPH 2002, eq. 1-2: exposure = log2(0.18 / exp(mean(log L))). Pixels with
L = 0 (black sky, the dark outside a spot light's cone) are left out of the
mean, where the paper adds a small delta: otherwise a mostly black image
would be pushed until its lit part is white. Luminance: Rec.709 weights
(ITU-R BT.709) for three channels, the channel itself for one.

The PNG is written by Mitsuba's own image writer (``mi.Bitmap``, libpng: 8-bit sRGB with an sRGB
chunk), which the render has loaded already; importing a plotting library for it cost about 0.5 s
per ``steradian render`` (docs/performance.md, render overhead).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .outputs import atomic_path

__all__ = ["AUTO_KEY", "Exposure", "PNG_MARK", "auto_exposure", "png_text", "resolve_exposure", "srgb_encode",
           "to_srgb8", "write_png", "written_by_steradian"]

#: The tEXt chunk (keyword, text) every preview carries, so that steradian replaces only its own PNGs.
PNG_MARK = ("Software", "steradian")
#: Bytes of an existing PNG read to find the mark (libpng writes text chunks before the pixels).
_MARK_SEARCH_BYTES = 1 << 16

#: The key value ``exposure="auto"`` maps the log-average luminance to (Reinhard et al. 2002: 0.18).
AUTO_KEY = 0.18

#: An exposure in stops, or "auto".
Exposure = float | str


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function on values in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def auto_exposure(image: np.ndarray, key: float = AUTO_KEY) -> float:
    """Stops that bring the log-average luminance of the lit pixels to ``key`` (module docstring); 0 if none."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 3 and img.shape[2] >= 3:
        lum = img[..., 0] * 0.2126 + img[..., 1] * 0.7152 + img[..., 2] * 0.0722
    else:
        lum = img[..., 0] if img.ndim == 3 else img
    lit = lum[np.isfinite(lum) & (lum > 0)]
    if not lit.size:
        return 0.0
    return float(np.log2(key) - np.mean(np.log2(lit)))


def resolve_exposure(image: np.ndarray, exposure: Exposure) -> float:
    """``exposure`` in stops: a number as given, "auto" computed from ``image``."""
    return auto_exposure(image) if exposure == "auto" else float(exposure)


def to_srgb8(image: np.ndarray, exposure: Exposure = 0.0) -> np.ndarray:
    """(H, W, C) linear -> (H, W, 3) uint8 sRGB; one channel is shown as grey. ``exposure``: stops or "auto"."""
    exposure = resolve_exposure(image, exposure)
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 2:
        img = img[..., None]
    img = img[..., :3] if img.shape[2] >= 3 else np.repeat(img[..., :1], 3, axis=2)
    img = np.nan_to_num(img, nan=0.0, posinf=1.0, neginf=0.0) * (2.0 ** exposure)
    return np.round(srgb_encode(img) * 255).astype(np.uint8)


def write_png(path: str | Path, image: np.ndarray, exposure: Exposure = 0.0, text: dict | None = None) -> Path:
    """Write a preview PNG atomically (8-bit sRGB, three channels). Needs an active Mitsuba variant
    (the one rendered): its ``Bitmap`` writes the file. ``text``: more tEXt chunks (keyword: a
    string, or a value written as JSON; ``cluster``: where a ``--scheduler`` render ran)."""
    import json

    import mitsuba as mi

    stream = mi.MemoryStream()
    bitmap = mi.Bitmap(np.ascontiguousarray(to_srgb8(image, exposure)), mi.Bitmap.PixelFormat.RGB)
    bitmap.metadata()[PNG_MARK[0]] = PNG_MARK[1]  # a tEXt chunk: written_by_steradian recognises it
    for key, value in (text or {}).items():
        bitmap.metadata()[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    bitmap.write(stream, mi.Bitmap.FileFormat.PNG)
    png = stream.raw_buffer()[:stream.size()]  # the buffer's capacity may exceed what was written
    with atomic_path(path) as tmp:
        # Written by Python, which reports a failed write (a full disk, a file-size limit); Mitsuba's
        # file stream leaves a short file without an error.
        Path(tmp).write_bytes(png)
    return Path(path)


def png_text(path: str | Path) -> dict[str, str]:
    """The tEXt chunks before the pixels of the PNG at ``path``, ``{keyword: text}`` (Latin-1; the
    quotes Mitsuba puts around a string property removed); empty for no PNG. Reads at most the first
    64 KiB and walks the chunks (PNG spec, sec. 5.3: length, type, data, CRC) up to the pixels."""
    import struct

    try:
        with open(path, "rb") as f:
            head = f.read(_MARK_SEARCH_BYTES)
    except OSError:
        return {}
    if not head.startswith(b"\x89PNG\r\n\x1a\n"):
        return {}
    pos, out = 8, {}
    while pos + 8 <= len(head):
        length, kind = struct.unpack(">I4s", head[pos:pos + 8])
        if kind == b"IDAT":
            break
        if kind == b"tEXt":
            key, _, text = head[pos + 8:pos + 8 + length].partition(b"\0")
            # Mitsuba writes a string property quoted: Software\0"steradian"
            text = text[1:-1] if len(text) >= 2 and text[:1] == text[-1:] == b'"' else text
            out[key.decode("latin-1")] = text.decode("latin-1")
        pos += 12 + length
    return out


def written_by_steradian(path: str | Path) -> bool:
    """Whether the PNG at ``path`` carries steradian's tEXt mark (:data:`PNG_MARK`)."""
    return png_text(path).get(PNG_MARK[0]) == PNG_MARK[1]
