"""MkDocs hook: the case-file reference tables, generated from the schema at build time.

A page that holds the line ``<!-- case-reference -->`` gets it replaced (up to
``<!-- /case-reference -->``, if there is one: a note for readers of the
unbuilt page, e.g. on GitHub) by one table per case-file table: the top-level keys (``TOP_SCALARS``), every
``[table]`` of ``TABLES`` and every ``[[array]]`` of ``ARRAYS``, with each
field's key, type, default, allowed values or check, unit and description, all
read from the frozen dataclasses of :mod:`icepd.case` (``dataclasses.fields``
and the metadata ``_spec`` stores: ``kind``, ``check``, ``allowed``, ``doc``).
So the reference cannot list a key the schema does not have, or miss one it has.

Only names importable as ``from icepd.case import ...`` are used; importing
``icepd.case`` loads no numba.  The unit is the parenthesised unit a field's
``doc`` gives, e.g. ``(m)`` or ``(N/m^4: ...)``; the check is the message a
field's ``check`` returns (``must be > 0``), found by calling it on a probe value
of the field's type.

:func:`reference_markdown` is plain Python (no MkDocs import), so
``tests/test_docs.py`` checks it without building the site.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

MARKER = "<!-- case-reference -->"
END = "<!-- /case-reference -->"
SRC = Path(__file__).resolve().parents[2] / "src"

TYPE_NAMES = {int: "integer", float: "number", str: "string", bool: "true/false", list: "array", dict: "table"}
# probe values to call a field's check with: the check returns its message whatever the verdict
PROBES = {int: 1, float: 1.0, list: [0.0, 0.0], str: "", dict: {}, bool: True}
# SI unit symbols a doc string gives in parentheses: "(m)", "(m/s)", "(kg/m^3)", "(N/m^4: ...)", "(m, m, rad)"
_UNIT = r"(?:kg|Pa|rad|m|s|N|J)(?:\^-?\d)?(?:/(?:kg|Pa|m|s|N|J)(?:\^-?\d)?)*"
_UNITS = re.compile(rf"(?:^|(?<=\s))\(({_UNIT}(?:, {_UNIT})*)(?=[),;:])")


def _schema():
    if str(SRC) not in sys.path:  # this tree's schema, whatever icepd is installed elsewhere
        sys.path.insert(0, str(SRC))
    from icepd.case import ARRAYS, TABLES, TOP_SCALARS

    return TABLES, ARRAYS, TOP_SCALARS


def type_name(kind) -> str:
    """``kind`` (a type or a tuple of types) in TOML words: ``integer or number``."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if int in kinds and float in kinds:  # an integer is a number too: 1 and 1.0 both read
        kinds = tuple(k for k in kinds if k is not int)
    return " or ".join(dict.fromkeys(TYPE_NAMES.get(k, k.__name__) for k in kinds))


def units(doc: str) -> str:
    """The units a doc string names in parentheses, in order, without repeats: ``m/s, Pa, m, N``."""
    found = []
    for group in _UNITS.findall(doc or ""):
        found.extend(u for u in group.split(", ") if u not in found)
    return ", ".join(found)


def toml_value(value) -> str:
    """A default as it is written in a case file."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float):
        text = repr(value) if 1e-3 <= abs(value) < 1e5 or value == 0 else f"{value:.6g}"
        return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), text)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return str(value)


def default_text(f: dataclasses.Field) -> str:
    """``required``, the default as TOML, or ``—`` where the default is "not set" (None)."""
    if f.default is not dataclasses.MISSING:
        return "—" if f.default is None else f"`{toml_value(f.default)}`"
    if f.default_factory is not dataclasses.MISSING:
        return f"`{toml_value(f.default_factory())}`"
    return "**required**"


def check_text(f: dataclasses.Field) -> str:
    """The allowed values, or the message of the field's check (``must be >= 1``)."""
    meta = f.metadata
    if meta.get("allowed") is not None:
        return "one of " + ", ".join(f"`{toml_value(a)}`" for a in meta["allowed"])
    if meta.get("check") is None:
        return ""
    kinds = meta["kind"] if isinstance(meta["kind"], tuple) else (meta["kind"],)
    try:
        _, message = meta["check"](PROBES[kinds[0]])
    except Exception:  # a check the probe does not fit: say there is one
        return "checked"
    return _escape(message)


def _escape(text: str) -> str:
    """Plain text safe in a Markdown table cell."""
    text = text.replace("\\", "\\\\")
    for ch in "|*_[]`":
        text = text.replace(ch, "\\" + ch)
    return text.replace("<", "&lt;").replace(">", "&gt;")


def field_rows(cls) -> list[dict]:
    """One dict per field of the dataclass ``cls``: key, type, default, allowed, unit, doc."""
    rows = []
    for f in dataclasses.fields(cls):
        doc = f.metadata.get("doc", "")
        rows.append(
            {
                "key": f.name,
                "type": type_name(f.metadata["kind"]),
                "default": default_text(f),
                "allowed": check_text(f),
                "unit": units(doc),
                "doc": _escape(doc),
            }
        )
    return rows


def _table(rows: list[dict]) -> list[str]:
    lines = ["| key | type | default | allowed | unit | description |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| `{r['key']}` | {r['type']} | {r['default']} | {r['allowed']} | {r['unit']} | {r['doc']} |")
    return lines


def _class_doc(cls) -> str:
    doc = (cls.__doc__ or "").strip()
    # a dataclass without a docstring gets a generated signature "Name(a: int = ...)": not prose
    return "" if doc.startswith(cls.__name__ + "(") else " ".join(doc.split())


def reference_markdown(level: int = 2) -> str:
    """The reference tables as Markdown, headings at ``level``."""
    tables, arrays, top = _schema()
    h = "#" * level
    out = [f"{h} Top-level keys", "", "| key | type |", "|---|---|"]
    out += [f"| `{key}` | string |" for key in sorted(top)]
    for title, group in ((lambda n: f"[{n}]", tables), (lambda n: f"[[{n}]]", arrays)):
        for name, cls in group.items():
            out += ["", f"{h} `{title(name)}`", ""]
            doc = _escape(_class_doc(cls))
            if group is arrays:
                doc = (doc + " " if doc else "") + f"An array of tables: any number of `[[{name}]]` entries."
            if doc:
                out += [doc, ""]
            out += _table(field_rows(cls))
    return "\n".join(out) + "\n"


def fill(markdown: str) -> str:
    """``markdown`` with the reference tables in place of ``<!-- case-reference -->`` and, when it has one,
    everything up to ``<!-- /case-reference -->`` (a note for readers of the unbuilt page)."""
    if MARKER not in markdown:
        return markdown
    tables = reference_markdown()
    return re.sub(
        re.escape(MARKER) + r"(?:.*?" + re.escape(END) + r")?", lambda m: tables, markdown, count=1, flags=re.S
    )


def on_page_markdown(markdown: str, page, config, files) -> str:  # MkDocs event
    return fill(markdown)
