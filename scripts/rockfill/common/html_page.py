"""Self-contained HTML pages (docs/run-outputs.md, "index.html"): one skeleton with its style
inline, tables, figures, a stage viewer (buttons and a slider that step through images) and a
small markdown-to-HTML conversion. No network: images are files beside the page, named by
relative paths; nothing is fetched from elsewhere."""
from __future__ import annotations

import html
import json
import re
from typing import Iterable, Sequence

from rockfill.common.atomic import atomic_write_text

STYLE = """
body{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:1.6em}h3{font-size:1.05em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{border:1px solid #bbb;padding:2px 6px;text-align:left;vertical-align:top}th{background:#eee}
img{max-width:100%}figure{margin:.8em 0}figcaption{font-size:.85em;color:#555}
.viewer{border:1px solid #ccc;padding:.5em;margin:.5em 0}.viewer button{font-size:1em;margin-right:.3em}
.viewer .row{display:flex;gap:1em;flex-wrap:wrap;align-items:flex-start}.viewer .row figure{flex:1 1 45%}
.note{color:#555;font-size:.9em}
"""

VIEWER_SCRIPT = """
function stageViewer(id, stages){
  var root=document.getElementById(id), i=0;
  var slider=root.querySelector('input[type=range]'), label=root.querySelector('.stage-label');
  var imgs=root.querySelectorAll('img[data-key]');
  function show(k){
    i=Math.max(0,Math.min(stages.length-1,k)); var s=stages[i];
    imgs.forEach(function(im){im.src=s.images[im.getAttribute('data-key')];});
    slider.value=i; label.textContent=s.label; root.setAttribute('data-stage', i);
  }
  root.querySelector('.prev').onclick=function(){show(i-1);};
  root.querySelector('.next').onclick=function(){show(i+1);};
  slider.oninput=function(){show(parseInt(slider.value,10));};
  root.tabIndex=0;
  root.onkeydown=function(e){if(e.key==='ArrowLeft')show(i-1);if(e.key==='ArrowRight')show(i+1);};
  show(0);
}
"""


def esc(text: object) -> str:
    return html.escape("" if text is None else str(text))


def page(title: str, body: Sequence[str], script: str = "") -> str:
    """A whole page: the title as heading, the body's parts in order, `script` inline at the end."""
    tail = f"<script>{VIEWER_SCRIPT}{script}</script>\n" if script else ""
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{esc(title)}</title><style>{STYLE}</style></head><body>\n<h1>{esc(title)}</h1>\n"
            + "\n".join(body) + "\n" + tail + "</body></html>\n")


def write_page(path: str, title: str, body: Sequence[str], script: str = "") -> None:
    atomic_write_text(path, page(title, body, script))


def heading(text: str, level: int = 2) -> str:
    return f"<h{level}>{esc(text)}</h{level}>"


def paragraph(text: str, cls: str | None = None) -> str:
    return f"<p{f' class={cls!r}' if cls else ''}>{esc(text)}</p>"


def link(href: str, text: str) -> str:
    return f"<a href='{esc(href)}'>{esc(text)}</a>"


def table(header: Sequence[str], rows: Iterable[Sequence], raw_columns: Iterable[int] = ()) -> str:
    """An HTML table; cells escaped except in the columns `raw_columns` (already HTML, e.g. links)."""
    raw = set(raw_columns)
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c if j in raw else esc(c)}</td>" for j, c in enumerate(r)) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def figure(src: str, caption: str = "", alt: str = "") -> str:
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return f"<figure><img src='{esc(src)}' alt='{esc(alt or caption)}'>{cap}</figure>"


def stage_viewer(viewer_id: str, stages: Sequence[dict], captions: dict) -> tuple[str, str]:
    """A viewer that steps through stages: each stage a dict with `label` and `images` (key ->
    relative path), every stage with the same keys; captions: key -> caption of that image.
    Returns (the HTML, the script that starts it)."""
    if not stages:
        return paragraph("No stage was saved.", "note"), ""
    keys = list(stages[0]["images"])
    first = stages[0]["images"]
    figs = "".join(f"<figure><img data-key='{esc(k)}' src='{esc(first[k])}' alt='{esc(captions.get(k, k))}'>"
                   f"<figcaption>{esc(captions.get(k, k))}</figcaption></figure>" for k in keys)
    body = (f"<div class='viewer' id='{esc(viewer_id)}'><div><button class='prev'>&larr; previous</button>"
            f"<button class='next'>next &rarr;</button> <input type='range' min='0' max='{len(stages) - 1}' "
            f"step='1' value='0'> <span class='stage-label'>{esc(stages[0]['label'])}</span></div>"
            f"<div class='row'>{figs}</div></div>")
    return body, f"stageViewer({json.dumps(viewer_id)}, {json.dumps(list(stages))});"


# ---------------------------------------------------------------- markdown to HTML
def _inline(text: str) -> str:
    t = html.escape(text, quote=False)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<i>\1</i>", t)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"!\[(.*?)\]\((.+?)\)", r"<img alt='\1' src='\2'>", t)
    return re.sub(r"\[(.+?)\]\((.+?)\)", r"<a href='\2'>\1</a>", t)


def _table_html(lines: list[str]) -> str:
    rows = [r for r in lines if not re.match(r"^\|(\s*:?-+:?\s*\|)+$", r.strip())]
    cells = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows]
    return "<table>" + "".join("<tr>" + "".join(
        f"<{'th' if i == 0 else 'td'}>{_inline(c)}</{'th' if i == 0 else 'td'}>" for c in r) + "</tr>"
        for i, r in enumerate(cells)) + "</table>"


def markdown_html(md: str) -> list[str]:
    """The markdown the reports write (headings, paragraphs, '- ' lists, '|' tables, **bold**,
    *italic*, `code`, images and links) as HTML parts for page()."""
    out, table_lines, items, para = [], [], [], []

    def flush():
        if table_lines:
            out.append(_table_html(table_lines))
            table_lines.clear()
        if items:
            out.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in items) + "</ul>")
            items.clear()
        if para:
            out.append(f"<p>{_inline(' '.join(para))}</p>")
            para.clear()
    for line in md.split("\n"):
        if line.startswith("|"):
            if not table_lines:
                flush()
            table_lines.append(line)
            continue
        if line.startswith("- "):
            if not items:
                flush()
            items.append(line[2:])
            continue
        flush()
        m = re.match(r"^(#+) (.*)", line)
        if m:
            out.append(f"<h{len(m.group(1))}>{_inline(m.group(2))}</h{len(m.group(1))}>")
        elif line.strip():
            para.append(line)
    flush()
    return out


def markdown_page(md: str, title: str) -> str:
    """A markdown report as a page: its first '# ' heading is the page's title (default `title`)."""
    m = re.match(r"^# (.*)\n", md)
    return page(m.group(1) if m else title, markdown_html(md[m.end():] if m else md))
