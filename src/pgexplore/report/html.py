"""The chapter-6 report: one offline HTML file, images embedded, SVG and data beside it."""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

from pgexplore.experiments.store import atomic_write_bytes

STYLE = """
body { font-family: Helvetica, Arial, sans-serif; max-width: 1100px; margin: 2em auto; color: #111;
       line-height: 1.4; padding: 0 1em; }
header { border-bottom: 2px solid #333; margin-bottom: 1.5em; }
section { border-bottom: 1px solid #ccc; padding: 1em 0; }
.claim { font-style: italic; }
.verdict { background: #f3f3f3; padding: .5em .8em; border-left: 4px solid #555; }
.holds { border-left-color: #009E73; } .partly { border-left-color: #E69F00; }
.does-not-hold { border-left-color: #D55E00; }
img { max-width: 100%; display: block; margin: .6em 0; }
figure { margin: .6em 0; } figcaption { font-size: .9em; color: #444; }
.graph img { max-width: 100%; height: auto; }
table { border-collapse: collapse; } td, th { padding: .2em .8em; border-bottom: 1px solid #ddd; }
"""

# Lets a headless browser report what loaded: every image's natural size in data-figures.
PROBE = """
window.addEventListener('load', function () {
  var sizes = Array.prototype.map.call(document.images, function (im) {
    return [im.getAttribute('data-name'), im.naturalWidth, im.naturalHeight, im.complete];
  });
  document.body.setAttribute('data-figures', JSON.stringify(sizes));
  // how far the widest image reaches past the page's text column (0 or less: it fits)
  var over = Math.max.apply(null, Array.prototype.map.call(document.images, function (im) {
    return im.getBoundingClientRect().right - document.body.getBoundingClientRect().right;
  }).concat([-1]));
  document.body.setAttribute('data-fit', JSON.stringify({over: over}));
});
"""


def _caption(path: Path) -> str | None:
    """The caption under a report image that its own title does not give: the transition
    graph's, and the animation's."""
    if path.stem.endswith("-graph"):
        return ("The MDP's transition graph (Definition 1.10): a point per action, an edge per "
                "successor with p and r; scaled to the page's width (the SVG beside it is the "
                "full size).")
    if path.suffix == ".gif":
        return "The rendered episode of the learned policy, animated (every 4th step)."
    return None


def _img(path: Path, rel=None) -> str:
    """The image embedded (with its caption, ``_caption``); ``rel(path)``: the page's link to a
    file beside it (a graph's full-size SVG)."""
    mime = {"png": "image/png", "gif": "image/gif", "svg": "image/svg+xml"}[path.suffix[1:]]
    data = base64.b64encode(path.read_bytes()).decode()
    img = (f'<img data-name="{html.escape(path.name)}" alt="{html.escape(path.name)}" '
           f'src="data:{mime};base64,{data}">')
    caption = _caption(path)
    if caption is None:
        return img
    if path.stem.endswith("-graph"):
        svg = path.with_suffix(".svg")
        link = (f" <a href='{html.escape(rel(svg))}'>Full-size SVG</a>."
                if svg.exists() and rel is not None else "")
        return (f"<figure class='graph'>{img}<figcaption>{html.escape(caption)}{link}"
                "</figcaption></figure>")
    return f"<figure>{img}<figcaption>{html.escape(caption)}</figcaption></figure>"


def write_report(path: Path, results: list, header: dict) -> Path:
    """Write ``path`` (atomic) from the figure results and the run header."""
    rel = lambda p: os.path.relpath(p, path.parent)  # noqa: E731
    rows = "".join(f"<tr><td><a href='#fig{r.spec.number}'>{r.spec.number}</a></td>"
                   f"<td>{html.escape(r.spec.caption)}</td><td>{r.holds}</td>"
                   f"<td>{html.escape(r.counts)}</td><td>{html.escape(r.built)}</td></tr>"
                   for r in results)
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>pgexplore: thesis chapter 6 reproduced</title><style>{STYLE}</style>"
             f"<script>{PROBE}</script></head><body>",
             "<header><h1>Chapter 6, reproduced with pgexplore</h1>",
             f"<p>pgexplore {html.escape(header['version'])} &middot; {html.escape(header['date'])}"
             f" &middot; {html.escape(header['machine'])} &middot; total {header['seconds']:.0f} s"
             f" &middot; this call: {html.escape(header['settings'])}</p>",
             "<p>Verdicts are measured on the data each figure was built from. Where the thesis' "
             "picture is not reproduced the verdict says so. Practical preset throughout (see "
             "each figure's data for the configs). The report holds every figure this directory "
             "has, built by this call or an earlier one (<code>--only</code> rebuilds some and "
             "keeps the rest): each says its counts, quick (fewer runs and episodes) or the "
             "thesis' full counts, and when it was built.</p>",
             "<table><tr><th>figure</th><th>caption</th><th>verdict</th><th>counts</th>"
             f"<th>built</th></tr>{rows}</table></header>"]
    for r in results:
        pngs = [p for p in r.images if p.suffix in (".png", ".gif")]
        svgs = [p for p in r.images if p.suffix == ".svg"]
        cls = r.holds.replace(" ", "-")
        links = " &middot; ".join([f"<a href='{html.escape(rel(p))}'>{html.escape(p.name)}</a>"
                                   for p in svgs] + [f"<a href='{html.escape(rel(r.data))}'>data</a>"])
        parts.append(
            f"<section id='fig{r.spec.number}'><h2>Figure {r.spec.number}: "
            f"{html.escape(r.spec.caption)}</h2>"
            f"<p class='claim'>Thesis: {html.escape(r.spec.claim)}</p>"
            + "".join(_img(p, rel) for p in pngs)
            + f"<p class='verdict {cls}'><b>{html.escape(r.holds)}</b>: {html.escape(r.verdict)}</p>"
            f"<p>{links} &middot; {html.escape(r.counts)} counts &middot; built "
            f"{html.escape(r.built)} in {r.seconds:.1f} s</p></section>")
    parts.append("</body></html>")
    atomic_write_bytes(path, "\n".join(parts).encode())
    return path
