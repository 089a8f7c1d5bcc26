"""The study report: one self-contained HTML file (figures embedded) and a Markdown twin.

A study writes its report content as sections into ``OUTDIR/report/``: ``sections.json``
(titles, paragraphs, preformatted blocks such as ANOVA tables, tables as records, figure
file names) and ``figures/*.png``.  :func:`build_report` turns that into
``OUTDIR/report.html`` (images inlined as base64, so the file can be mailed) and
``OUTDIR/report.md`` (images linked).  ``calibrate report OUTDIR`` rebuilds both from the
saved content without running anything.
"""
from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from calibrate.errors import UserError

REPORT_DIR = "report"


@dataclass
class Figure:
    name: str              # file stem, unique within the report (letters, digits, _ -)
    caption: str
    png: bytes


@dataclass
class Table:
    caption: str
    frame: pd.DataFrame


@dataclass
class Section:
    title: str
    paragraphs: list[str] = field(default_factory=list)
    blocks: list[str] = field(default_factory=list)        # preformatted text (ANOVA, ...)
    tables: list[Table] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    style: str = ""        # "pass" / "fail" / "none": a verdict box, drawn before the contents
    notes: list[str] = field(default_factory=list)        # paragraphs after the tables


def figure_png(fig, dpi: int = 110) -> bytes:
    """PNG bytes of a matplotlib figure (closed afterwards)."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def plot_png(plot) -> bytes:
    """PNG bytes of a 5.2 x 4.0 in figure that ``plot(fig)`` draws (headless backend)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(5.2, 4.0))
    plot(fig)
    return figure_png(fig)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return _clean(v.item())
    return v


