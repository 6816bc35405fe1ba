"""The pieces of a self-contained report page: skeleton and style, tables, number formats.

Nothing here loads anything from the network: the style and the table-sorting script are
inline, figures are inline SVG, the playback an ``<iframe srcdoc>``.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 0 auto; max-width: 1320px; padding: 12px 20px; color: #212529; }
h1 { font-size: 22px; margin: 8px 0 2px; } h2 { font-size: 17px; margin: 22px 0 6px; border-bottom: 1px solid #dee2e6; }
.sub { color: #495057; margin: 0 0 8px; }
table { border-collapse: collapse; margin: 6px 0 10px; } th, td { padding: 3px 9px; border-bottom: 1px solid #e9ecef; text-align: right; }
th { background: #f1f3f5; } td.text, th.text { text-align: left; }
table.sortable th { cursor: pointer; user-select: none; } table.sortable th:after { content: " \\2195"; color: #adb5bd; }
.figures { display: flex; flex-wrap: wrap; gap: 8px; } .figures svg.figure { width: 620px; max-width: 100%; height: auto; }
.warning { background: #fff3bf; border-left: 4px solid #f59f00; padding: 6px 10px; margin: 4px 0; }
.failed { background: #ffe3e3; }
iframe.playback { width: 100%; height: 560px; border: 1px solid #ced4da; }
pre { background: #f8f9fa; padding: 8px; overflow-x: auto; font-size: 12px; }
code { font-size: 12px; word-break: break-all; }
"""

SORT_JS = """
document.querySelectorAll("table.sortable").forEach(table => {
  table.querySelectorAll("th").forEach((th, column) => th.addEventListener("click", () => {
    const body = table.tBodies[0], rows = [...body.rows];
    const ascending = th.dataset.order !== "ascending";
    table.querySelectorAll("th").forEach(h => delete h.dataset.order);
    th.dataset.order = ascending ? "ascending" : "descending";
    const key = row => { const cell = row.cells[column]; const v = cell.dataset.value ?? cell.textContent.trim();
                         const x = parseFloat(v); return isNaN(x) ? v.toLowerCase() : x; };
    rows.sort((a, b) => { const x = key(a), y = key(b);
      const c = (typeof x === typeof y) ? (x < y ? -1 : x > y ? 1 : 0) : (typeof x === "number" ? -1 : 1);
      return ascending ? c : -c; });
    rows.forEach(row => body.appendChild(row));
  }));
});
"""


def escape(value) -> str:
    return html.escape(str(value), quote=True)


def number(value, digits: int = 2, unit: str = "") -> str:
    """A number for a table cell: ``digits`` decimals, "–" when missing or not finite."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return "–"
    if not math.isfinite(x):
        return "–"
    return f"{x:.{digits}f}" + (f" {unit}" if unit else "")


def table(headers: Sequence[str], rows: Sequence[Sequence], *, sortable: bool = False, text_columns: Sequence[int] = (0,),
          row_classes: Sequence[str] | None = None, html_cells: bool = False) -> str:
    """An HTML table; cells are escaped unless ``html_cells`` (then the caller escaped them).

    A cell given as (shown, sort value) sorts by the value in a sortable table.
    """
    def cell(tag, k, value):
        klass = ' class="text"' if k in text_columns else ""
        data = ""
        if isinstance(value, tuple):
            value, key = value
            data = f' data-value="{escape(key)}"'
        return f"<{tag}{klass}{data}>{value if html_cells else escape(value)}</{tag}>"

    head = "".join(cell("th", k, escape(h) if html_cells else h) for k, h in enumerate(headers))
    body = []
    for i, row in enumerate(rows):
        klass = f' class="{row_classes[i]}"' if row_classes and row_classes[i] else ""
        body.append(f"<tr{klass}>" + "".join(cell("td", k, v) for k, v in enumerate(row)) + "</tr>")
    klass = ' class="sortable"' if sortable else ""
    rows_html = "".join(body)
    return f"<table{klass}><thead><tr>{head}</tr></thead><tbody>{rows_html}</tbody></table>"


def page(title: str, body: str, *, script: str = "") -> str:
    """A complete page: ``<head>`` with the title and style, ``body``, then ``script``."""
    tail = f"<script>{script}</script>" if script else ""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<style>{STYLE}</style></head><body>{body}{tail}</body></html>\n")
