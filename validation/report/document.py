"""The reports' Markdown as one self-contained HTML page: the subset the reports
write (headings, paragraphs, bullet lists, pipe tables, **bold**, *italics*,
`code`, links and images), images embedded as base64 data URIs. Anything else
is refused rather than shown as raw Markdown: a report that needs more needs
this module to grow (no Markdown package for so small a subset)."""
from __future__ import annotations

import base64
import html
import mimetypes
import re
from pathlib import Path

_INLINE = re.compile(r"!\[(?P<alt>[^\]]*)\]\((?P<src>[^)\s]+)\)"
                     r"|\[(?P<text>[^\]]+)\]\((?P<href>[^)\s]+)\)"
                     r"|`(?P<code>[^`]+)`"
                     r"|\*\*(?P<bold>[^*]+)\*\*"
                     r"|(?<![\w*])\*(?P<em>[^*\s][^*]*)\*(?![\w*])")
_HEADING = re.compile(r"(#{1,6}) (.+)")
_RULE = re.compile(r"\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?")
_URL = re.compile(r"[a-z][a-z0-9+.-]*:|#", re.IGNORECASE)

STYLE = """body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #bbb;padding:.3em .6em;text-align:left}
th{background:#eee}td strong{color:#b00}img{max-width:100%;border:1px solid #ddd}code{background:#f3f3f3}"""


def slug(heading: str) -> str:
    """A heading's anchor as GitHub makes it: lower case, punctuation dropped, spaces to dashes."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def data_uri(path: Path) -> str:
    mime = mimetypes.guess_type(path.name)[0]
    if not mime or not mime.startswith("image/"):
        raise ValueError(f"{path}: not an image (type {mime})")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode()}"


def _inline(text: str, base: Path) -> str:
    out, last = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[last:m.start()]))
        last = m.end()
        if m["src"] is not None:
            src = m["src"] if _URL.match(m["src"]) else data_uri(base / m["src"])
            out.append(f'<img alt="{html.escape(m["alt"])}" src="{html.escape(src)}">')
        elif m["href"] is not None:
            out.append(f'<a href="{html.escape(m["href"])}">{_inline(m["text"], base)}</a>')
        elif m["code"] is not None:
            out.append(f"<code>{html.escape(m['code'])}</code>")
        elif m["bold"] is not None:
            out.append(f"<strong>{_inline(m['bold'], base)}</strong>")
        else:
            out.append(f"<em>{_inline(m['em'], base)}</em>")
    out.append(html.escape(text[last:]))
    return "".join(out)


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def page(markdown: str, base, title: str) -> str:
    """The HTML page of markdown; base: the folder its relative image paths start from."""
    base = Path(base)
    body, paragraph, items = [], [], []
    lines = markdown.split("\n")

    def flush():
        if paragraph:
            body.append(f"<p>{_inline(' '.join(paragraph), base)}</p>")
            paragraph.clear()
        if items:
            body.append("<ul>" + "".join(f"<li>{_inline(i, base)}</li>" for i in items) + "</ul>")
            items.clear()

    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        heading = _HEADING.fullmatch(line)
        if not line:
            flush()
        elif heading:
            flush()
            level, text = len(heading[1]), heading[2]
            body.append(f'<h{level} id="{slug(text)}">{_inline(text, base)}</h{level}>')
        elif line.startswith("|") and i + 1 < len(lines) and _RULE.fullmatch(lines[i + 1].strip()):
            flush()
            head = "".join(f"<th>{_inline(c, base)}</th>" for c in _cells(line))
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append("<tr>" + "".join(f"<td>{_inline(c, base)}</td>" for c in _cells(lines[i])) + "</tr>")
                i += 1
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>")
            continue
        elif line.startswith("```"):
            flush()
            end = next((j for j in range(i + 1, len(lines)) if lines[j].rstrip() == "```"), None)
            if end is None:
                raise ValueError(f"html.page: a code block opened at line {i + 1} is never closed")
            body.append("<pre><code>" + html.escape("\n".join(lines[i + 1:end])) + "</code></pre>")
            i = end + 1
            continue
        elif line.startswith("- "):
            if paragraph:
                flush()
            items.append(line[2:])
        elif line.startswith(("  ", "\t")) and items:
            items[-1] += " " + line.strip()
        elif line.startswith(("|", ">", "1. ", "* ", "+ ")):
            raise ValueError(f"html.page: Markdown this module does not render: {line!r}")
        else:
            if items:
                flush()
            paragraph.append(line)
        i += 1
    flush()
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{STYLE}</style></head>\n<body>\n" + "\n".join(body) + "\n</body></html>\n")


def from_parts(parts) -> str:
    """Markdown of a report built as parts: ("h1".."h6", text), ("p", text), ("table", header, rows),
    ("code", text), ("img", alt, path): what page() renders and the viewer shows."""
    lines = []
    for part in parts:
        kind = part[0]
        if kind.startswith("h"):
            lines += ["#" * int(kind[1]) + " " + part[1], ""]
        elif kind == "p":
            lines += [part[1], ""]
        elif kind == "table":
            header, body = part[1], part[2]
            lines += ["| " + " | ".join(map(str, header)) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(map(str, row)) + " |" for row in body] + [""]
        elif kind == "code":
            lines += ["```sh", part[1], "```", ""]
        elif kind == "img":
            lines += [f"![{part[1]}]({Path(part[2]).name})", ""]
    return "\n".join(lines)
