"""The documentation: the README is a front page whose links resolve; the API reference
lists every public name of the three packages; the site builds with warnings as errors, runs
every example, and renders in headless Chromium with every figure loaded."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import json
import os
import pkgutil
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.render import WINDOW, images, measure, rendered_math, screenshot

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"

if not (DOCS / "conf.py").is_file():      # an installed package without the checkout's docs
    pytest.skip("docs/ is not in this tree", allow_module_level=True)


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / "_ext" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_is_a_front_page_and_its_links_resolve():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) < 200
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert len(links) >= 10
    for link in links:
        assert "://" not in link, link            # the front page links into the tree
        assert (ROOT / link).exists(), link
    for command in ("pip install '.[test,docs]' && python -m pytest", "kinetic steady",
                    "particles ring", "python -m validation"):
        assert command in text


def _defined_names(name: str) -> set[str]:
    """Public names defined in a module, found without the docs' generator: functions and
    classes whose defining module is this one (through numba's py_func), and names that the
    module's source binds at top level by assignment (constants)."""
    module = importlib.import_module(name)
    out = set()
    for key, obj in vars(module).items():
        if key.startswith("_") or inspect.ismodule(obj):
            continue
        target = getattr(obj, "py_func", obj)
        if (inspect.isclass(target) or inspect.isfunction(target)) \
                and target.__module__ == name:
            out.add(key)
    source = inspect.getsource(module)
    for match in re.finditer(r"^([A-Za-z][A-Za-z0-9_]*)\s*(?::[^=\n]+)?=(?!=)", source,
                             re.MULTILINE):
        key = match.group(1)
        if key in vars(module) and not inspect.ismodule(vars(module)[key]):
            out.add(key)
    return out


def test_api_reference_lists_every_public_name(tmp_path):
    """Every public module (not private, not a numba kernel module) has a page with every
    public function and class it defines and every constant with a ``#:`` comment (a
    constant without one is left out, not shown with its type's docstring); the index
    gives each module's one-line summary."""
    apigen = _load("apigen")
    names = apigen.write(tmp_path)
    for pkg in ("kinetic", "particles", "validation"):
        found = {pkg} | {m.name for m in pkgutil.walk_packages(
            importlib.import_module(pkg).__path__, prefix=pkg + ".")}
        public = {n for n in found if not any(p.startswith("_") or p == "kernels"
                                              for p in n.split("."))}
        assert public == {n for n in names if n == pkg or n.startswith(pkg + ".")}
    assert not any("._" in n or ".kernels" in n for n in names)
    index = (tmp_path / "index.rst").read_text()
    missing, undocumented = [], []
    for name in names:
        assert f":doc:`{name} <{name}>`" in index
        row = index.split(f":doc:`{name} <{name}>`")[1].splitlines()[1]
        assert row.strip().startswith("- ") and len(row.strip()) > 12, (name, row)
        page = (tmp_path / f"{name}.rst").read_text()
        assert f".. automodule:: {name}" in page
        documented = apigen.documented_constants(name)
        module = importlib.import_module(name)
        for key in _defined_names(name):
            obj = getattr(getattr(module, key), "py_func", getattr(module, key))
            shown = re.search(rf"^\.\. auto(function|class|data):: {re.escape(name)}\."
                              rf"{re.escape(key)}$", page, re.MULTILINE)
            if inspect.isclass(obj) or inspect.isfunction(obj) or key in documented:
                if not shown:
                    missing.append(f"{name}.{key}")
            elif shown:
                undocumented.append(f"{name}.{key}")
    assert not missing, missing
    assert not undocumented, undocumented
    assert len(names) > 40


def _require(found: bool, what: str, env: str) -> None:
    if not found:
        if os.environ.get(env):
            pytest.fail(f"{env} is set but {what} is not installed")
        pytest.skip(f"{what} is not installed")


def test_site_builds_runs_every_example_and_renders(tmp_path):
    _require(importlib.util.find_spec("sphinx") is not None
             and importlib.util.find_spec("sphinx_gallery") is not None, "the docs extra",
             "REQUIRE_DOCS")
    # build from a copy, so that the checkout keeps no build products
    src = tmp_path / "docs"
    generated = {"_build", "auto_examples", "api", "validation.md", "benchmarks.md",
                 "sg_execution_times.rst", "report"}

    def products(folder: str, names: list[str]) -> set[str]:
        """The build's products at the top of docs/ (the guide has a validation.md too)."""
        return generated & set(names) if Path(folder) == DOCS else set()

    shutil.copytree(DOCS, src, ignore=products)
    (tmp_path / "CHANGELOG.md").write_text((ROOT / "CHANGELOG.md").read_text())
    out = tmp_path / "html"
    # every example runs, at small sizes (docs/_ext/example_args.py): the published build runs
    # them at full size
    env = dict(os.environ, GRANULAR_FPB_DOCS_EXAMPLES="small")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", str(src), str(out)], capture_output=True, text=True,
                          timeout=1800, env=env)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    examples = sorted(p.stem for p in (DOCS / "examples").glob("plot_*.py"))
    assert examples
    for stem in examples:
        page = out / "auto_examples" / f"{stem}.html"
        assert page.exists(), stem
        assert "sphx-glr-single-img" in page.read_text() or \
            "sphx-glr-multi-img" in page.read_text(), f"{stem} made no figure"
    # the API pages render their docstrings (napoleon): text, parameters and notes, with only
    # the docstrings' own ASCII blocks as code; no raw role, no built-in type's docstring
    for page in sorted((out / "api").glob("*.html")):
        html_text = page.read_text()
        body = html_text.split('<article class="bd-article">')[-1].split("</article>")[0]
        text = re.sub(r"<[^>]+>", "", body)
        # a docstring shown as a code block puts every entry's text in a <pre>; the rendered
        # ones keep code to the docstrings' own ASCII blocks, in a few entries
        entries = body.split('<dt class="sig')[1:]
        with_code = sum("<pre>" in e.split("</dd>")[0] for e in entries)
        assert len(entries) < 4 or with_code <= 0.5 * len(entries), (page.name, with_code)
        assert not re.search(r":(class|meth|func|mod|attr|data|obj):`", text), page.name
        assert "int([x]) -&gt; integer" not in body and "float(x=0" not in body, page.name
    # the math renders offline: MathJax is bundled with the site, not loaded from a CDN
        assert "cdn" not in (out / "index.html").read_text().lower()
    assert rendered_math(out / "index.html", tmp_path) >= 2
    assert rendered_math(out / "method.html", tmp_path) >= 20
    # no page a newcomer reads is longer than about 5,000 px in a laptop's window (1280 px)
    for page in (*sorted((out / "guide").glob("*.html")), out / "method.html",
                 out / "method_accuracy.html", out / "getting_started.html", out / "index.html"):
        height, _ = measure(page, tmp_path)
        assert height <= PAGE_HEIGHT, (page.name, height)
    validation = (out / "validation.html").read_text()
    stored = json.loads((DOCS / "_data" / "report" / "summary.json").read_text())
    assert "fingerprint" in validation and "Known failures" in validation
    # a page per group, linked from the validation page, with its figures and their captions
    group_pages = {g: (out / "report" / f"{g}.html").read_text() for g in stored["groups"]}
    for g, text in group_pages.items():
        assert f'href="report/{g}.html"' in validation, g
        assert len(re.findall("<img", text)) == len(stored["figures"].get(g, [])), g
        assert text.count("<figcaption") >= len(stored["figures"].get(g, [])), g
        assert sum(len(f) for f in stored["figures"].values()) >= 10
    _validation_page_at_a_glance(out, stored, tmp_path)
    # the guide's pages show their examples' figures (as many as their sources embed)
    guide = {f"guide/{p.stem}.html": p.read_text().count("](../auto_examples/images/")
             for p in (DOCS / "guide").glob("*.md")}
    assert sum(1 for n in guide.values() if n) >= 5, guide
    for page in ("index.html", "getting_started.html",
                 *(f"report/{g}.html" for g, f in stored["figures"].items() if f),
                 *(f"auto_examples/{s}.html" for s in examples),
                 *(g for g, n in guide.items() if n)):
        count, broken = images(out / page, tmp_path)
        assert broken == "none", (page, broken)
        if page != "index.html" and page != "getting_started.html":
            assert count >= max(1, guide.get(page, 0)), page


