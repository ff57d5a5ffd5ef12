"""The report's HTML page: Markdown rendered with its images inline, one self-contained file (no scripts,
no network), for the run's report and the wider ablation and replication pages."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

TITLE = "Emergence of specialized Collective Behaviors in Evolving Heterogeneous Swarms — reproduction report"


def _embed_images(page: str, base: Path) -> str:
    """Replace every local <img src> by a base64 data URL, so the page needs nothing else."""

    def repl(match):
        src = html.unescape(match.group(1))
        path = base / src
        if src.startswith("data:") or not path.is_file():
            return match.group(0)
        kind = "png" if path.suffix == ".png" else path.suffix.lstrip(".")
        data = base64.b64encode(path.read_bytes()).decode()
        return f'src="data:image/{kind};base64,{data}"'

    return re.sub(r'src="([^"]+)"', repl, page)


CSS = """body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;
line-height:1.45;color:#111}table{border-collapse:collapse;margin:0.8rem 0;font-size:0.9rem}th,td{border:1px solid #bbb;
padding:0.25rem 0.55rem;text-align:left}th{background:#f2f2f2}img{max-width:100%}pre{background:#f6f6f6;padding:0.7rem;
overflow-x:auto;font-size:0.8rem}em{color:#444}"""


def wide_page(text: str, base: Path, title: str) -> str:
    """`markdown_to_html` with `title` first in the page's title and a wider column, for wide tables."""
    page = markdown_to_html(text, base)
    return page.replace("<title>", f"<title>{title} — ", 1).replace("max-width:60rem", "max-width:96rem", 1)


def markdown_to_html(text: str, base: Path) -> str:
    """A self-contained HTML page of the Markdown report (no scripts, no network, images inline)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(text)
    page = (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(TITLE)}</title>'
        f"<style>{CSS}</style></head><body>\n{body}</body></html>\n"
    )
    return _embed_images(page, base)
