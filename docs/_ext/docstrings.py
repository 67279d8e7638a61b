"""Docstrings as they are written: plain text with equations in ASCII (``v_i' = v_i -
(1+r)/2 g``, ``|g| < delta``, ``P(x, v, t)``), so each is shown as a literal block rather than
parsed as reStructuredText, where ``*``, ``|`` and backquotes have meanings of their own. The
first line stays a sentence (the summary)."""

from __future__ import annotations


def literal_docstring(app, what, name, obj, options, lines):
    """autodoc-process-docstring: keep the summary line, put the rest in a literal block."""
    if not lines:
        return
    summary = []
    while lines and lines[0].strip():
        summary.append(lines.pop(0))
    body = lines[:]
    lines[:] = []
    text = " ".join(s.strip() for s in summary)
    lines.append("::")
    lines.append("")
    lines.extend("    " + s for s in [text, *([""] + body if any(b.strip() for b in body)
                                                 else [])])
    lines.append("")


def setup(app):
    app.connect("autodoc-process-docstring", literal_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
