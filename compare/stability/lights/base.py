"""What a light kind of the atlas is: :class:`LightKind`."""

from __future__ import annotations

from ..grid import LightCell
from ..symptoms import Symptom
from ..text import span

__all__ = ["LightKind"]


class LightKind:
    """One kind of light cell (``LightCell.light`` == :attr:`name`), all that the atlas does with it.

    - :meth:`cells`: its grid (pure data, each cell with its own seed);
    - :meth:`measure`: one cell through Mitsuba, in a worker (imports Mitsuba inside the method,
      so that judging and reporting import the kind without it);
    - :meth:`flags`: the symptoms a measured cell shows (plain data in, :class:`Symptom` out;
      the judge adds the bad-value check every cell shares);
    - :meth:`describe`, :meth:`at`, :meth:`regime`, :meth:`regime_class`, :meth:`verified`: its
      words in the findings table; :meth:`figures`: its figures in the report.
    """

    name = ""
    #: Monte Carlo comparisons each cell adds to the Sidak family of the judge.
    comparisons = 0

    def cells(self, mode: str, seed: int) -> list[LightCell]:
        raise NotImplementedError

    def measure(self, cell: LightCell) -> dict:
        raise NotImplementedError

    def flags(self, r: dict, bound: float) -> list[Symptom]:
        """The symptoms of result ``r``; ``bound``: the sweep's Sidak |z| bound."""
        raise NotImplementedError

    def describe(self, rows: list[dict], symptom: str) -> str | None:
        """The measured figure of ``symptom`` over ``rows`` in words, for the symptoms this kind
        words itself; None for the shared ones (:mod:`..findings`)."""
        return None

    def at(self, r: dict) -> str:
        """Where in the grid ``r`` lies, as " at ..." after a figure."""
        return f" at {r['x']:g} m"

    def regime(self, rows: list[dict]) -> str:
        """The part of the grid that ``rows`` cover, in words."""
        return f"x {span([r['x'] for r in rows])}"

    def regime_class(self, r: dict) -> str:
        """A regime reported apart from the rest of the kind's cells ("" for none)."""
        return ""

    def verified(self, results: list[dict]) -> list[list[str]]:
        """Findings rows for the regimes where steradian clamps or does better, found right by the sweep."""
        return []

    def figures(self, cells: list[dict]) -> list[tuple]:
        """The report's figures of the kind's ``cells``: (name, matplotlib figure, caption)."""
        return []
