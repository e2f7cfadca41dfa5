"""Config loading: TOML -> validated, SI-unit Python values.

This is the only place where units are converted. A schema is a nested ``dict``
whose leaves are :class:`Field` objects (or ``[schema]`` for an array of
tables). Values in a TOML file may be bare numbers, in the unit the field
documents, or strings with explicit units (``"47 mm"``, ``"0.0588 N*m/rad"``),
converted with `pint`.

User errors raise :class:`ConfigError`, which the CLI turns into a single line
``error: FILE: KEY: PROBLEM`` and exit code 2.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import hashlib
import json
import os
import re
import tomllib
from pathlib import Path
from typing import Any, Callable

__all__ = [
    "toml_text",
    "reference_markdown",
    "schema_reference",
    "ConfigError",
    "Field",
    "configs_dir",
    "default_config_path",
    "load_toml",
    "deep_merge",
    "validate",
    "config_hash",
    "to_si",
    "Kind",
    "Config",
    "kinds",
    "get_kind",
    "load",
    "resolve",
    "detect_kind",
]


class ConfigError(Exception):
    """A user error in a config: names the file, the dotted key and the problem."""

    def __init__(self, file: str | os.PathLike | None, key: str | None, problem: str):
        self.file = str(file) if file is not None else "<config>"
        self.key = key or "<root>"
        self.problem = problem
        super().__init__(f"{self.file}: {self.key}: {problem}")


@functools.lru_cache(maxsize=1)
def _ureg():
    import pint

    ureg = pint.UnitRegistry()
    return ureg


def to_si(value: Any, unit: str | None, si: str | None, *, file=None, key=None) -> float:
    """Convert a bare number (in ``unit``) or a string with units to ``si``.

    Arguments:
        value: a number, or a string such as ``"47 mm"``.
        unit: the unit a bare number is read in (``None``: dimensionless).
        si: the SI unit to convert to (``None``: same as ``unit``).

    Returns:
        The magnitude in ``si`` as a Python float.
    """
    if isinstance(value, bool):
        raise ConfigError(file, key, f"expected a number, got boolean {value!r}")
    if unit is not None and " or " in unit and si is None:
        # a unit that depends on another key ("V or A"): accept any alternative here;
        # the caller converts again once it knows which one applies
        alternatives = unit.split(" or ")
        for alt in alternatives[:-1]:
            try:
                return to_si(value, alt, None, file=file, key=key)
            except ConfigError:
                pass
        try:
            return to_si(value, alternatives[-1], None, file=file, key=key)
        except ConfigError as e:
            raise ConfigError(file, key, e.problem.replace(f"with {alternatives[-1]}", f"with {unit}"))
    ureg = _ureg()
    target = si if si is not None else unit
    if isinstance(value, (int, float)):
        if unit is None or target is None or unit == target:
            return float(value)
        return float(ureg.Quantity(float(value), unit).to(target).magnitude)
    if isinstance(value, str):
        try:
            q = ureg.Quantity(value)
        except Exception:
            raise ConfigError(file, key, f"cannot parse {value!r} as a number with units")
        if isinstance(q, (int, float)):
            return to_si(float(q), unit, si, file=file, key=key)
        if q.unitless:
            return to_si(float(q.magnitude), unit, si, file=file, key=key)
        if target is None:
            if not q.dimensionless:
                raise ConfigError(file, key, f"expected a dimensionless number, got {value!r}")
            return float(q.to("dimensionless").magnitude)
        try:
            return float(q.to(target).magnitude)
        except Exception:
            raise ConfigError(
                file, key, f"units of {value!r} are not compatible with {unit or target}"
            )
    raise ConfigError(file, key, f"expected a number, got {type(value).__name__} {value!r}")


@dataclasses.dataclass(frozen=True)
class Field:
    """One config leaf.

    Arguments:
        kind: ``float``, ``int``, ``str``, ``bool`` or ``list`` (list of floats).
        default: the default value (``REQUIRED`` if the key must be given).
        unit: unit of a bare number in the file (documentation and conversion).
        si: SI unit the value is converted to (defaults to ``unit``).
        positive: value must be > 0.
        nonnegative: value must be >= 0.
        min, max: inclusive bounds (in SI units).
        below: an exclusive upper bound (in SI units), e.g. a stop angle below 180 deg.
        choices: allowed values for ``str`` and ``int`` fields.
        doc: one-line description for the config reference.
    """

    kind: type = float
    default: Any = None
    unit: str | None = None
    si: str | None = None
    positive: bool = False
    nonnegative: bool = False
    min: float | None = None
    max: float | None = None
    below: float | None = None
    choices: tuple | None = None
    doc: str = ""
    required: bool = False
    allow_empty: bool = False  # a list: [] is a valid value (e.g. "not a design variable")

    def parse(self, value, *, file, key):
        """Check and convert one given value to SI (raises :class:`ConfigError` naming ``file`` and ``key``)."""
        if self.kind is str:
            if not isinstance(value, str):
                raise ConfigError(file, key, f"expected a string, got {value!r}")
            if self.choices is not None and value not in self.choices:
                raise ConfigError(file, key, f"must be one of {list(self.choices)}, got {value!r}")
            return value
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(file, key, f"expected true or false, got {value!r}")
            return value
        if self.kind is list:
            if self.allow_empty and value == []:
                return []
            if not isinstance(value, list) or not value:
                raise ConfigError(file, key, f"expected a non-empty list of numbers, got {value!r}")
            return [self._check(to_si(v, self.unit, self.si, file=file, key=key), file, key, v) for v in value]
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(file, key, f"expected an integer, got {value!r}")
            if self.choices is not None and value not in self.choices:
                raise ConfigError(file, key, f"must be one of {list(self.choices)}, got {value!r}")
            return int(self._check(value, file, key))
        x = to_si(value, self.unit, self.si, file=file, key=key)
        return self._check(x, file, key, value)

    def _check(self, x, file, key, raw=None):
        import math

        u = self.si or self.unit
        u = f" {u}" if u and " or " not in u else ""
        got = f"{_num(x)}{u}" if math.isfinite(x) else repr(x)
        if raw is not None and not isinstance(raw, bool) and (isinstance(raw, str) or (self.si and self.si != self.unit)):
            shown = repr(raw) if isinstance(raw, str) else f"{raw:g}{' ' + self.unit if self.unit else ''}"
            got = f"{shown} (= {got})"
        if not math.isfinite(x):
            raise ConfigError(file, key, f"must be finite, got {got}")
        if self.positive and not x > 0:
            raise ConfigError(file, key, f"must be positive, got {got}")
        if self.nonnegative and not x >= 0:
            raise ConfigError(file, key, f"must be non-negative, got {got}")
        if self.min is not None and x < self.min:
            raise ConfigError(file, key, f"must be >= {self._bound(self.min)}, got {got}")
        if self.max is not None and x > self.max:
            raise ConfigError(file, key, f"must be <= {self._bound(self.max)}, got {got}")
        if self.below is not None and not x < self.below:
            raise ConfigError(file, key, f"must be < {self._bound(self.below)}, got {got}")
        return x

    def _bound(self, b: float) -> str:
        """A bound (SI) as a message gives it: in the key's unit, with its SI value where that differs."""
        si = self.si or self.unit
        if si is None or " or " in si:
            return _num(b)
        if self.unit and self.si and self.unit != self.si:
            shown = float(_ureg().Quantity(b, self.si).to(self.unit).magnitude)
            return f"{shown:g} {self.unit} (= {b:g} {self.si})"
        return f"{_num(b)} {si}"


