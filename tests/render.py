"""Headless Chromium for the page tests (Debian's package ``chromium``; .ci/run installs it):
load a page and report how many images it has and which of them failed to load."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]
#: injected after <title>: once the page has loaded, the body carries the image count and the
#: sources of the broken images
CHECK = """<script>
window.addEventListener('load', () => {
  const images = Array.from(document.images);
  const broken = images.filter(i => !i.complete || i.naturalWidth === 0)
                       .map(i => i.getAttribute('src'));
  document.body.setAttribute('data-images', String(images.length));
  document.body.setAttribute('data-broken', broken.join(',') || 'none');
});
</script>"""


def chromium(args: list[str], tmp_path: Path) -> subprocess.CompletedProcess:
    """Run headless Chromium with ``args``; skip without it, fail if REQUIRE_CHROMIUM is set."""
    if CHROMIUM is None:
        if os.environ.get("REQUIRE_CHROMIUM"):
            pytest.fail("REQUIRE_CHROMIUM is set but chromium is not installed")
        pytest.skip("headless Chromium (Debian package chromium) is not installed")
    profile = tmp_path / "profile"
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=180)


def images(page: Path, tmp_path: Path) -> tuple[int, str]:
    """(images on the page, the sources of the broken ones or "none") as Chromium loads a
    copy of ``page`` with :data:`CHECK` injected, beside it (relative sources resolve)."""
    check = page.with_name("_render_check_" + page.name)
    check.write_text(page.read_text().replace("</title>", "</title>" + CHECK, 1))
    proc = chromium(["--virtual-time-budget=20000", "--dump-dom", check.as_uri()], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    count = re.search(r'data-images="(\d+)"', proc.stdout)
    broken = re.search(r'data-broken="([^"]*)"', proc.stdout)
    assert count and broken, proc.stdout[-2000:]
    return int(count.group(1)), broken.group(1)


#: no network: every http(s) request goes to a proxy that does not answer (file:// pages and
#: their local assets still load), as on a machine or cluster node offline
OFFLINE = ["--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]


def rendered_math(page: Path, tmp_path: Path) -> int:
    """The number of equations MathJax rendered on ``page`` (``mjx-container`` elements in
    the DOM after the scripts ran), loaded offline."""
    proc = chromium([*OFFLINE, "--virtual-time-budget=20000", "--dump-dom", page.as_uri()],
                    tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.count("<mjx-container")


#: the window the layout tests use: a laptop screen
WINDOW = (1280, 900)

#: injected after <title>: once the page has loaded, the body carries the page's height in CSS
#: pixels and, for the selectors of ``data-probe``, each element's top edge and colours
MEASURE = """<script>
window.addEventListener('load', () => {
  const b = document.body;
  b.setAttribute('data-height', String(document.documentElement.scrollHeight));
  const probes = (b.getAttribute('data-probe') || '').split('|').filter(s => s);
  const found = probes.map(sel => {
    const e = document.querySelector(sel);
    if (!e) return sel + '=absent';
    const s = getComputedStyle(e);
    return sel + '=' + Math.round(e.getBoundingClientRect().top + window.scrollY) + ';' +
           s.backgroundColor + ';' + s.color;
  });
  b.setAttribute('data-found', found.join('|') || 'none');
});
</script>"""


def measure(page: Path, tmp_path: Path, probes: tuple[str, ...] = ()) -> tuple[int, dict]:
    """(the page's height in CSS pixels in a :data:`WINDOW`-wide window, {selector: (top,
    background, colour)} of the first element each CSS selector in ``probes`` matches, or
    None when none does), as Chromium lays out a copy of ``page`` beside it, offline."""
    check = page.with_name("_measure_" + page.name)
    script = MEASURE.replace("const b = document.body;", "const b = document.body; "
                             f"b.setAttribute('data-probe', {'|'.join(probes)!r});")
    check.write_text(page.read_text().replace("</title>", "</title>" + script, 1))
    proc = chromium([*OFFLINE, f"--window-size={WINDOW[0]},{WINDOW[1]}",
                     "--virtual-time-budget=20000", "--dump-dom", check.as_uri()], tmp_path)
    check.unlink()
    assert proc.returncode == 0, proc.stderr[-2000:]
    height = re.search(r'data-height="(\d+)"', proc.stdout)
    found = re.search(r'data-found="([^"]*)"', proc.stdout)
    assert height and found, proc.stdout[-2000:]
    out: dict = {}
    for item in filter(None, found.group(1).split("|")):
        if item == "none":
            continue
        sel, _, rest = item.rpartition("=")
        out[sel] = None if rest == "absent" else tuple(rest.split(";"))
    return int(height.group(1)), out


def screenshot(page: Path, tmp_path: Path, height: int = WINDOW[1]):
    """The top ``height`` CSS pixels of ``page`` in a :data:`WINDOW`-wide window, offline, as
    an (height, width, 3) array of floats in [0, 1] (PNG read by matplotlib)."""
    import matplotlib.image

    png = tmp_path / f"{page.stem}.png"
    proc = chromium([*OFFLINE, f"--window-size={WINDOW[0]},{height}",
                     "--virtual-time-budget=20000", f"--screenshot={png}", page.as_uri()],
                    tmp_path)
    assert proc.returncode == 0 and png.exists(), proc.stderr[-2000:]
    return matplotlib.image.imread(png)[..., :3]
