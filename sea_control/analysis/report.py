"""``report.html``: one self-contained page (PNG plots embedded as base64, no external files)."""
from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any, List, Mapping, Sequence

from sea_control.analysis import caveats


def _md_table_to_html(md: str) -> str:
    out, rows = [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            if not line.startswith("|---"):
                rows.append([html.escape(c.strip()) for c in line.strip("|").split("|")])
            continue
        if rows:
            head, body = rows[0], rows[1:]
            out.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in head) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in body) + "</table>")
            rows = []
        if line.startswith("- "):
            out.append(f"<p>{html.escape(line[2:])}</p>")
    return "\n".join(out)


def write_report(path: Path, summaries: Sequence[Mapping[str, Any]], files: Sequence[Path], table_md: str) -> Path:
    """Write the report; returns its path."""
    imgs: List[str] = []
    for f in files:
        if f.suffix == ".png":
            b64 = base64.b64encode(f.read_bytes()).decode()
            imgs.append(f'<figure><img alt="{f.stem}" src="data:image/png;base64,{b64}"/><figcaption>{f.stem} '
                        f'(also {f.with_suffix(".svg").name})</figcaption></figure>')
    warn = ""
    for s in summaries:
        for text in (caveats.truncated(s["recovery"]), caveats.incomplete(s.get("coverage") or {}, s["recovery"])):
            if text:
                warn += f'<p class="warn">{html.escape(s["bag"])}: {html.escape(text)}.</p>'
    params = "".join(f"<details><summary>recorded parameters of {html.escape(s['bag'])}</summary><pre>"
                     f"{html.escape(json.dumps(s.get('parameters', {}), indent=1, default=str))}</pre></details>" for s in summaries)
    doc = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>sea_analyze report</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:auto}}table{{border-collapse:collapse;margin:1em 0;font-size:12px}}
td,th{{border:1px solid #bbb;padding:2px 6px;text-align:right}}th{{background:#eee}}img{{max-width:100%}}
.warn{{color:#a00;font-weight:bold}}figcaption{{font-size:11px;color:#555}}</style></head>
<body><h1>sea_analyze report</h1>
{warn}
{_md_table_to_html(table_md)}
{''.join(imgs)}
{params}
</body></html>
"""
    path.write_text(doc)
    return path
