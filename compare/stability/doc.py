"""The generated part of a Markdown page such as docs/stability.md (``steradian stability --doc``):
the run's provenance, the findings table and the known fixes, between two marks that the
hand-written text around them keeps."""

from __future__ import annotations

from pathlib import Path

from steradian.outputs import atomic_path

from .grid import StabilityError
from .report import summary

__all__ = ["DOC_BEGIN", "DOC_END", "doc_block", "check_doc", "update_doc"]

#: The lines between which ``--doc`` writes the generated part of a Markdown page.
DOC_BEGIN = "<!-- steradian stability: generated from here; edits up to the end mark are overwritten -->"
DOC_END = "<!-- steradian stability: end of the generated part -->"



def doc_block(results: list[dict], meta: dict, bounds: dict) -> str:
    """The generated part of docs/stability.md (provenance, table, known fixes), Markdown."""
    from ..report import Report

    rep = Report("")
    summary(rep, results, meta, bounds, level=3)
    return rep.to_markdown().split("\n", 2)[2].strip() + "\n"


def check_doc(path) -> str:
    """The text of ``path`` if it holds the generated part's marks once each, in order; else StabilityError."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise StabilityError(f"--doc {path}: cannot read it ({e.__class__.__name__})") from None
    if text.count(DOC_BEGIN) != 1 or text.count(DOC_END) != 1 or text.index(DOC_BEGIN) > text.index(DOC_END):
        raise StabilityError(f"--doc {path}: needs the lines {DOC_BEGIN!r} and {DOC_END!r}, once each, in this "
                             "order")
    return text


def update_doc(path, block: str) -> None:
    """Replace the generated part of ``path`` (between :data:`DOC_BEGIN` and :data:`DOC_END`) by ``block``."""
    text = check_doc(path)
    head, rest = text.split(DOC_BEGIN, 1)
    tail = rest.split(DOC_END, 1)[1]
    with atomic_path(Path(path)) as tmp:
        Path(tmp).write_text(f"{head}{DOC_BEGIN}\n\n{block}\n{DOC_END}{tail}", encoding="utf-8")

