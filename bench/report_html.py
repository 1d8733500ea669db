"""report.html beside report.md: the same tables and figures in one page that a browser
reads offline, the figures embedded (Python-Markdown renders the Markdown)."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

import markdown

STYLE = """body { font-family: sans-serif; max-width: 1400px; margin: 2em auto; padding: 0 1em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; }
th { background: #eee; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
code { background: #f4f4f4; }"""


def _embedded(body: str, folder: Path) -> str:
    """Each <img src="NAME.png"> of the folder as a data URI, so the page stands alone."""
    def inline(m: re.Match) -> str:
        path = folder / html.unescape(m.group(2))
        if not path.is_file():
            return m.group(0)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'{m.group(1)}data:image/png;base64,{data}{m.group(3)}'
    return re.sub(r'(<img[^>]*src=")([^":]+\.png)(")', inline, body)


def write_html(md_text: str, folder: Path, title: str) -> Path:
    body = markdown.markdown(md_text, extensions=["tables"], output_format="html")
    page = (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title)}</title>\n<style>\n{STYLE}\n</style>\n</head>\n"
            f"<body>\n{_embedded(body, folder)}\n</body>\n</html>\n")
    path = folder / "report.html"
    path.write_text(page)
    return path
