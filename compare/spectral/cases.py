"""What the spectral composition study measures: the bundled ColorChecker scene, its lights and
patches (read from the scene's own files, so the reference is computed from exactly what is
rendered), where each patch lies on the film, and the sampling budgets. Pure data: no Mitsuba.

Public API
----------
- :data:`SCENE`: ``spectral/colorchecker.xml`` (bundled; written by its generator
  ``scenes/spectral/make_colorchecker.py``); :data:`ILLUMINANTS`.
- :class:`Patch` (name, shape id, reflectance, film box); :func:`patches` ``(scene_path)``.
- :func:`light` ``(scene_path, illuminant) -> Spectrum``: the irradiance spectrum the scene reads
  for ``-D illuminant=NAME`` (``illuminants/NAME.spd``).
- :func:`patch_id`: the shape id of a patch name.
- :class:`Budget`, :data:`BUDGETS` (``quick``, ``full``): spp per pass, passes, the spp ladder of
  the colour error against time chart, the timed repeats.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from steradian.colorimetry import ILLUMINANTS, Spectrum, colorchecker

__all__ = ["BUDGETS", "ILLUMINANTS", "PIXELS_PER_M", "SCENE", "VIEW", "Budget", "Patch", "light", "patch_id",
           "patches"]

SCENE = "spectral/colorchecker.xml"
#: The orthographic camera's view of the board, m (x from left to right, y from top to bottom), and the film's
#: pixels per metre (the scene's sensor: 60 x 40 pixels onto x in [-3, 3], y in [-2, 2]).
VIEW = (-3.0, 3.0, 2.0, -2.0)
PIXELS_PER_M = 10
#: Pixels read per patch: the central READ x READ of its 8 x 8 (one pixel kept clear of each edge, so that
#: no pixel's box filter reaches the board).
READ = 6


@dataclass(frozen=True)
class Budget:
    spp: int  # per pass, per render
    passes: int  # independent passes (their spread gives the standard errors)
    ladder: tuple[int, ...]  # spp of the single renders of the error-against-time chart
    repeats: int = 3  # timed warm renders, the fastest kept


BUDGETS = {"quick": Budget(spp=64, passes=8, ladder=(1, 4, 16, 64), repeats=2),
           "full": Budget(spp=512, passes=16, ladder=(1, 4, 16, 64, 256, 1024))}


@dataclass(frozen=True)
class Patch:
    name: str  # as in the data (colour-science's ColorChecker N Ohta)
    shape_id: str
    reflectance: Spectrum
    rows: tuple[int, int]  # film rows read [start, stop)
    cols: tuple[int, int]


def patch_id(name: str) -> str:
    """A patch's shape id: its name with every run of spaces and punctuation as one '_'
    ("white 9.5 (.05 D)" -> "white_9_5_05_D")."""
    out = "".join(c if c.isalnum() else "_" for c in name)
    return "_".join(p for p in out.split("_") if p)


def _spectrum(text: str) -> Spectrum:
    pairs = [p.split(":") for p in text.replace(",", " ").split()]
    wl, v = (np.array([float(p[i]) for p in pairs]) for i in (0, 1))
    return Spectrum(wl, v)


def _box(x: float, y: float) -> tuple[tuple[int, int], tuple[int, int]]:
    col = int(round((x - VIEW[0]) * PIXELS_PER_M))
    row = int(round((VIEW[2] - y) * PIXELS_PER_M))
    return (row - READ // 2, row + READ // 2), (col - READ // 2, col + READ // 2)


def patches(scene_path: str | Path) -> list[Patch]:
    """The 24 patches of the bundled scene in chart order: names from the data (matched by shape id),
    reflectances and positions as the scene file gives them."""
    names = {patch_id(n): n for n, _ in colorchecker()}
    out = []
    for shape in ET.parse(scene_path).getroot().iter("shape"):
        sid = shape.get("id")
        if sid not in names:
            continue  # the board
        spec = shape.find("bsdf/spectrum[@name='reflectance']")
        move = shape.find("transform/translate")
        rows, cols = _box(float(move.get("x")), float(move.get("y")))
        out.append(Patch(names[sid], sid, _spectrum(spec.get("value")), rows, cols))
    if len(out) != len(names):
        raise ValueError(f"{scene_path}: {len(out)} ColorChecker patches, expected {len(names)}")
    return out


def light(scene_path: str | Path, illuminant: str) -> Spectrum:
    """The irradiance spectrum (W m^-2 nm^-1) of ``-D illuminant=NAME``: ``illuminants/NAME.spd`` beside the
    scene (Mitsuba's spectrum file: '#' comments, then 'wavelength value' lines)."""
    if illuminant not in ILLUMINANTS:
        raise ValueError(f"illuminant {illuminant!r}: allowed {', '.join(ILLUMINANTS)}")
    rows = [line.split() for line in (Path(scene_path).parent / "illuminants" / f"{illuminant}.spd")
            .read_text(encoding="utf-8").splitlines() if line.strip() and not line.startswith("#")]
    return Spectrum(np.array([float(r[0]) for r in rows]), np.array([float(r[1]) for r in rows]))