def save_sections(outdir, title: str, sections: list[Section]) -> Path:
    """Write the report content under OUTDIR/report/ (replacing what was there)."""
    root = Path(outdir) / REPORT_DIR
    figs = root / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    for old in figs.glob("*.png"):
        old.unlink()
    doc = {"title": title, "sections": []}
    seen = set()
    for s in sections:
        entry = {"title": s.title, "paragraphs": list(s.paragraphs), "blocks": list(s.blocks),
                 "tables": [], "figures": [], "style": s.style, "notes": list(s.notes)}
        for t in s.tables:
            fr = t.frame
            entry["tables"].append({"caption": t.caption, "columns": [str(c) for c in fr.columns],
                                    "rows": [[_clean(v) for v in row] for row in fr.itertuples(index=False)]})
        for f in s.figures:
            if f.name in seen:
                raise ValueError(f"figure name {f.name!r} used twice in the report")
            seen.add(f.name)
            (figs / f"{f.name}.png").write_bytes(f.png)
            entry["figures"].append({"name": f.name, "caption": f.caption})
        doc["sections"].append(entry)
    tmp = root / "sections.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(root / "sections.json")
    return root / "sections.json"


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v == 0:
            return "0"
        a = abs(v)
        return f"{v:.4g}" if 1e-3 <= a < 1e6 else f"{v:.3e}"
    return str(v)


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #446;padding-bottom:.2em} h2{margin-top:1.8em;color:#334}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.9em}
th,td{border:1px solid #bbb;padding:.2em .55em;text-align:right} th{background:#eef}
td:first-child,th:first-child,td.text{text-align:left}
caption{caption-side:top;text-align:left;font-weight:600;padding:.2em 0}
figure{display:inline-block;margin:.5em 1em .8em 0;vertical-align:top}
figure img{max-width:520px;border:1px solid #ddd} figcaption{font-size:.85em;color:#555;max-width:520px}
pre{background:#f6f6f8;padding:.6em;overflow-x:auto;font-size:.85em}
.tablewrap{overflow-x:auto;max-width:100%}
.verdict{border:2px solid #888;border-radius:6px;padding:.4em 1em;margin:1em 0}
.verdict.pass{border-color:#2a7a2a;background:#eef9ee} .verdict.fail{border-color:#b00;background:#fdeeee}
.verdict.none{border-color:#a80;background:#fff8e6}
.verdict h2{margin-top:.3em} .verdict p.lead{font-size:1.15em;font-weight:600}
.warn{color:#8a4b00}
"""


def build_report(outdir) -> tuple[Path, Path]:
    """report.html and report.md in OUTDIR from OUTDIR/report/sections.json."""
    outdir = Path(outdir)
    src = outdir / REPORT_DIR / "sections.json"
    if not src.is_file():
        raise UserError(f"{outdir}: no report content ({src} is missing); run the study first "
                        f"with `calibrate run STUDY.yaml`")
    try:
        doc = json.loads(src.read_text())
    except json.JSONDecodeError as e:
        raise UserError(f"{src}: not valid report content ({e})") from None
    figdir = outdir / REPORT_DIR / "figures"
    h = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>"
         f"{html.escape(doc['title'])}</title><style>{_CSS}</style></head><body>",
         f"<h1>{html.escape(doc['title'])}</h1>"]
    md = [f"# {doc['title']}", ""]
    sections = doc["sections"]
    boxed = [k for k, s in enumerate(sections) if s.get("style")]
    rest = [k for k in range(len(sections)) if k not in boxed]
    toc = [f"<li><a href='#s{k}'>{html.escape(sections[k]['title'])}</a></li>" for k in rest]
    for k in boxed + rest:
        s = sections[k]
        if rest and k == rest[0]:       # the contents after the verdict box
            h.append("<ol>" + "".join(toc) + "</ol>")
        if s.get("style"):
            h.append(f"<div class='verdict {html.escape(s['style'])}' id='verdict'>")
        h.append(f"<h2 id='s{k}'>{html.escape(s['title'])}</h2>")
        md += [f"## {s['title']}", ""]
        for i, p in enumerate(s["paragraphs"]):
            cls = " class='lead'" if s.get("style") and i == 0 else (
                " class='warn'" if p.startswith("Warning:") else "")
            h.append(f"<p{cls}>{html.escape(p)}</p>")
            md += [f"**{p}**" if s.get("style") and i == 0 else p, ""]
        for b in s["blocks"]:
            h.append(f"<pre>{html.escape(b)}</pre>")
            md += ["```", b, "```", ""]
        for t in s["tables"]:
            cols = t["columns"]
            h.append("<div class='tablewrap'><table><caption>" + html.escape(t["caption"])
                     + "</caption><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cols)
                     + "</tr>")
            for row in t["rows"]:
                h.append("<tr>" + "".join(
                    f"<td class='text'>{html.escape(v)}</td>" if isinstance(v, str)
                    else f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>")
            h.append("</table></div>")
            md += [f"**{t['caption']}**", "", "| " + " | ".join(cols) + " |",
                   "|" + "---|" * len(cols)]
            md += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in t["rows"]]
            md.append("")
        for p in s.get("notes", []):
            cls = " class='warn'" if p.startswith("Warning:") else ""
            h.append(f"<p{cls}>{html.escape(p)}</p>")
            md += [p, ""]
        for f in s["figures"]:
            path = figdir / f"{f['name']}.png"
            if not path.is_file():
                raise UserError(f"{src}: figure {path} is missing; run the study again")
            data = base64.b64encode(path.read_bytes()).decode("ascii")
            h.append(f"<figure><img alt='{html.escape(f['caption'])}' src='data:image/png;base64,"
                     f"{data}'><figcaption>{html.escape(f['caption'])}</figcaption></figure>")
            md += [f"![{f['caption']}]({REPORT_DIR}/figures/{f['name']}.png)", "", f"*{f['caption']}*", ""]
        if s.get("style"):
            h.append("</div>")
    # a browser marks on <body> how many figures it decoded (checked by the tests in
    # headless Chromium; harmless to a reader)
    h.append("<script>window.addEventListener('load',function(){var im=document.images,k=0;"
             "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)k++;}"
             "document.body.setAttribute('data-figures-rendered',k+'/'+im.length);"
             "var v=document.getElementById('verdict');if(v){var t=v.getElementsByTagName('table'),"
             "b=0;for(var j=0;j<t.length;j++){b=Math.max(b,t[j].getBoundingClientRect().bottom);}"
             "document.body.setAttribute('data-verdict-tables-bottom',Math.round(b));"
             "document.body.setAttribute('data-viewport-height',window.innerHeight);}});</script>")
    h.append("</body></html>")
    out_h, out_m = outdir / "report.html", outdir / "report.md"
    for path, text in ((out_h, "\n".join(h)), (out_m, "\n".join(md))):
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return out_h, out_m
