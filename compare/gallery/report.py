"""The scene gallery's page: ``index.html`` (self-contained), ``report.md`` and ``images/``.

Public API: :func:`write_gallery`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .cases import GalleryEntry

__all__ = ["write_gallery"]


def _enlarged(image: np.ndarray, min_width: int = 192) -> np.ndarray:
    """Pixel repetition up to ``min_width`` (a thumbnail stays sharp in the page)."""
    k = max(1, -(-min_width // image.shape[1]))
    return np.repeat(np.repeat(image, k, axis=0), k, axis=1)


def write_gallery(entries: list[GalleryEntry], directory, settings: str) -> dict[str, Path]:
    """Write ``index.html`` (self-contained), ``report.md`` and ``images/`` into ``directory``."""
    from ..report import Report

    directory = Path(directory)
    rep = Report("steradian scene gallery")
    rep.paragraph(f"Every bundled scene, rendered small ({settings}); previews at automatic exposure "
                  "(the log-average luminance of the lit pixels at 0.18), for looking at only. The command "
                  "under each picture renders the scene at its own size into a radiometric EXR.")
    shown = [e for e in entries if e.image is not None]
    rep.cards([(e.name.removesuffix(".xml").replace("/", "-"), _enlarged(e.image), e.name,
                (e.description or "(no description)") + (f" ({e.note})" if e.note else ""), e.command)
               for e in shown])
    rest = [e for e in entries if e.image is None]
    if rest:
        rep.heading("Scenes without a picture")
        rep.table(["scene", "what it is", "why no picture"], [[e.name, e.description, e.note] for e in rest])
    html, md = rep.write(directory)
    return {"html": html, "markdown": md}
