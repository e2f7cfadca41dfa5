"""The config reference: a kind's schema rendered as rows and as the docs' markdown table, and config values as
TOML writes them. Re-exported from :mod:`flapjax.config`."""

from __future__ import annotations

import json
import re

from .config import Field, _bare, deep_merge, default_config_path, get_kind, load_toml

__all__ = ["reference_markdown", "schema_reference", "toml_text"]


def schema_reference(schema: dict, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """Rows (key, unit, default, doc) documenting a schema, for README and ``config show``."""
    rows = []
    for k, spec in schema.items():
        key = prefix + k
        if isinstance(spec, Field):
            rows.append((key, spec.unit or "-", "required" if spec.required else repr(spec.default), spec.doc))
        elif isinstance(spec, list):
            rows.extend(schema_reference(spec[0], key + "[]."))
        else:
            rows.extend(schema_reference(spec, key + "."))
    return rows


def _md_text(text: str) -> str:
    """``text`` for a markdown table cell: ``*`` outside code spans escaped (``N*m`` is not emphasis)."""
    parts = re.split(r"(`[^`]*`)", text)
    return "".join(p if p.startswith("`") else p.replace("*", "\\*") for p in parts)


def toml_text(v) -> str:
    """A config value as TOML writes it (booleans lower case, floats short, strings quoted; ``None`` as "–"),
    as the config reference shows defaults and shipped values."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_text(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{}" if not v else "{" + ", ".join(f"{_bare(str(a))} = {toml_text(b)}" for a, b in v.items()) + "}"
    return "–" if v is None else str(v)


def reference_markdown(kind: str, tables: tuple[str, ...] | None = None) -> str:
    """The config reference of a kind as a markdown table (the docs' guide pages are built from it).

    One row per leaf of the kind's schema (arrays of tables as ``wings[].key``): the key, the unit
    of a bare number (``deg → rad``: given in deg, held in rad), the value a file that omits the key
    gets (the kind's shipped TOMLs merged in order, else the schema default; arrays of tables are
    replaced whole, so their keys show the schema default), the allowed values or bounds (bounds in
    the held unit), and the field's description.

    Arguments:
        kind: a registered kind (:func:`kinds`).
        tables: only these top-level tables, in this order (default: all, in schema order).

    Returns:
        The table as markdown text (header, separator, rows), ending in a newline.
    """
    k = get_kind(kind)
    schema = k.get_schema()
    shipped: dict = {}
    for stem in k.defaults:
        shipped = deep_merge(shipped, load_toml(default_config_path(stem)))
    if tables is None:
        tables = tuple(schema)

    show = toml_text

    def num(x) -> str:
        return str(int(x)) if float(x).is_integer() and abs(x) < 1e12 else f"{x:g}"

    def allowed(f: Field) -> str:
        u = f" {f.si or f.unit}" if (f.si or f.unit) and " or " not in (f.si or f.unit) else ""
        parts = []
        if f.choices is not None:
            parts.append(" \\| ".join(show(c) for c in f.choices))
        if f.positive:
            parts.append("> 0")
        if f.nonnegative:
            parts.append("≥ 0")
        if f.min is not None:
            parts.append(f"≥ {num(f.min)}{u}")
        if f.max is not None:
            parts.append(f"≤ {num(f.max)}{u}")
        if f.below is not None:
            parts.append(f"< {num(f.below)}{u}")
        return ", ".join(parts)

    def rows(sub: dict, raw, prefix: str, in_array: bool):
        for name, spec in sub.items():
            key = prefix + name
            given = raw.get(name) if isinstance(raw, dict) else None
            if isinstance(spec, Field):
                unit = spec.unit or "–"
                if spec.si and spec.si != spec.unit:
                    unit = f"{unit} → {spec.si}"
                if spec.required:
                    default = "required"
                else:
                    default = show(given if (given is not None and not in_array) else spec.default)
                shown = f"`{default}`" if default not in ("–", "required") else default
                cells = [f"`{key}`", unit.replace("*", "\\*"), shown, allowed(spec).replace("*", "\\*"),
                         _md_text(spec.doc)]
                yield "| " + " | ".join(c.replace("|", "\\|") if i != 3 else c for i, c in enumerate(cells)) + " |"
            elif isinstance(spec, list):
                yield from rows(spec[0], None, key + "[].", True)
            else:
                yield from rows(spec, given, key + ".", in_array)

    lines = ["| key | unit | default | allowed | meaning |", "| --- | --- | --- | --- | --- |"]
    for t in tables:
        lines.extend(rows({t: schema[t]}, shipped, "", False))
    return "\n".join(lines) + "\n"
