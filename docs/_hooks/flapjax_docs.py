"""The docs' build hooks (mkdocs ``hooks:``) and their one griffe extension.

- ``<!-- config-reference: KIND [TABLE ...] -->`` in a page becomes the kind's config
  reference, rendered from its schema by :func:`flapjax.config.reference_markdown`; with
  ``| shipped: FILE`` at its end, a column gives the value that shipped config file sets where it
  differs from the default (what a file that leaves the key out gets);
- ``<!-- api: MODULE -->`` becomes the mkdocstrings block of a public module, its members
  being the module's ``__all__`` at run time (names resolved lazily are rendered from the
  module that defines them);
- every public symbol (each ``flapjax.<module>.__all__`` name, the public methods of public
  classes) must have a docstring, and every public module an API page: each miss is a
  warning, so ``mkdocs build --strict`` fails;
- math written ``$...$`` / ``$$...$$`` (pymdownx.arithmatex, generic mode) becomes MathML
  at build time (latex2mathml): no JavaScript, nothing fetched, it renders offline;
- a missing gallery figure (made by ``python docs/build.py``) is a warning, except with
  ``FLAPJAX_DOCS_FAST=1``, where a placeholder stands in (the CI test's fast build);
- :class:`SphinxRoles` (griffe): ``:func:`x``` in docstrings becomes a link where ``x`` is a
  documented public name, else inline code.
"""

from __future__ import annotations

import html
import importlib
import logging
import os
import re
from pathlib import Path

log = logging.getLogger("mkdocs.hooks.flapjax")

ROOT = Path(__file__).resolve().parents[2]
FAST = os.environ.get("FLAPJAX_DOCS_FAST") == "1"
_API = re.compile(r"^<!-- api: (flapjax(?:\.\w+)?) -->$", re.M)
_CFG = re.compile(r"^<!-- config-reference: (\w+)((?: \w+)*)(?: \| shipped: ([\w./-]+))? -->$", re.M)
_ROLE = re.compile(r":(?:py:)?(class|func|mod|data|meth|attr|obj|exc):`(~?)([\w.]+)(?:\(\))?`")


def public_modules() -> tuple[str, ...]:
    """``flapjax.<name>`` for every public submodule (``flapjax.__all__`` less ``__version__``)."""
    import flapjax

    return tuple(f"flapjax.{m}" for m in flapjax._SUBMODULES)


def public_names(module: str) -> list[str]:
    """The run-time ``__all__`` of a public module."""
    return list(importlib.import_module(module).__all__)


def defined_in(module: str, name: str) -> str:
    """The dotted path of the object that ``module.name`` is, where it is defined."""
    obj = getattr(importlib.import_module(module), name)
    mod, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    return f"{mod}.{qual}" if mod and qual and "<" not in qual else f"{module}.{name}"


def documented() -> set[str]:
    """Every identifier the API pages render: the public modules and their ``__all__`` names."""
    out = set()
    for m in public_modules():
        out.add(m)
        out.update(f"{m}.{n}" for n in public_names(m))
    return out


# --------------------------------------------------------------------------- griffe extension

_CODE = re.compile(r"(`+).*?\1", re.S)


def _units(text: str) -> str:
    """Escape the ``[`` of ``a [12] [s]``-style unit brackets (markdown reads ``[x] [y]`` as a link).

    Code spans and doctest lines are left as they are.
    """
    out = []
    for line in text.split("\n"):
        if line.lstrip().startswith((">>>", "...")) or "]" not in line:
            out.append(line)
            continue
        parts, last = [], 0
        for m in _CODE.finditer(line):
            parts.append(re.sub(r"\](\s?)\[", r"]\1\\[", line[last:m.start()]))
            parts.append(m.group(0))
            last = m.end()
        parts.append(re.sub(r"\](\s?)\[", r"]\1\\[", line[last:]))
        out.append("".join(parts))
    return "\n".join(out)


try:
    import griffe

    class SphinxRoles(griffe.Extension):
        """Rewrite Sphinx roles (``:class:`~a.b.C```) in docstrings into autorefs links or code."""

        def __init__(self):
            super().__init__()
            self._known = None

        def on_instance(self, *, obj, **kwargs):
            if obj.docstring is None:
                return
            obj.docstring.value = _units(obj.docstring.value)
            if ":`" not in obj.docstring.value:
                return
            if self._known is None:
                self._known = documented()
            module = obj.module.path if hasattr(obj, "module") else obj.path
            package = ".".join(p for p in module.split(".") if not p.startswith("_"))  # the public module
            obj.docstring.value = _ROLE.sub(lambda m: self._link(m, package), obj.docstring.value)

        def _link(self, m, package):
            tilde, target = m.group(2), m.group(3)
            label = target.rsplit(".", 1)[-1] if tilde else target
            for cand in (target, f"{package}.{target}", f"flapjax.{target}"):
                if cand in self._known:
                    return f"[`{label}`][{cand}]"
            return f"`{label}`"
except ImportError:  # pragma: no cover - the docs extra is not installed
    pass


# --------------------------------------------------------------------------- mkdocs hooks