#: the longest page allowed, in CSS pixels at the width of :data:`tests.render.WINDOW`
PAGE_HEIGHT = 5500


def _near(image, rgb: str, tol: float = 3 / 255) -> int:
    """Pixels of ``image`` within ``tol`` of the CSS colour ``rgb`` ("rgb(r, g, b)")."""
    import numpy as np

    target = np.array([int(c) for c in re.findall(r"\d+", rgb)[:3]]) / 255
    return int((np.abs(image - target).max(axis=-1) <= tol).sum())


def _validation_page_at_a_glance(out: Path, stored: dict, tmp_path: Path) -> None:
    """The validation page's first screen, as a screenshot: the verdict counts in their
    colours (pass green, fail red) and the known-failures box begin in the first window;
    every figure on a group page has its caption right below it."""
    bad = [r for r in stored["rows"] if r["verdict"] in ("fail", "not reproduced", "error")]
    box = ".admonition.warning" if bad else ".admonition.tip"
    # the red badge of the worst verdict the report has (a report may have no fail but a
    # claim not reproduced)
    red = next((f".verdict-{v.replace(' ', '-')}" for v in ("fail", "not reproduced")
                if any(r["verdict"] == v for r in bad)), None)
    _, found = measure(out / "validation.html", tmp_path,
                       (box, ".verdict-pass", *((red,) if red else ())))
    assert found[box] is not None and int(found[box][0]) < WINDOW[1], found
    shot = screenshot(out / "validation.html", tmp_path, height=WINDOW[1])
    for verdict in (".verdict-pass", *((red,) if red else ())):
        top, background, _ = found[verdict]
        assert int(top) < WINDOW[1], (verdict, top)
        assert _near(shot, background) >= 100, (verdict, background)
    group = next(g for g, f in stored["figures"].items() if f)
    _, found = measure(out / "report" / f"{group}.html", tmp_path,
                       ("figure img", "figure figcaption"))
    img, caption = found["figure img"], found["figure figcaption"]
    assert img is not None and caption is not None and int(caption[0]) > int(img[0]), found


