"""The light kinds of the stability atlas, one module each, registered in :data:`LIGHTS`.

A light kind is one :class:`~.base.LightKind`: its grid (``cells``), its measurement through
Mitsuba (``measure``, run in a worker; Mitsuba is imported inside it), the symptoms it flags
(``flags``), its words in the findings table and its figures in the report. The sweep, the
judge, the findings and the report look a cell's kind up here by ``LightCell.light``; adding a
light is one module here with its class, and one line below. Its knowledge (what steradian does
about its symptoms, and the tests) goes into :mod:`..knowledge`, new symptoms into
:class:`..symptoms.Symptom`.

The order of :data:`LIGHTS` is the order of the cells, of the findings rows and of the figures.
"""

from __future__ import annotations

from ..grid import LightCell
from .area import DiskLight
from .base import LightKind
from .lobe import SharpLobe
from .point import PointLight
from .warnspot import WarnSpot

__all__ = ["LightKind", "LIGHTS", "light_cells", "kind_of"]

#: Light kind by name (``LightCell.light``), in the atlas's order.
LIGHTS: dict[str, LightKind] = {k.name: k for k in (WarnSpot(), PointLight(), DiskLight(), SharpLobe())}


def light_cells(mode: str = "quick", seed: int = 0) -> list[LightCell]:
    """Every light kind's cells of ``mode`` (``quick`` or ``full``)."""
    return [cell for kind in LIGHTS.values() for cell in kind.cells(mode, seed)]


def kind_of(r: dict) -> LightKind | None:
    """The light kind of a result (or a cell's dict), None for a BSDF cell."""
    return LIGHTS[r["light"]] if r.get("kind") == "light" else None
