"""The scene gallery's cases: which scenes, what each shows, and the -D values that make it small.

Each entry shows the scene's name, what it shows (its first XML comment, the
scene's own description) and the command that renders it in full. A scene is
rendered at ``size`` pixels wide (a scene's ``$res``, or ``$width``/``$height``
keeping its aspect ratio) and ``spp`` samples per pixel, when the scene declares
those parameters (:func:`small_params`).

Public API: :func:`bundled_scenes`, :func:`scene_description`, :func:`small_params`,
:func:`scene_defaults`, :class:`GalleryEntry`, :data:`MAX_SIZE`, :data:`MAX_SPP`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["MAX_SIZE", "MAX_SPP", "GalleryEntry", "bundled_scenes", "scene_defaults", "scene_description",
           "small_params"]

#: Bounds of the gallery's image width (pixels) and samples per pixel: a gallery is a page of thumbnails.
MAX_SIZE = 512
MAX_SPP = 1024

#: A scene's description: the text of its first XML comment, at most this many characters.
_DESCRIPTION_CHARS = 400
_COMMENT = re.compile(r"<!--(.*?)-->", re.S)
_DEFAULT = re.compile(r"<default\s+name=\"([A-Za-z_][A-Za-z0-9_]*)\"\s+value=\"([^\"]*)\"")


@dataclass
class GalleryEntry:
    """One scene of the gallery: ``image`` is None when it was not rendered (``note`` says why)."""

    name: str  # the path below scenes/, e.g. lights/warnspot.xml
    description: str
    command: str
    image: np.ndarray | None = None  # (H, W, 3) uint8 sRGB preview
    note: str = ""
    seconds: float = 0.0


def bundled_scenes() -> list[Path]:
    """Every scene XML below scenes/ (the meshes folder holds no scenes), sorted by path."""
    from steradian.paths import scenes_dir

    root = scenes_dir()
    return sorted(p for p in root.rglob("*.xml") if "meshes" not in p.relative_to(root).parts)


def scene_description(text: str) -> str:
    """The first XML comment of a scene's text, whitespace collapsed, at most 400 characters."""
    m = _COMMENT.search(text)
    if not m:
        return ""
    words = " ".join(m.group(1).split())
    return words if len(words) <= _DESCRIPTION_CHARS else words[:_DESCRIPTION_CHARS - 3].rstrip() + "..."


def small_params(defaults: dict[str, str], size: int, spp: int) -> dict[str, str]:
    """-D values that make the scene ``size`` pixels wide with ``spp`` samples (only parameters it declares)."""
    params = {}
    if "res" in defaults:
        params["res"] = str(size)
    if "width" in defaults and "height" in defaults:
        try:
            aspect = float(defaults["height"]) / float(defaults["width"])
        except (ValueError, ZeroDivisionError):
            aspect = 1.0
        params.update(width=str(size), height=str(max(1, round(size * aspect))))
    if "spp" in defaults:
        params["spp"] = str(spp)
    return params


def scene_defaults(text: str) -> dict[str, str]:
    """The ``<default name=... value=...>`` parameters a scene's text declares."""
    return dict(_DEFAULT.findall(text))
