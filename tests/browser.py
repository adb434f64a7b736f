"""Open an offline HTML page in headless Chromium and read its images' load probe."""

import html
import json
import re
import shutil
import subprocess

import pytest


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def loaded_images(page, tmp_path, probe: str | None = None):
    """[name, natural width, natural height, complete] of every image of ``page`` after
    loading it in headless Chromium (the page's PROBE script), in a 1440 x 900 window; skips
    without Chromium. ``probe``: also the JSON the page wrote into that body attribute
    (returns both)."""
    exe = _chromium()
    if exe is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium); page not opened")
    proc = subprocess.run(
        [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000",
         "--window-size=1440,900", "--dump-dom",
         page.as_uri()], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    m = re.search(r'data-figures="([^"]*)"', proc.stdout)
    assert m, "the page's load probe did not run"
    sizes = json.loads(html.unescape(m.group(1)))
    if probe is None:
        return sizes
    m = re.search(rf'{probe}="([^"]*)"', proc.stdout)
    assert m, f"the page's {probe} probe did not run"
    return sizes, json.loads(html.unescape(m.group(1)))