def on_config(config, **kwargs):
    """Check the documentation coverage of every public symbol (a miss is a warning: strict fails)."""
    import griffe

    pages = {p.stem for p in (Path(config["docs_dir"]) / "api").glob("*.md")}
    loader = griffe.GriffeLoader(search_paths=[str(ROOT)])
    pkg = loader.load("flapjax")
    loader.resolve_aliases(implicit=False, external=False)
    for module in public_modules():
        short = module.split(".", 1)[1]
        if short not in pages:
            log.warning(f"public module {module} has no API page docs/api/{short}.md")
        for name in public_names(module):
            path = defined_in(module, name)
            try:
                obj = pkg[module.split(".", 1)[1]][name]
            except KeyError:
                obj = pkg[path.split(".", 1)[1]]
            obj = obj.final_target if obj.is_alias else obj
            where = f"{obj.relative_filepath}:{obj.lineno}"
            if not (obj.docstring and obj.docstring.value.strip()):
                log.warning(f"{module}.{name} ({obj.kind.value}, {where}) has no docstring")
            if obj.is_class:
                for mname, mem in obj.members.items():
                    if not mname.startswith("_") and not mem.is_alias and mem.is_function and not mem.docstring:
                        log.warning(f"{module}.{name}.{mname} ({obj.relative_filepath}:{mem.lineno}) has no docstring")
    return config


def _api_block(module: str) -> str:
    names = public_names(module)
    static, lazy = [], []
    for n in names:
        path = defined_in(module, n)
        (lazy if path.rsplit(".", 1)[0].startswith(module + "._") and _lazy(module, n) else static).append((n, path))
    lines = [f"::: {module}", "    options:", "      show_root_heading: true", "      heading_level: 1",
             "      members:"]
    lines += [f"        - {n}" for n, _ in static] or ["        []"]
    for n, path in lazy:
        lines += ["", f"::: {path}", "    options:", "      show_root_heading: true",
                  "      show_root_full_path: false", "      heading_level: 2"]
    return "\n".join(lines) + "\n"


def _lazy(module: str, name: str) -> bool:
    """``name`` is resolved by the module's ``__getattr__`` (not bound when the module is imported)."""
    return name not in vars(importlib.import_module(module))


def on_page_markdown(markdown, page, config, files, **kwargs):
    """Expand the config-reference and API markers."""
    from flapjax.config import reference_markdown

    def cfg(m):
        tables = tuple(m.group(2).split()) or None
        table = reference_markdown(m.group(1), tables)
        return _with_shipped(table, m.group(3)) if m.group(3) else table

    markdown = _CFG.sub(cfg, markdown)
    return _API.sub(lambda m: _api_block(m.group(1)), markdown)


_CELL = re.compile(r"(?<!\\)\|")


def _with_shipped(table: str, file: str) -> str:
    """The config reference ``table`` with a column after "default": the value ``file`` (a shipped
    config, relative to the repository) sets for a key where it differs from the default (bold);
    blank where the file sets none or the default's."""
    from flapjax.config import load_toml, toml_text

    raw = load_toml(ROOT / file)
    missing = object()

    def given(key: str):
        node = raw
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                return missing
            node = node[part]
        return node

    out = []
    for i, line in enumerate(table.rstrip("\n").split("\n")):
        cells = [c.strip() for c in _CELL.split(line)[1:-1]]
        if i == 0:
            cells[2] = "default"
            cells.insert(3, f"`{Path(file).name}`")
        elif i == 1:
            cells.insert(3, "---")
        else:
            v = given(cells[0].strip("`")) if "[]" not in cells[0] else missing
            shown = "" if v is missing else "`" + toml_text(v).replace("|", "\\|") + "`"
            cells.insert(3, "" if shown == cells[2] else f"**{shown}**" if shown else "")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


_MATH = re.compile(r'<(span|div) class="arithmatex">(.*?)</\1>', re.S)


def _mathml(m) -> str:
    from latex2mathml.converter import convert

    tag, tex = m.group(1), html.unescape(m.group(2)).strip()
    block = tag == "div"
    tex = tex[2:-2] if tex[:2] in ("\\(", "\\[") else tex.strip("$")
    try:
        out = convert(tex.strip(), display="block" if block else "inline")
    except Exception as e:  # noqa: BLE001 - latex2mathml raises many kinds
        log.warning(f"cannot convert math {tex!r}: {e}")
        return m.group(0)
    return f'<div class="math">{out}</div>' if block else out


def on_page_content(html_text, page, config, files, **kwargs):
    """LaTeX (arithmatex's generic output) to MathML."""
    return _MATH.sub(_mathml, html_text)


def on_files(files, config, **kwargs):
    """A gallery figure that ``docs/build.py`` has not made: a warning (a placeholder with FLAPJAX_DOCS_FAST=1)."""
    from mkdocs.structure.files import File

    docs = Path(config["docs_dir"])
    wanted = set()
    for md in docs.rglob("*.md"):
        for ref in re.findall(r"\]\(([^)\s]*gallery/figures/[\w.-]+\.png|figures/[\w.-]+\.png)\)", md.read_text()):
            wanted.add(os.path.normpath(md.parent.relative_to(docs) / ref))
    for uri in sorted(wanted):
        if files.get_file_from_path(uri) is None:
            if not FAST:
                log.warning(f"gallery figure {uri} is missing: `python docs/build.py` makes it")
            files.append(File.generated(config, uri, content=_placeholder_png()))
    return files


def _placeholder_png() -> bytes:
    """A 1 x 1 grey PNG."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    raw = zlib.compress(b"\x00\xcc\xcc\xcc")
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", raw) + chunk(b"IEND", b""))
