"""Comparison reports: one self-contained HTML file and a Markdown twin.

Every report of steradian (validation, comparison, shading study) is built
with :class:`Report`, so they look alike and embed their pictures the same
way: the HTML inlines each PNG as base64 (one file to mail or open), the
Markdown refers to PNG files written beside it in ``images/``.

Example
-------
>>> r = Report("Validation")                       # doctest: +SKIP
>>> r.paragraph("All cases pass.")
>>> r.table(["case", "z"], [["point", 0.3]])
>>> r.figure("convergence", fig, "Relative error against spp")
>>> r.write("out/validation")                       # index.html, report.md, images/
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np

from steradian.figures import png_bytes
from steradian.outputs import atomic_path

__all__ = ["Report", "html_page", "safe_name"]

#: Characters an image's file name keeps; any other (a path separator above all) becomes "_".
_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.+=-")


def safe_name(name: str) -> str:
    """``name`` as a file name inside ``images/``: no separators, no leading dot, at most 100 characters."""
    out = "".join(c if c in _NAME_CHARS else "_" for c in str(name))[:100].lstrip(".")
    return out or "image"


#: Fits a 1280 px window: the body is at most 1200 px wide, tables wrap their text cells (long names break
#: at any character) and shrink their font, images scale down to the column (checked in a headless browser,
#: tests/test_reports_browser.py).
_STYLE = ("<style>body{font-family:sans-serif;max-width:1200px;margin:1.5em auto;padding:0 1em;"
          "overflow-wrap:break-word}"
          "table{border-collapse:collapse;font-size:88%;max-width:100%}"
          "td,th{border:1px solid #bbb;padding:2px 5px;text-align:left;vertical-align:top}"
          "td.num{text-align:right;white-space:nowrap}.wide{max-width:100%}"
          "th{background:#eee}figure{display:inline-block;margin:.5em;vertical-align:top;max-width:100%}"
          "img{max-width:100%;height:auto}"
          "figcaption{font-size:90%;color:#444;max-width:560px}.card{width:280px}.card img{width:100%}"
          "code{font-size:90%;background:#f4f4f4}.pass{color:#070}.fail{color:#b00;font-weight:bold}"
          "pre{background:#f4f4f4;padding:.5em;white-space:pre-wrap;overflow-wrap:anywhere}</style>")


def _fmt(value) -> str:
    if isinstance(value, (float, np.floating)):
        if value == 0 or not np.isfinite(value):
            return str(float(value))
        return f"{value:.4g}" if 1e-3 <= abs(value) < 1e5 else f"{value:.3e}"
    return str(value)


def _is_number(text: str) -> bool:
    """A cell that reads as a number (right-aligned): 0.25, -1.5e-03, +0.26, 1e-02."""
    try:
        float(text)
    except ValueError:
        return False
    return True


class Report:
    """An ordered list of blocks rendered to HTML and Markdown."""

    def __init__(self, title: str):
        self.title = title
        self._blocks: list[tuple] = []
        self._names: set[str] = set()

    def heading(self, text: str, level: int = 2) -> None:
        self._blocks.append(("heading", text, level))

    def paragraph(self, text: str) -> None:
        """Plain text (shown verbatim in HTML, as Markdown in report.md)."""
        self._blocks.append(("paragraph", text))

    def code(self, text: str) -> None:
        self._blocks.append(("code", text))

    def table(self, headers: list[str], rows: list[list], widths: list[float] | None = None) -> None:
        """A table; ``widths``: each column's share of the page in %, for tables of long texts (the browser
        otherwise gives the longest column nearly all the width and squeezes the others to a word a line)."""
        if widths is not None and (len(widths) != len(headers) or sum(widths) > 100):
            raise ValueError(f"table widths {widths}: one per column ({len(headers)}), at most 100 % in all")
        self._blocks.append(("table", list(headers), [list(r) for r in rows], widths))

    def image(self, name: str, image, caption: str = "", top_level: bool = False) -> None:
        """An image: PNG bytes, a path, an array or a matplotlib figure (written as ``images/<name>.png``).

        ``top_level``: written as ``<name>.png`` beside the report instead (an output of its own, such as
        compare's relerr.png), once; the Markdown refers to that file.
        """
        name = safe_name(name)  # names come from case files too: never a path out of images/
        base = name
        i = 1
        while name in self._names:
            i += 1
            name = f"{base}-{i}"
        self._names.add(name)
        self._blocks.append(("image", name, png_bytes(image), caption, f"{name}.png" if top_level else f"images/{name}.png"))

    figure = image

    def images_row(self, items: list[tuple[str, object, str]], top_level: bool = False) -> None:
        """Images side by side: [(name, image, caption), ...]."""
        row = []
        for name, image, caption in items:
            self.image(name, image, caption, top_level)
            row.append(self._blocks.pop())
        self._blocks.append(("row", row))

    def cards(self, items: list[tuple[str, object, str, str, str]]) -> None:
        """Pictures with a title, a text and a command under each, side by side: [(name, image, title, text,
        command), ...] (the gallery)."""
        row = []
        for name, image, title, text, command in items:
            self.image(name, image, title)
            row.append(("card", *self._blocks.pop()[1:], text, command))
        self._blocks.append(("row", row))

    # --- output ---------------------------------------------------------------------------

    def to_html(self) -> str:
        out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(self.title)}</title>",
               "<meta name='viewport' content='width=device-width'>",
               _STYLE, "</head><body>",
               f"<h1>{html.escape(self.title)}</h1>"]
        for block in self._blocks:
            out.append(self._html_block(block))
        out.append("</body></html>")
        return "\n".join(out)

    def _html_block(self, block) -> str:
        kind = block[0]
        if kind == "heading":
            return f"<h{block[2]}>{html.escape(block[1])}</h{block[2]}>"
        if kind == "paragraph":
            return f"<p>{html.escape(block[1])}</p>"
        if kind == "code":
            return f"<pre>{html.escape(block[1])}</pre>"
        if kind == "table":
            head = "".join(f"<th>{html.escape(str(h))}</th>" for h in block[1])
            rows = []
            for r in block[2]:
                cells = []
                for v in r:
                    s = _fmt(v)
                    cls = (" class='pass'" if s == "pass" else " class='fail'" if s == "FAIL" else
                           " class='num'" if _is_number(s) else "")
                    cells.append(f"<td{cls}>{html.escape(s)}</td>")
                rows.append("<tr>" + "".join(cells) + "</tr>")
            widths = block[3]
            cols = ("<colgroup>" + "".join(f"<col style='width:{w:g}%'>" for w in widths) + "</colgroup>"
                    if widths else "")
            fixed = " style='table-layout:fixed;width:100%'" if widths else ""
            return f"<div class='wide'><table{fixed}>{cols}<tr>{head}</tr>{''.join(rows)}</table></div>"
        if kind == "image":
            data = base64.b64encode(block[2]).decode("ascii")
            return (f"<figure><img src='data:image/png;base64,{data}' alt='{html.escape(block[1])}'>"
                    f"<figcaption>{html.escape(block[3])}</figcaption></figure>")
        if kind == "card":
            data = base64.b64encode(block[2]).decode("ascii")
            return (f"<figure class='card'><img src='data:image/png;base64,{data}' alt='{html.escape(block[1])}'>"
                    f"<figcaption><b>{html.escape(block[3])}</b><br>{html.escape(block[5])}<br>"
                    f"<code>{html.escape(block[6])}</code></figcaption></figure>")
        if kind == "row":
            return "<div>" + "".join(self._html_block(b) for b in block[1]) + "</div>"
        raise ValueError(kind)

    def to_markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for block in self._blocks:
            out.extend(self._md_block(block))
        return "\n".join(out) + "\n"

    def _md_block(self, block) -> list[str]:
        kind = block[0]
        if kind == "heading":
            return ["#" * block[2] + " " + block[1], ""]
        if kind == "paragraph":
            return [block[1], ""]
        if kind == "code":
            return ["```", block[1], "```", ""]
        if kind == "table":
            def cell(v):  # a literal | would end the Markdown cell
                return _fmt(v).replace("|", "\\|")
            lines = ["| " + " | ".join(cell(h) for h in block[1]) + " |", "|" + "---|" * len(block[1])]
            lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in block[2]]
            return lines + [""]
        if kind == "image":
            return [f"![{block[3] or block[1]}]({block[4]})", ""]
        if kind == "card":
            return [f"![{block[3]}]({block[4]})", "", f"**{block[3]}**: {block[5]}", "", f"`{block[6]}`", ""]
        if kind == "row":
            if any(b[0] == "card" for b in block[1]):
                return [line for b in block[1] for line in self._md_block(b)]
            return [" ".join(self._md_block(b)[0] for b in block[1]), ""]
        raise ValueError(kind)

    def _images(self):
        for block in self._blocks:
            if block[0] == "image":
                yield block
            elif block[0] == "row":
                yield from (b[:5] for b in block[1])

    def write(self, directory: str | Path, html_name: str = "index.html",
              md_name: str = "report.md") -> tuple[Path, Path]:
        """Write ``index.html`` (self-contained), ``report.md`` and ``images/*.png``."""
        directory = Path(directory)
        (directory / "images").mkdir(parents=True, exist_ok=True)
        for _, _, data, _, relpath in self._images():
            with atomic_path(directory / relpath) as tmp:
                Path(tmp).write_bytes(data)
        html_path, md_path = directory / html_name, directory / md_name
        with atomic_path(html_path) as tmp:
            Path(tmp).write_text(self.to_html(), encoding="utf-8")
        with atomic_path(md_path) as tmp:
            Path(tmp).write_text(self.to_markdown(), encoding="utf-8")
        return html_path, md_path


def html_page(title: str, blocks: list[tuple]) -> str:
    """A self-contained HTML page (images inlined): ``blocks`` of ("paragraph", text),
    ("table", headers, rows), ("image", name, png_or_figure, caption), ("code", text)."""
    rep = Report(title)
    for block in blocks:
        kind, *rest = block
        if kind == "paragraph":
            rep.paragraph(*rest)
        elif kind == "table":
            rep.table(*rest)
        elif kind == "image":
            rep.image(*rest)
        elif kind == "code":
            rep.code(*rest)
        elif kind == "heading":
            rep.heading(*rest)
        else:
            raise ValueError(f"unknown block {kind!r}")
    return rep.to_html()
