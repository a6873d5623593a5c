"""The scene gallery (``steradian gallery``): every bundled scene rendered small, on one HTML page.

- :mod:`~steradian.compare.gallery.cases`: which scenes, their descriptions, the small -D values;
- :mod:`~steradian.compare.gallery.run`: each scene rendered (through :mod:`steradian.render`);
- :mod:`~steradian.compare.gallery.report`: the page.

A gallery judges nothing (its pictures are for looking at), so it has no ``judge`` part.
"""

from __future__ import annotations

from .cases import MAX_SIZE, MAX_SPP, GalleryEntry, bundled_scenes, scene_description, small_params
from .report import write_gallery
from .run import render_gallery

__all__ = ["MAX_SIZE", "MAX_SPP", "GalleryEntry", "bundled_scenes", "render_gallery", "scene_description",
           "small_params", "write_gallery"]