HISTORY = {
    "a date": r"\b20\d\d-\d\d-\d\d\b",
    "a commit hash": r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,12}\b",
    "a development round": r"\b(session|round) \d+\b|\b(first|second|third|fourth|fifth|sixth"
                           r"|seventh|eighth|ninth|tenth|eleventh|twelfth) (session|round)\b",
    "an issue label": r"\bissue #?\d+\b|\(issue:",
    "a superseded result": r"\bsuperseded\b|\(it was\b|\bwas fail\b",
}


def test_the_guide_carries_no_history():
    """Dates, commits, development rounds, issue labels and superseded results belong to
    CHANGELOG.md and the studies, not to the pages a newcomer reads."""
    pages = [*(DOCS / "guide").glob("*.md"), DOCS / "getting_started.md", DOCS / "method.md",
             DOCS / "method_accuracy.md", DOCS / "index.md"]
    found = []
    for page in pages:
        for n, line in enumerate(page.read_text().splitlines(), start=1):
            for what, pattern in HISTORY.items():
                if re.search(pattern, line, re.IGNORECASE):
                    found.append(f"{page.relative_to(DOCS)}:{n}: {what}: {line.strip()[:80]}")
    assert not found, "\n".join(found)


#: ASCII mathematics in an indented block of a page (a displayed equation not written as math)
ASCII_MATH = re.compile(r"\^\d|\bd/d|\bd\w+/d\w+\b|\bexp\(|\bsqrt\(|\bzeta\b|\bLambda\b|\bL_k\b")
#: the pages whose equations the docs write as math
MATH_PAGES = ("method", "guide/kinetic", "guide/phase_space", "guide/walls", "guide/cooling",
              "guide/clustering", "guide/clustering_md", "guide/linear_modes",
              "guide/fluctuations", "guide/particles", "guide/particles_ring")


