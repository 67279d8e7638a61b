"""Docstrings rendered as numpydoc (napoleon's parser: parameters, returns, attributes,
notes), with their ASCII equations kept as written.

The docstrings write equations in ASCII (``v_i' = v_i - (1+r)/2 g``, ``|g| < delta``,
``a*b``), where reStructuredText gives ``*``, ``|``, a trailing ``_`` and the backslash
meanings of their own. Before napoleon reads a docstring, :func:`escape` escapes those
characters outside inline literals and roles (which keep their meaning: ``:class:`Grid```
still links)."""

from __future__ import annotations

import re

#: inline literals, roles and interpreted text, which keep their reST meaning
LITERAL = re.compile(r"(:[a-z]+(?::[a-z]+)?:`[^`]+`|``[^`]+``|`[^`]+`_{0,2})")
#: a list item's marker at the start of a line
BULLET = re.compile(r"^\s*(?:[*+-]|\d+\.) (?=\S)")
#: a numpydoc section header and its underline
SECTION = re.compile(r"^\s*-{3,}\s*$")


def escape(line: str) -> str:
    """``line`` with ``\\``, ``*``, ``|`` and word-final ``_`` escaped outside literals and
    roles."""
    bullet = BULLET.match(line)
    if bullet:                  # a list item's marker keeps its meaning
        return bullet.group(0) + escape(line[bullet.end():])
    parts = LITERAL.split(line)
    for i in range(0, len(parts), 2):
        p = parts[i].replace("\\", "\\\\").replace("*", "\\*").replace("|", "\\|")
        parts[i] = re.sub(r"(\w)_(?=\W|$)", r"\1\\_", p)
    return "".join(parts)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _content_indent(line: str) -> int:
    """Where a line's text starts: after its list marker, if it has one."""
    bullet = BULLET.match(line)
    return bullet.end() if bullet else _indent(line)


def literal_blocks(lines: list[str]) -> list[str]:
    """The docstrings' indented ASCII blocks (usage lines, equations, schemas: a block after
    a blank line, indented deeper than the paragraph before it) as literal blocks: a ``::``
    paragraph, which reST drops, goes before each one that does not follow a ``::`` already.
    A list that starts or ends right against a paragraph gets the blank line reST needs.
    Only before the first numpydoc section (whose descriptions are indented by design)."""
    out: list[str] = []
    last = None                 # the last non-blank line before the current blank run
    blank = False
    in_sections = False
    list_indent = None          # the indentation of the list being read, if any
    for i, line in enumerate(lines):
        if SECTION.match(line) and i > 0 and lines[i - 1].strip():
            in_sections = True
        if not line.strip():
            blank, list_indent = True, None
            out.append(line)
            continue
        if (blank and last is not None and not in_sections
                and _indent(line) > _content_indent(last)
                and not last.rstrip().endswith("::")):
            out += [" " * _content_indent(last) + "::", ""]
        elif (not blank and last is not None and not in_sections and BULLET.match(line)
              and not BULLET.match(last) and _indent(line) == _indent(last)):
            out.append("")      # a list that starts right under a paragraph line
        elif (not blank and list_indent is not None and not in_sections
              and not BULLET.match(line) and _indent(line) <= list_indent):
            out.append("")      # a paragraph that starts right under a list
        out.append(line)
        last, blank = line, False
        list_indent = _indent(line) if BULLET.match(line) else (
            list_indent if list_indent is not None and _indent(line) > list_indent else None)
    return out


#: numpydoc sections whose entries are ``name : type`` lines
ENTRY_SECTIONS = ("parameters", "other parameters", "attributes", "returns", "yields",
                  "raises", "warns", "keyword arguments")
ENTRY = re.compile(r"^(\s*)([\w*\\][\w*\\, ]*?) : (.+)$")


def entries_as_descriptions(lines: list[str]) -> list[str]:
    """The docstrings' one-line entries ``name : what it is`` (a description where numpydoc
    puts a type) as ``name`` with the description indented under it; an entry followed by an
    indented description keeps its type."""
    out: list[str] = []
    section = None
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if nxt.strip() and SECTION.match(nxt) and line.strip():
            section = line.strip().lower()
        m = ENTRY.match(line)
        described = nxt.strip() and _indent(nxt) > _indent(line)
        if section in ENTRY_SECTIONS and m and not described:
            out += [m.group(1) + m.group(2), m.group(1) + "    " + m.group(3)]
        else:
            out.append(line)
    return out


def render_docstring(app, what, name, obj, options, lines):
    """autodoc-process-docstring: escape (:func:`escape_docstring`), then numpydoc sections
    as parameters, attributes and notes (napoleon), for modules, classes and functions; the
    ``#:`` comments of constants and attributes stay text (napoleon would read their first
    clause as a type)."""
    escape_docstring(app, what, name, obj, options, lines)
    if what in ("module", "class", "exception", "function", "method", "classmethod",
                "staticmethod"):
        from sphinx.ext.napoleon import Config
        from sphinx.ext.napoleon.docstring import NumpyDocstring

        # attributes as a field list (:ivar:), not as directives that would describe the
        # members autodoc documents again
        config = Config(napoleon_google_docstring=False, napoleon_use_rtype=False,
                        napoleon_use_ivar=True)
        lines[:] = NumpyDocstring(entries_as_descriptions(lines), config, app, what, name,
                                  obj, options).lines()


def escape_docstring(app, what, name, obj, options, lines):
    """autodoc-process-docstring, before napoleon: escape every line but the section
    underlines and the literal blocks (the indented block after a line ending in ``::``;
    :func:`literal_blocks` marks the docstrings' indented ASCII blocks as such first)."""
    out, literal_at = [], None
    for line in literal_blocks(lines):
        if literal_at is not None and line.strip() and _indent(line) <= literal_at:
            literal_at = None
        if literal_at is not None or SECTION.match(line):
            out.append(line)
        else:
            out.append(escape(line))
        if literal_at is None and line.rstrip().endswith("::"):
            literal_at = _indent(line)
    lines[:] = out


def setup(app):
    app.connect("autodoc-process-docstring", render_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
