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
