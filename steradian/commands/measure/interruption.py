"""Ctrl-C or SIGTERM during a ``measure`` command: what was finished is written, marked, exit 130.

The pass loop (:func:`steradian.render.render_passes`, :func:`steradian.measurement.sample_passes`)
returns the whole passes finished before the interrupt and nothing else, so a Monte Carlo measurement
with fewer passes than planned was interrupted. An exact measurement is one call, which Ctrl-C ends with
nothing written (:func:`steradian.commands.main` says so). A finished measurement's outputs carry no
mark at all: they stay as they were before interruption was handled.

This is the one place that knows how an interrupted measurement is marked; each command asks its
:class:`Interruption` for the header fields, the note, the CSV column and the exit code.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..options import EXIT_INTERRUPTED, interrupted_note

__all__ = ["Interruption"]


@dataclass(frozen=True)
class Interruption:
    """The passes a measurement kept (``done``) of those planned; true when it was cut short."""

    done: int
    planned: int

    @classmethod
    def of(cls, measurement, planned: int) -> "Interruption":
        """``measurement`` (a :class:`~steradian.measurement.Measurement`) against the passes planned;
        an exact one is never interrupted (it is one call)."""
        done = planned if getattr(measurement, "exact", False) else min(measurement.passes, planned)
        return cls(done, planned)

    def __bool__(self) -> bool:
        return self.done < self.planned

    def fields(self) -> dict:
        """Header / JSON fields: ``interrupted`` and ``passes_planned``; none for a finished measurement."""
        return {"interrupted": True, "passes_planned": self.planned} if self else {}

    def note(self) -> str:
        """``interrupted: K of N passes kept``; empty for a finished measurement."""
        return interrupted_note(self.done, self.planned) if self else ""

    def mark_rows(self, columns: list[str], rows: list[list[str]]) -> tuple[list[str], list[list[str]]]:
        """A point CSV's columns and rows with an ``interrupted`` column (true) after the input columns."""
        if not self:
            return columns, rows
        return list(columns) + ["interrupted"], [list(row) + ["true"] for row in rows]

    def exit_code(self, otherwise: int) -> int:
        """130 after an interrupt (as a shell reports Ctrl-C), else ``otherwise``."""
        return EXIT_INTERRUPTED if self else otherwise
