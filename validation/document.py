"""A tiny document model for the report, rendered to Markdown (``index.md``, for a code host) and to one
self-contained HTML page (``index.html``: images and animations embedded as base64, the style and the
results table's sort and filter script inline, nothing fetched).

Blocks: headings with anchors, paragraphs and lists of inline parts (text or :class:`Cell` links), tables
whose cells may carry a status colour, a tooltip and a link, images (PNG or GIF), two columns side by side,
and expandable details. Anchors are GitHub's heading slugs, so the same ``#anchor`` links work in both.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path

STATUSES = ("pass", "explained", "fail", "error", "missing", "refused", "info", "not comparable", "reference",
            "holds", "does not hold", "not measured")
"""Cell texts coloured by their status."""
MIME = {".png": "image/png", ".gif": "image/gif"}
CONTENTS = "contents"
"""The anchor of the table of contents, which every section links back to."""

STYLE = """
body{font-family:system-ui,sans-serif;max-width:1400px;margin:auto;padding:0 1em 2em;color:#222}
h1{font-size:1.6em}h2{border-bottom:2px solid #ccc;margin-top:1.6em}h3{margin-top:1.2em}
table{border-collapse:collapse;font-size:12px;margin:0.5em 0}
td,th{border:1px solid #ccc;padding:2px 5px;vertical-align:top}th{background:#eee;position:sticky;top:0}
td[title]{cursor:help;text-decoration:underline dotted #999}
.pass,.holds{background:#d6f5d6}.explained{background:#eaf5c8}.fail,.error,.does.not.hold{background:#f8c4c4}
.missing{background:#f7d7a8}.refused,.info,.not.comparable,.reference,.not.measured{background:#e6e9f5}
a{color:#0645ad}td a{color:inherit}.back{font-size:12px}
.cols{display:flex;gap:1em;align-items:flex-start;flex-wrap:wrap}.cols>div{flex:1 1 560px;min-width:0}
.cols>div:first-child{flex:0 1 auto;max-width:50%}
img{max-width:100%}details{margin:0.4em 0}summary{cursor:pointer;color:#0645ad}
.filter{margin:0.3em 0;padding:3px;width:24em}
th.sortable{cursor:pointer}th.sortable:after{content:" ⇅";color:#999}
.verdict{font-size:1.15em}.verdict span{padding:1px 6px;border-radius:3px}
"""
SCRIPT = """
document.querySelectorAll('table.sortable').forEach(function (table) {
  var rows = Array.prototype.slice.call(table.tBodies[0].rows);
  var filter = document.getElementById(table.dataset.filter);
  filter.addEventListener('input', function () {
    var words = filter.value.toLowerCase().split(/\\s+/).filter(Boolean);
    rows.forEach(function (row) {
      var text = row.textContent.toLowerCase();
      row.style.display = words.every(function (w) { return text.indexOf(w) >= 0; }) ? '' : 'none';
    });
  });
  Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, k) {
    th.className = 'sortable';
    th.addEventListener('click', function () {
      var up = th.dataset.order !== 'up';
      th.dataset.order = up ? 'up' : 'down';
      var key = function (row) {
        var text = row.cells[k].textContent.trim(), x = parseFloat(text.replace('%', ''));
        return isNaN(x) ? text : x;
      };
      rows.sort(function (a, b) {
        var x = key(a), y = key(b);
        var c = typeof x === typeof y ? (x < y ? -1 : x > y ? 1 : 0) : (typeof x === 'number' ? -1 : 1);
        return up ? c : -c;
      });
      rows.forEach(function (row) { table.tBodies[0].appendChild(row); });
    });
  });
});
"""


def slug(text: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped (``-`` and ``_`` kept), spaces ``-``."""
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


@dataclass(frozen=True)
class Cell:
    """A table cell or an inline part: ``text``, optionally linked to ``href``, coloured as ``status`` and
    with ``title`` as its tooltip (HTML only; Markdown shows the text)."""

    text: str
    href: str | None = None
    status: str | None = None
    title: str | None = None


def _md(part) -> str:
    if isinstance(part, Cell):
        return f"[{part.text}]({part.href})" if part.href else part.text
    return str(part)


def _html(part, inline: bool = True) -> str:
    """A part as HTML; an inline Cell with a status is a coloured span (a cell's colour is its td's)."""
    if isinstance(part, Cell):
        text = html.escape(part.text)
        if inline and part.status:
            text = f"<span class='{html.escape(part.status)}'>{text}</span>"
        return f"<a href='{html.escape(part.href)}'>{text}</a>" if part.href else text
    return html.escape(str(part))


def _td(cell, tag: str = "td") -> str:
    status = cell.status if isinstance(cell, Cell) else str(cell) if str(cell) in STATUSES else None
    attrs = f" class='{html.escape(status)}'" if status else ""
    if isinstance(cell, Cell) and cell.title:
        attrs += f" title='{html.escape(cell.title)}'"
    return f"<{tag}{attrs}>{_html(cell, inline=False)}</{tag}>"


class Doc:
    def __init__(self):
        self.blocks: list[tuple] = []

    def h(self, level: int, text: str, contents: bool = True):
        """A heading; below level 1 it links back to the table of contents unless ``contents`` is False."""
        self.blocks.append(("h", level, text, level > 1 and contents))

    def p(self, *parts, cls: str | None = None):
        """A paragraph of inline parts (text or Cells)."""
        self.blocks.append(("p", parts, cls))

    def items(self, items: list):
        """A list; each item is a text, a Cell, or a list of inline parts."""
        if items:
            self.blocks.append(("ul", [i if isinstance(i, list) else [i] for i in items]))

    def table(self, head: list[str], rows: list[list], sortable: str | None = None):
        """A table; ``sortable`` (an id) gives it a filter box and column sorting in HTML."""
        if rows:
            self.blocks.append(("table", head, rows, sortable))

    def img(self, path: Path, alt: str):
        self.blocks.append(("img", path, alt))

    def columns(self, left: Doc, right: Doc):
        """Two documents side by side (HTML; one after the other in Markdown)."""
        self.blocks.append(("cols", left, right))

    def details(self, summary: str, inner: Doc):
        """``inner`` behind a click on ``summary`` (HTML; shown in full in Markdown)."""
        self.blocks.append(("details", summary, inner))

    def insert_contents(self, index: int):
        """Insert at block ``index`` the table of contents: every later level-2 heading, each with its
        level-3 headings on the same line."""
        items = []
        for block in self.blocks[index:]:
            if block[0] == "h" and block[1] == 2:
                items.append([Cell(block[2], href="#" + slug(block[2]))])
            elif block[0] == "h" and block[1] == 3 and items:
                link = Cell(block[2], href="#" + slug(block[2]))
                items[-1] += [": " if len(items[-1]) == 1 else ", ", link]
        self.blocks[index:index] = [("h", 2, "Contents", False), ("ul", items)]

    def anchors(self) -> set[str]:
        """Every anchor the document defines."""
        out = {CONTENTS}
        for block in self.blocks:
            if block[0] == "h":
                out.add(slug(block[2]))
            elif block[0] == "cols":
                out |= block[1].anchors() | block[2].anchors()
            elif block[0] == "details":
                out |= block[2].anchors()
        return out

    def markdown(self, root: Path) -> str:
        out = []
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                out.append("#" * block[1] + " " + block[2])
                if block[3]:
                    out.append(f"[↑ contents](#{CONTENTS})")
            elif kind == "p":
                out.append("".join(_md(p) for p in block[1]))
            elif kind == "ul":
                out.append("\n".join("- " + "".join(_md(p) for p in item) for item in block[1]))
            elif kind == "table":
                def cell(c):
                    return _md(c).replace("|", "\\|").replace("\n", " ")
                lines = ["| " + " | ".join(block[1]) + " |", "|" + "---|" * len(block[1])]
                lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in block[2]]
                out.append("\n".join(lines))
            elif kind == "img":
                out.append(f"![{block[2]}]({block[1].relative_to(root).as_posix()})")
            elif kind == "cols":
                out += [block[1].markdown(root).rstrip("\n"), block[2].markdown(root).rstrip("\n")]
            else:
                out.append(block[2].markdown(root).rstrip("\n"))
        return "\n\n".join(o for o in out if o) + "\n"

    def body(self) -> str:
        out = []
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                level, text = block[1], block[2]
                back = f" <a class='back' href='#{CONTENTS}'>↑ contents</a>" if block[3] else ""
                out.append(f"<h{level} id='{slug(text)}'>{html.escape(text)}{back}</h{level}>")
            elif kind == "p":
                cls = f" class='{block[2]}'" if block[2] else ""
                out.append(f"<p{cls}>" + "".join(_html(p) for p in block[1]) + "</p>")
            elif kind == "ul":
                out.append("<ul>" + "".join("<li>" + "".join(_html(p) for p in item) + "</li>"
                                            for item in block[1]) + "</ul>")
            elif kind == "table":
                head, rows, sortable = block[1], block[2], block[3]
                attrs = ""
                if sortable:
                    out.append(f"<input class='filter' id='{sortable}-filter' type='search' "
                               "placeholder='filter rows: words, all must match'>")
                    attrs = f" id='{sortable}' class='sortable' data-filter='{sortable}-filter'"
                out.append(f"<table{attrs}><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head)
                           + "</tr></thead><tbody>"
                           + "".join("<tr>" + "".join(_td(c) for c in row) + "</tr>" for row in rows)
                           + "</tbody></table>")
            elif kind == "img":
                data = base64.b64encode(block[1].read_bytes()).decode("ascii")
                out.append(f"<p><img alt='{html.escape(block[2])}' "
                           f"src='data:{MIME[block[1].suffix]};base64,{data}'></p>")
            elif kind == "cols":
                out.append(f"<div class='cols'><div>{block[1].body()}</div><div>{block[2].body()}</div>"
                           "</div>")
            else:
                out.append(f"<details><summary>{html.escape(block[1])}</summary>{block[2].body()}</details>")
        return "\n".join(out)

    def html(self, title: str) -> str:
        return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}"
                f"</title><style>{STYLE}</style></head><body>\n{self.body()}\n<script>{SCRIPT}</script>"
                "</body></html>\n")
