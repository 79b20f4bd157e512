"""The parts every viewer page shares: the HTML shell, its style, images, and a status element.

Pages are single files that open from disk with no server and no network: style and script are
inline, images are embedded as data URIs (or referenced beside the page when asked). Each page
carries a hidden ``#apvlm-status`` element that its script fills once the page has loaded (how
many images there are, how many decoded, how many rows are shown), so a headless browser's
``--dump-dom`` can check a page without a driver.
"""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

__all__ = ["esc", "image_src", "thumbnail_src", "page_html"]

_CSS = """
:root { --ok: #1a7f37; --bad: #c62828; --mid: #9a6700; --ink: #1f2328; --muted: #59636e; --line: #d1d9e0;
        --card: #fff; --bg: #f6f8fa; --accent: #1f6fd1; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: var(--ink);
       background: var(--bg); }
main { max-width: 1240px; margin: 0 auto; padding: 16px 20px 60px; }
h1 { font-size: 22px; margin: 4px 0 2px; } h2 { font-size: 17px; margin: 26px 0 8px; }
h3 { font-size: 15px; margin: 0 0 6px; } h4 { font-size: 13px; margin: 10px 0 4px; color: var(--muted); }
.sub { color: var(--muted); margin: 0 0 10px; }
.card { background: var(--card); border: 1px solid var(--line); border-radius: 8px; padding: 12px 14px; margin: 10px 0; }
.verdict { font-size: 16px; border-left: 6px solid var(--muted); }
.verdict.ok { border-left-color: var(--ok); } .verdict.bad { border-left-color: var(--bad); }
.badge { display: inline-block; padding: 1px 8px; border-radius: 10px; font-size: 12px; font-weight: 600;
         background: #eaeef2; color: var(--ink); white-space: nowrap; }
.badge.ok { background: #dafbe1; color: var(--ok); } .badge.bad { background: #ffebe9; color: var(--bad); }
.badge.mid { background: #fff8c5; color: var(--mid); }
table { border-collapse: collapse; background: var(--card); }
th, td { border: 1px solid var(--line); padding: 4px 8px; text-align: left; vertical-align: top; }
th { background: #eef1f4; font-weight: 600; } td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; }
.kv td:first-child { color: var(--muted); white-space: nowrap; }
.plots { display: flex; flex-wrap: wrap; gap: 14px; align-items: flex-start; }
.chart-card { display: inline-block; }
.plots figure { margin: 0; } figcaption { color: var(--muted); font-size: 12px; margin-top: 4px; max-width: 640px; }
svg.plot .gl { stroke: #e3e7eb; stroke-width: 1; } svg.plot .tick { font-size: 10px; fill: var(--muted); }
svg.plot .axis { font-size: 11px; fill: var(--muted); } svg.plot .grid line { stroke: #8c99a6; stroke-width: .8; opacity: .45; }
svg.plot .grid circle { fill: #8c99a6; opacity: .7; } svg.plot .steplabel { font-size: 11px; font-weight: 700; fill: #1f6fd1; }
svg.plot .goallabel { font-size: 9px; font-weight: 700; fill: #1a9641; } svg.plot .objlabel { font-size: 10px; fill: #57606a; }
svg.plot .goaltext { font-size: 11px; fill: #1a9641; font-weight: 600; } svg.plot .hometext { font-size: 11px; fill: #1f6fd1; }
.legend { display: flex; flex-wrap: wrap; gap: 14px; color: var(--muted); font-size: 12px; margin-top: 6px; }
.legend i { display: inline-block; width: 12px; height: 12px; border-radius: 6px; vertical-align: -2px; margin-right: 4px; }
.strip { display: flex; gap: 6px; overflow-x: auto; padding: 6px 0; position: sticky; top: 0; background: var(--bg); z-index: 2; }
.strip a { text-decoration: none; color: var(--ink); font-size: 12px; text-align: center; border: 2px solid transparent;
           border-radius: 6px; padding: 2px; }
.strip a:hover { border-color: var(--accent); }
.strip img { display: block; width: 96px; height: 72px; object-fit: cover; border-radius: 4px; }
.images { display: flex; flex-wrap: wrap; gap: 12px; } .images figure { margin: 0; flex: 1 1 380px; max-width: 600px; }
.images img { width: 100%; height: auto; border-radius: 4px; border: 1px solid var(--line); background: #ddd; }
.missing { padding: 40px; text-align: center; color: var(--bad); border: 1px dashed var(--bad); border-radius: 4px; }
pre { white-space: pre-wrap; word-break: break-word; background: #f6f8fa; border: 1px solid var(--line); border-radius: 6px;
      padding: 8px 10px; font: 12px/1.4 ui-monospace, SFMono-Regular, Menlo, monospace; max-height: 420px; overflow: auto; margin: 0; }
details { margin: 6px 0; } summary { cursor: pointer; color: var(--accent); }
.note { color: var(--mid); font-size: 12px; } .muted { color: var(--muted); }
.row2 { display: grid; grid-template-columns: 3fr 2fr; gap: 10px; } @media (max-width: 900px) { .row2 { grid-template-columns: 1fr; } }
.filters { display: flex; flex-wrap: wrap; gap: 12px; align-items: center; margin: 8px 0; }
.filters label { font-size: 13px; color: var(--muted); } select { font: inherit; padding: 2px 4px; }
tr.hidden { display: none; } th.sortable { cursor: pointer; } th.sortable:hover { text-decoration: underline; }
a { color: var(--accent); }
"""