def _num(x) -> str:
    """A number for a message: an integer in full (``100000000``), else ``:g``."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def configs_dir() -> Path:
    """The folder of shipped configs (``$FLAPJAX_CONFIGS`` or the repo's ``configs/``)."""
    env = os.environ.get("FLAPJAX_CONFIGS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parent.parent / "configs"


def default_config_path(name: str) -> Path:
    """Path of a shipped config by stem, e.g. ``"zhang2017"``."""
    p = configs_dir() / f"{name}.toml"
    if not p.exists():
        raise ConfigError(p, None, "shipped default config not found (is flapjax installed with `pip install -e .`?)")
    return p


def load_toml(path: str | os.PathLike) -> dict:
    """Read a TOML file; a missing file or a syntax error is a :class:`ConfigError`."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(path, None, "file not found")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(path, None, f"invalid TOML: {e}")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(path, None, f"cannot read: {e}")


def deep_merge(base: dict, override: dict) -> dict:
    """Merge ``override`` into a copy of ``base``; tables merge, everything else replaces."""
    out = copy.deepcopy(base)
    for k, v in override.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _bare(key: str) -> str:
    """A key as TOML writes it: bare if it can be, else quoted."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key, ensure_ascii=False)


def _suggest(key: str, options) -> str:
    m = difflib.get_close_matches(key, list(options), n=1, cutoff=0.6)
    return f" (did you mean {m[0]!r}?)" if m else ""


def validate(raw: dict, schema: dict, *, file=None, prefix: str = "") -> dict:
    """Validate ``raw`` against ``schema`` and convert to SI.

    Arguments:
        raw: the parsed TOML table (defaults already merged in, if wanted).
        schema: nested dict of :class:`Field`, sub-schemas, or ``[schema]`` for an
            array of tables.
        file: the file name used in error messages.

    Returns:
        A nested dict with every schema key present (defaults filled in), in SI.
    """
    if not isinstance(raw, dict):
        raise ConfigError(file, prefix.rstrip(".") or None, f"expected a table, got {raw!r}")
    out = {}
    for k in raw:
        if k not in schema:
            raise ConfigError(file, prefix + _bare(str(k)), "unknown key" + _suggest(str(k), schema))
    for k, spec in schema.items():
        key = prefix + k
        if isinstance(spec, Field):
            if k in raw:
                out[k] = spec.parse(raw[k], file=file, key=key)
            elif spec.required:
                raise ConfigError(file, key, "missing required key")
            elif spec.default is None:
                out[k] = None
            else:  # a default is read exactly like a given value: in the key's unit, converted to SI
                out[k] = spec.parse(copy.deepcopy(spec.default), file=file, key=key)
        elif isinstance(spec, list):
            (sub,) = spec
            if k not in raw:
                raise ConfigError(file, key, "missing required key")
            items = raw[k]
            if not isinstance(items, list) or not items:
                raise ConfigError(file, key, "expected a non-empty array of tables")
            out[k] = [validate(it, sub, file=file, prefix=f"{key}[{i}].") for i, it in enumerate(items)]
        elif isinstance(spec, dict):
            out[k] = validate(raw.get(k, {}), spec, file=file, prefix=key + ".")
        else:  # pragma: no cover - schema bug
            raise TypeError(f"bad schema entry at {key}")
    return out


def config_hash(resolved: dict) -> str:
    """A stable SHA-256 of a resolved config (for provenance)."""
    blob = json.dumps(resolved, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()


# --------------------------------------------------------------------------- the one loader


@dataclasses.dataclass(frozen=True)
class Kind:
    """One kind of config (one per study): its schema, shipped defaults and checks.

    Arguments:
        name: the kind (``"sweep"``, ``"linkage"``, ...), also the CLI command that runs it.
        schema: the nested :class:`Field` schema (or a callable returning it).
        defaults: stems of the shipped TOMLs merged under a user file, in order.
        tables: top-level tables that identify a file of this kind (``config show``, routing).
        check: ``check(values, file)`` for combination rules; raises :class:`ConfigError`.
        prepare: ``prepare(defaults, user, file) -> raw``: the merge of the shipped and the
            user tables, where it is not a plain deep merge (e.g. ``meta.inherit = false``).
        design: the kind is a design problem that ``flapjax design`` runs.
    """

    name: str
    schema: Any
    defaults: tuple[str, ...] = ()
    tables: tuple[str, ...] = ()
    check: Callable | None = None
    prepare: Callable | None = None
    design: bool = False

    def get_schema(self) -> dict:
        """The kind's schema dict (calling ``schema`` where it is a callable)."""
        return self.schema() if callable(self.schema) else self.schema


@dataclasses.dataclass
class Config:
    """A resolved config: every key present, in SI (defaults converted like given values).

    Attributes:
        kind: its :class:`Kind` name.
        values: the nested dict.
        file: the file it came from (for messages and provenance; the shipped default when
            none was given).
    """

    kind: str
    values: dict
    file: str

    def __getitem__(self, key):
        return self.values[key]

    def __contains__(self, key):
        return key in self.values


# kind -> "module:attribute" of its Kind; imported on first use
_REGISTRY = {
    "sweep": "flapjax.actuator._config:KIND",
    "linkage": "flapjax.linkage._config:KIND",
    "hover": "flapjax.hover._config:KIND",
    "control": "flapjax.control._config:KIND",
    "design": "flapjax.design._config:KIND",
    "vehicle": "flapjax.vehicle._config:KIND",
    "vehicle_design": "flapjax.design.vehicle._config:KIND",
}


def get_kind(name: str) -> Kind:
    """The registered :class:`Kind` of this name."""
    import importlib

    if name not in _REGISTRY:
        raise ConfigError(None, "--command", f"no config kind {name!r}; one of {sorted(_REGISTRY)}")
    mod, attr = _REGISTRY[name].split(":")
    return getattr(importlib.import_module(mod), attr)


def kinds() -> dict[str, Kind]:
    """Every registered config kind, by name."""
    return {name: get_kind(name) for name in _REGISTRY}


def load(kind: str, path: str | os.PathLike | None = None, overrides: dict | None = None, *,
         table: dict | None = None, source: str = "<dict>") -> Config:
    """The one config loader: shipped defaults, merge, validate, convert to SI, check.

    Arguments:
        kind: the config kind (see :func:`kinds`).
        path: a user TOML merged over the kind's shipped defaults (``None``: defaults only).
        overrides: a table merged last (e.g. from Python).
        table: a user table given in Python instead of ``path`` (read exactly like a file).
        source: the name that messages give a ``table``.

    Returns:
        A :class:`Config`.
    """
    k = get_kind(kind)
    raw: dict = {}
    file = None
    for stem in k.defaults:
        raw = deep_merge(raw, load_toml(default_config_path(stem)))
        file = default_config_path(stem)
    user = load_toml(path) if path is not None else copy.deepcopy(table or {})
    if path is not None:
        file = path
    elif table is not None:
        file = str(source)
    if k.prepare is not None:
        raw = k.prepare(raw, user, file)
    else:
        raw = deep_merge(raw, user)
    if overrides:
        raw = deep_merge(raw, overrides)
    values = validate(raw, k.get_schema(), file=file)
    if k.check is not None:
        k.check(values, file)
    return Config(kind, values, str(file) if file is not None else "<defaults>")


def resolve(kind: str, config) -> Config:
    """A :class:`Config` from a Config, a path, a raw dict or ``None`` (the shipped defaults)."""
    if isinstance(config, Config):
        if config.kind != kind:
            raise ConfigError(config.file, None, f"is a {config.kind!r} config, not {kind!r}")
        return config
    if isinstance(config, dict):
        return load(kind, table=config)
    return load(kind, config)


def _unknown(raw: dict, schema: dict) -> list[tuple[str, str, list]]:
    """The keys of ``raw`` (tables two levels deep) that ``schema`` does not know: (dotted key, the key, the
    keys known where it stands)."""
    out = []
    for k, v in raw.items():
        if k not in schema:
            out.append((_bare(str(k)), str(k), list(schema)))
            continue
        sub = schema[k]
        if isinstance(v, dict) and isinstance(sub, dict):
            out += [(f"{_bare(str(k))}.{_bare(str(kk))}", str(kk), list(sub)) for kk in v if kk not in sub]
    return out


def _fits(raw: dict, schema: dict) -> bool:
    """Every key of ``raw`` (tables two levels deep) is in ``schema``."""
    return not _unknown(raw, schema)


def detect_kind(raw: dict, file, among: tuple[str, ...] | None = None, hint: str | None = None) -> str:
    """The kind a raw config is for, from its top-level tables.

    A table that only one kind names decides; otherwise, among the kinds whose tables cover
    the file's, those whose schema knows every key in them, and of these the most specific
    (fewest tables). Where none of them knows every key, the first key that the closest kinds
    (fewest unknown keys) do not know is the error, with a did-you-mean from their keys.
    Anything else is a :class:`ConfigError`.

    Arguments:
        raw: the parsed TOML table; file: its name for messages; among: the kinds considered
            (default: all); hint: what a message that cannot tell advises (default: ``pass --command
            NAME``, for ``flapjax config show``).
    """
    table = {n: k.tables for n, k in kinds().items() if among is None or n in among}
    names = "|".join(table)
    hint = hint or f"pass --command {names}"
    keys = set(raw)
    if not keys:
        raise ConfigError(file, None, f"empty config: cannot tell which command it is for; {hint}")
    known = set().union(*(set(tabs) | set(get_kind(n).get_schema()) for n, tabs in table.items()))
    for k in raw:
        if k not in known:
            raise ConfigError(file, _bare(str(k)), "unknown key" + _suggest(str(k), sorted(known)))
    owners: dict[str, list[str]] = {}
    for name, tabs in table.items():
        for t in tabs:
            owners.setdefault(t, []).append(name)
    unique = sorted({owners[k][0] for k in keys if len(owners.get(k, ())) == 1})
    if len(unique) == 1:
        return unique[0]
    if len(unique) > 1:
        raise ConfigError(file, None, f"mixes tables of the {' and '.join(unique)} configs; {hint}")
    covering = sorted((len(tabs), name) for name, tabs in table.items() if keys <= set(tabs))
    if len(covering) > 1:  # several kinds name these tables: keep those whose schema knows every key in them
        misses = {name: _unknown(raw, get_kind(name).get_schema()) for _, name in covering}
        fits = [(n, name) for n, name in covering if not misses[name]]
        if not fits:  # a misspelt key: name it, with the closest key any of the closest kinds knows
            least = min(len(m) for m in misses.values())
            closest = [name for _, name in covering if len(misses[name]) == least]
            dotted, leaf, _ = misses[closest[0]][0]
            options = sorted({o for name in closest for d, _, opts in misses[name] if d == dotted for o in opts})
            raise ConfigError(file, dotted, "unknown key" + _suggest(leaf, options))
        covering = fits
    if covering and (len(covering) == 1 or covering[0][0] < covering[1][0]):
        return covering[0][1]
    raise ConfigError(file, None, f"cannot tell which command this config is for (top-level tables "
                      f"{sorted(keys)}); {hint}")


# the config reference's renderers (re-exported; their module imports this one's names above)
from ._config_reference import reference_markdown, schema_reference, toml_text  # noqa: E402
