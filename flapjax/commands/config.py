"""``flapjax config show``: print a fully resolved config, defaults included.

The command a config belongs to is detected from its top-level tables: each
command module may define ``CONFIG_TABLES`` (tables that identify its configs)
and ``resolve_config(path) -> dict``. ``--command NAME`` overrides the detection.
"""

from __future__ import annotations

import json

HELP = "show the fully resolved config (defaults included, SI units) of any command's TOML"
EXAMPLE = "flapjax config show configs/linkage.toml"


def add_arguments(p):
    p.add_argument("action", choices=["show"], help="what to do")
    p.add_argument("config", nargs="?", default=None, help="TOML config (default: the shipped zhang2017.toml)")
    p.add_argument("--command", default=None, metavar="NAME",
                   help="the command the config is for (default: detected from its top-level tables)")


def resolvers() -> dict:
    """``{command: (CONFIG_TABLES, resolve_config)}`` for every command module that has both."""
    from ..cli import _load_commands

    out = {}
    for name, mod in _load_commands().items():
        fn = getattr(mod, "resolve_config", None)
        if callable(fn):
            out[name] = (tuple(getattr(mod, "CONFIG_TABLES", ())), fn)
    return out


def detect_command(raw: dict, file, table: dict) -> str:
    """The command a config is for, from its top-level tables.

    A table that only one command's ``CONFIG_TABLES`` name decides; otherwise the
    most specific command (fewest tables) whose tables cover the file's; anything
    else (no match, a mix of two commands, a tie) is a :class:`ConfigError`.
    """
    from ..config import ConfigError

    keys = set(raw)
    names = "|".join(table)
    if not keys:
        raise ConfigError(file, None, f"empty config: cannot tell which command it is for; pass --command {names}")
    owners: dict[str, list[str]] = {}
    for name, (tabs, _) in table.items():
        for t in tabs:
            owners.setdefault(t, []).append(name)
    unique = sorted({owners[k][0] for k in keys if len(owners.get(k, ())) == 1})
    if len(unique) == 1:
        return unique[0]
    if len(unique) > 1:
        raise ConfigError(file, None, f"mixes tables of the {' and '.join(unique)} configs; pass --command {names}")
    covering = sorted((len(tabs), name) for name, (tabs, _) in table.items() if keys <= set(tabs))
    if covering and (len(covering) == 1 or covering[0][0] < covering[1][0]):
        return covering[0][1]
    raise ConfigError(file, None, f"cannot tell which command this config is for (top-level tables "
                      f"{sorted(keys)}); pass --command {names}")


def run(args) -> int:
    from ..config import ConfigError, load_toml
    from ..io import jsonable

    table = resolvers()
    if args.command is not None and args.command not in table:
        raise ConfigError(args.config, "--command", f"no config for {args.command!r}; one of {sorted(table)}")
    name = args.command
    if name is None:
        name = "sweep" if args.config is None else detect_command(load_toml(args.config), args.config, table)
    resolved = table[name][1](args.config)
    print(json.dumps(jsonable(resolved), indent=2))
    from ..progress import info

    info(f"config show: resolved as a `flapjax {name}` config")
    return 0