_STATUS_JS = """
function apvlmStatus() {
  const imgs = Array.from(document.querySelectorAll('img.rec'));
  const loaded = imgs.filter(i => i.complete && i.naturalWidth > 0).length;
  const st = document.getElementById('apvlm-status');
  st.dataset.imagesTotal = imgs.length;
  st.dataset.imagesLoaded = loaded;
  st.dataset.imagesMinWidth = imgs.length ? Math.min(...imgs.map(i => i.naturalWidth)) : 0;
  const rows = document.querySelectorAll('#episodes tbody tr');
  st.dataset.rowsTotal = rows.length;
  st.dataset.rowsShown = Array.from(rows).filter(r => !r.classList.contains('hidden')).length;
  st.dataset.ready = 'yes';
}
window.addEventListener('load', apvlmStatus);
"""


def esc(value: object) -> str:
    """HTML-escape ``str(value)``; ``None`` becomes an empty string."""
    return "" if value is None else html.escape(str(value))


def image_src(path: Path, *, embed: bool, relative_to: Path) -> str | None:
    """The ``src`` of an image: a data URI when ``embed``, else a path relative to the page's folder.

    Returns:
        None when the file does not exist (the page then shows a "missing" box).
    """
    if not path.is_file():
        return None
    if embed:
        mime = "image/png" if path.suffix.lower() == ".png" else "image/jpeg"
        return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")
    return Path(os.path.relpath(path, relative_to)).as_posix()


def thumbnail_src(path: Path, *, embed: bool, relative_to: Path, width_px: int = 160) -> str | None:
    """A small JPEG data URI of an image when ``embed`` (so thumbnails do not double the page), else its path."""
    if not embed:
        return image_src(path, embed=False, relative_to=relative_to)
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.is_file() else None
    if image is None:
        return None
    h, w = image.shape[:2]
    small = cv2.resize(image, (width_px, max(1, round(h * width_px / w))), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return "data:image/jpeg;base64," + base64.b64encode(data.tobytes()).decode("ascii") if ok else None


def page_html(*, title: str, body: str, script: str = "") -> str:
    """A whole page: the shell, the shared style and status script, ``body`` and an extra ``script``."""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{_CSS}</style></head>\n<body><main>\n{body}\n"
        '<div id="apvlm-status" hidden></div>\n</main>\n'
        f"<script>{script}\n{_STATUS_JS}</script>\n</body></html>\n"
    )
