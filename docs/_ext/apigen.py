"""Write the API reference: one page per public module of ``kinetic``, ``particles`` and
``validation`` (not the private modules, whose names start with ``_``, nor the numba kernels
under ``kernels``, which the operators call), listing every public name the module defines
(functions, classes, and the module-level constants that have a ``#:`` comment of their own;
names without a leading underscore, defined in that module), and an index with each module's
one-line summary.

Run by ``docs/conf.py`` before each build; ``python docs/_ext/apigen.py OUTDIR`` writes the
pages alone."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from docstrings import escape  # noqa: E402

PACKAGES = ("kinetic", "particles", "validation")


def listed(name: str) -> bool:
    """A module of the reference: not private (a part starting with ``_``, ``__main__``
    included, which runs on import) and not a numba kernel module (``kernels``)."""
    return not any(part.startswith("_") or part == "kernels" for part in name.split("."))


def modules() -> list[str]:
    """Every module of the packages that the reference lists (:func:`listed`)."""
    out = []
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        out.append(pkg)
        for info in pkgutil.walk_packages(mod.__path__, prefix=pkg + "."):
            if listed(info.name):
                out.append(info.name)
    return sorted(out)


def documented_constants(name: str) -> set[str]:
    """The module-level names of ``name`` that carry a ``#:`` comment (their documentation)."""
    from sphinx.pycode import ModuleAnalyzer

    try:
        docs = ModuleAnalyzer.for_module(name).find_attr_docs()
    except Exception:  # noqa: BLE001 - no source: no documented constants
        return set()
    return {attr for (scope, attr), lines in docs.items() if scope == "" and
            any(line.strip() for line in lines)}


def summary(name: str) -> str:
    """The first sentence of a module's docstring (its first paragraph, on one line)."""
    doc = inspect.getdoc(importlib.import_module(name)) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    # relative targets (":mod:`.steady`") resolve from the module's page, not from the index
    return re.sub(r":(\w+):`~?\.([\w.]+)`", rf":\1:`{name}.\2`", first)


def _assigned_names(module) -> list[str]:
    """Module-level names bound by assignment in the module's own source."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return []
    names = []
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else \
            [node.target] if isinstance(node, ast.AnnAssign) else []
        for t in targets:
            if isinstance(t, ast.Name):
                names.append(t.id)
    return names


def public_names(name: str) -> dict[str, str]:
    """The public names a module defines, each with its kind: "class", "function" or
    "data". A function or class counts where it was defined (its ``__module__``, or that of
    the Python function under a numba dispatcher); a constant where it was assigned."""
    module = importlib.import_module(name)
    out: dict[str, str] = {}
    for key, obj in vars(module).items():
        if key.startswith("_"):
            continue
        target = getattr(obj, "py_func", obj)
        if inspect.isclass(target) or inspect.isfunction(target):
            if getattr(target, "__module__", None) == name:
                out[key] = "class" if inspect.isclass(target) else "function"
    documented = documented_constants(name)
    for key in _assigned_names(module):
        if not key.startswith("_") and key not in out and key in vars(module) \
                and not inspect.ismodule(vars(module)[key]) and key in documented:
            out[key] = "data"
    return dict(sorted(out.items()))


def page(name: str) -> str:
    """The reST page of one module."""
    title = f"``{name}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {name}", "   :no-members:", ""]
    for key, kind in public_names(name).items():
        lines += [f".. auto{kind}:: {name}.{key}", ""]
        if kind == "class":
            lines[-1:-1] = ["   :members:", "   :undoc-members:"]
    return "\n".join(lines) + "\n"


def write(outdir: str | Path) -> list[str]:
    """Write api/<module>.rst for every module and the api/index.rst that lists them;
    returns the module names."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    names = modules()
    for name in names:
        text = page(name)
        path = outdir / f"{name}.rst"
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
    index = ["API reference", "=============", "",
             "Every public name of the three packages, one page per module, from the "
             "docstrings. ``kinetic`` is the kinetic solver, ``particles`` the particle codes "
             "(they never import each other), ``validation`` the report that compares them. "
             "The numba kernels (``kinetic.kernels``, ``particles.kernels``) are the "
             "operators' internals and are documented in their source.", ""]
    for pkg in PACKAGES:
        mine = [n for n in names if n == pkg or n.startswith(pkg + ".")]
        index += [pkg, "-" * len(pkg), "", ".. list-table::", "   :widths: 30 70", ""]
        for n in mine:
            index += [f"   * - :doc:`{n} <{n}>`",
                      f"     - {escape(summary(n)) or '(no summary)'}"]
        index += ["", ".. toctree::", "   :hidden:", "   :maxdepth: 1", ""]
        index += [f"   {n}" for n in mine]
        index.append("")
    (outdir / "index.rst").write_text("\n".join(index))
    return names


if __name__ == "__main__":
    write(sys.argv[1] if len(sys.argv) > 1 else "api")