def test_the_equations_are_written_as_math():
    """The guide's and the method's equations are MathJax (``$...$``, ``$$...$$``), and no
    indented block outside the command synopses holds an ASCII equation."""
    found = []
    for name in MATH_PAGES:
        assert "$" in (DOCS / f"{name}.md").read_text(), name
    for page in [*(DOCS / "guide").glob("*.md"), DOCS / "method.md", DOCS / "index.md",
                 DOCS / "getting_started.md"]:
        fenced = False
        for n, line in enumerate(page.read_text().splitlines(), start=1):
            if line.lstrip().startswith("```"):
                fenced = not fenced
                continue
            text = line.strip()
            if fenced or not line.startswith("    ") or \
                    re.match(r"(kinetic|particles|python|pip|dask|NUMBA|\[|--|#)", text):
                continue
            if ASCII_MATH.search(text):
                found.append(f"{page.relative_to(DOCS)}:{n}: {text[:80]}")
    assert not found, "\n".join(found)


def test_runtimes_quoted_by_help_are_the_stored_reports():
    """``python -m validation --help`` quotes validation/runtimes.json; the stored report the
    docs render is the one it describes (one source for the runtime)."""
    import json

    stored = json.loads((DOCS / "_data" / "report" / "summary.json").read_text())
    runtimes = json.loads((ROOT / "validation" / "runtimes.json").read_text())
    entry = runtimes[stored["mode"]]
    assert entry["runs"] == stored["runs"]
    assert abs(entry["runtime_s"] - stored["runtime_s"]) < 0.1
    assert entry["commit"] == stored["provenance"]["commit"]
    for page in (ROOT / "README.md", DOCS / "getting_started.md", DOCS / "guide" /
                 "validation.md"):
        assert not re.search(r"about \d+ (minutes|hours)|\d+ runs, about", page.read_text()), \
            page.name


def test_every_synopsis_in_the_guide_uses_options_its_command_has():
    """The command lines the guide pages show (``kinetic steady ...``, ``particles ring ...``,
    ``python -m validation ...``) use only options that the command's ``--help`` lists, so two
    pages cannot disagree with the command (or with each other) without a test failing."""
    import subprocess
    import sys

    commands = {"kinetic": [sys.executable, "-m", "kinetic"],
                "particles": [sys.executable, "-m", "particles"],
                "python -m validation": [sys.executable, "-m", "validation"]}
    helps: dict[tuple[str, str], str] = {}
    bad = []
    for page in sorted((DOCS / "guide").glob("*.md")) + [DOCS / "getting_started.md"]:
        for line in page.read_text().splitlines():
            if not line.startswith("    "):
                continue                    # only the indented (code) blocks
            text = line.strip()
            for prog, argv in commands.items():
                if not text.startswith(prog + " "):
                    continue
                rest = text[len(prog) + 1:].split()
                sub = rest[0] if rest and not rest[0].startswith("-") and prog != \
                    "python -m validation" else ""
                if sub.endswith((".toml", ".h5")) or sub.upper() == sub:
                    sub = ""
                code = text.split("#")[0]
                for alt in sub.split("|"):          # "ring|walls|dsmc": each of them
                    key = (prog, alt)
                    if key not in helps:
                        proc = subprocess.run([*argv, *([alt] if alt else []), "--help"],
                                              capture_output=True, text=True, timeout=300)
                        helps[key] = proc.stdout if proc.returncode == 0 else ""
                        if proc.returncode != 0:
                            bad.append(f"{page.name}: {prog} {alt} --help failed")
                    for flag in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", code):
                        if flag not in helps[key]:
                            bad.append(f"{page.name}: {prog} {alt}: {flag}")
    assert not bad, "\n".join(bad)
