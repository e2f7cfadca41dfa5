"""``flapjax cache info|clear``: the compilation cache folder (:mod:`flapjax.compilation`)."""

from __future__ import annotations

import json

HELP = "show or empty the compilation cache ($FLAPJAX_CACHE_DIR, else ~/.cache/flapjax)"
EXAMPLE = "flapjax cache info"


def add_arguments(p):
    p.add_argument("action", choices=["info", "clear"], help="info: folder, entries and size; clear: delete every entry")
    p.add_argument("--json", action="store_true", help="print the info as JSON")


def run(args) -> int:
    from ..compilation import cache_info, clear_cache

    info = clear_cache() if args.action == "clear" else cache_info()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    mb = lambda d: d["bytes"] / 1e6  # noqa: E731
    verb = "cleared" if args.action == "clear" else "holds"
    print(f"{info['dir']} {verb} {info['programs']['entries']} traced programs ({mb(info['programs']):.1f} MB) and "
          f"{info['xla']['entries']} compiled programs ({mb(info['xla']):.1f} MB)"
          + ("" if info["enabled"] or args.action == "clear" else "; the cache is off (FLAPJAX_NO_CACHE or --no-cache)"))
    return 0
