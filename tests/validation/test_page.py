"""The report's page, rendered by headless Chromium (Debian's package ``chromium``; .ci/run
installs it): the page loads, every figure in it loads, and a screenshot is written beside the
report for a person to look at."""

import os
import re
import shutil
import subprocess

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]
CHECK = """<script>
window.addEventListener('load', () => {
  const images = Array.from(document.images);
  const broken = images.filter(i => !i.complete || i.naturalWidth === 0)
                       .map(i => i.getAttribute('src'));
  document.body.setAttribute('data-images', String(images.length));
  document.body.setAttribute('data-broken', broken.join(',') || 'none');
});
</script>"""


def _chromium(args, tmp_path):
    if CHROMIUM is None:
        if os.environ.get("REQUIRE_CHROMIUM"):
            pytest.fail("REQUIRE_CHROMIUM is set but chromium is not installed")
        pytest.skip("headless Chromium (Debian package chromium) is not installed")
    profile = tmp_path / "profile"
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=180)


def test_page_renders_and_every_figure_loads(report, tmp_path):
    out, summary = report
    page = (out / "index.html").read_text()
    figures = re.findall(r"<img src='figures/([^']+)'", page)
    assert len(figures) >= 10 and all((out / "figures" / f).exists() for f in figures)
    # the header is for people: verdict counts and the machine as a list, not a raw dict
    assert "{'" not in page and "<dl>" in page and "not reproduced" in page
    check = out / "_render_check.html"
    check.write_text(page.replace("</title>", "</title>" + CHECK, 1))
    proc = _chromium(["--virtual-time-budget=20000", "--dump-dom", check.as_uri()], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    images = re.search(r'data-images="(\d+)"', proc.stdout)
    broken = re.search(r'data-broken="([^"]*)"', proc.stdout)
    assert images and broken, proc.stdout[-2000:]
    assert int(images.group(1)) == len(figures)
    assert broken.group(1) == "none", broken.group(1)
    shot = out / "screenshot.png"
    proc = _chromium([f"--screenshot={shot}", "--window-size=1280,9000",
                      (out / "index.html").as_uri()], tmp_path)
    assert proc.returncode == 0 and shot.exists() and shot.stat().st_size > 50_000
