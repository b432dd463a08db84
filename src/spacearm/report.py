"""Self-contained HTML reports: figures embedded as base64, plain tables.

Small on purpose: a report is a title, some sections of text, tables and
images, all in one file that opens anywhere without a network.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Iterable, Sequence
from pathlib import Path

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1100px;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:1em 0;font-size:.88em}
th,td{border:1px solid #ccc;padding:.3em .55em;text-align:right;vertical-align:top}
th{background:#f3f3f3}td.l,th.l{text-align:left}
.ok{color:#17702f;font-weight:600}.no{color:#b3261e;font-weight:600}.part{color:#8a5a00;font-weight:600}.und{color:#555;font-weight:600}
figure{display:inline-block;margin:.5em;vertical-align:top;max-width:100%}
figure img{max-width:520px;width:100%;border:1px solid #eee}
figcaption{font-size:.85em;color:#555;max-width:520px}
.note{background:#fafafa;border-left:3px solid #bbb;padding:.4em .8em;font-size:.92em}
"""


def esc(text: object) -> str:
    return html.escape(str(text))


def image(path: Path, caption: str = "") -> str:
    """An <img> with the file's bytes inline (PNG or GIF)."""
    data = base64.b64encode(Path(path).read_bytes()).decode()
    mime = "image/gif" if str(path).endswith(".gif") else "image/png"
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return (f'<figure><img alt="{esc(caption or Path(path).name)}" '
            f'src="data:{mime};base64,{data}">{cap}</figure>')


def fmt(v: object, digits: int = 4) -> str:
    """Numbers to short text; None (never reached / not a number) as an en dash."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v == 0:
            return "0"
        a = abs(v)
        return f"{v:.{digits}g}" if 1e-3 <= a < 1e5 else f"{v:.{max(digits - 1, 1)}e}"
    if isinstance(v, (list, tuple)):
        return ", ".join(fmt(x, digits) for x in v)
    return str(v)


def table(header: Sequence[str], rows: Iterable[Sequence[object]], *,
          left: int = 1, raw: bool = False) -> str:
    """An HTML table; the first ``left`` columns are left-aligned text.

    With ``raw`` cells are inserted as HTML (for verdict markup)."""
    def cell(i: int, v: object, tag: str) -> str:
        cls = ' class="l"' if i < left else ""
        text = str(v) if raw and tag == "td" else (esc(v) if isinstance(v, str) else fmt(v))
        return f"<{tag}{cls}>{text}</{tag}>"

    head = "".join(cell(i, h, "th") for i, h in enumerate(header))
    body = "\n".join("<tr>" + "".join(cell(i, v, "td") for i, v in enumerate(r)) + "</tr>"
                     for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>\n{body}\n</tbody></table>"


def verdict(word: str) -> str:
    cls = {"agrees": "ok", "differs": "no", "partly": "part", "undetermined": "und"}.get(word, "")
    return f'<span class="{cls}">{esc(word)}</span>'


def page(title: str, sections: Sequence[tuple[str, str]], intro: str = "") -> str:
    """The whole document: ``sections`` are (heading, HTML body) pairs."""
    parts = [f"<h2>{esc(h)}</h2>\n{body}" for h, body in sections]
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>\n"
            f"<h1>{esc(title)}</h1>\n{intro}\n" + "\n".join(parts) + "\n</body></html>\n")
