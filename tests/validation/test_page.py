"""The report's page, rendered by headless Chromium (Debian's package ``chromium``; .ci/run
installs it): the page loads, every figure in it loads, and a screenshot is written beside the
report for a person to look at."""

import re

from tests.render import chromium, images


def test_page_renders_and_every_figure_loads(report, tmp_path):
    out, summary = report
    page = (out / "index.html").read_text()
    figures = re.findall(r"<img src='figures/([^']+)'", page)
    assert len(figures) >= 10 and all((out / "figures" / f).exists() for f in figures)
    # the header is for people: verdict counts and the machine as a list, not a raw dict
    assert "{'" not in page and "<dl>" in page and "not reproduced" in page
    count, broken = images(out / "index.html", tmp_path)
    assert count == len(figures)
    assert broken == "none", broken
    shot = out / "screenshot.png"
    proc = chromium([f"--screenshot={shot}", "--window-size=1280,9000",
                     (out / "index.html").as_uri()], tmp_path)
    assert proc.returncode == 0 and shot.exists() and shot.stat().st_size > 50_000
