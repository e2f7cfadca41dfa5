"""Build the documentation site: the gallery figures, then ``mkdocs build --strict`` into ``site/``.

    python docs/build.py            # gallery scripts (quick settings), then the strict build
    python docs/build.py --fast     # no gallery scripts: existing figures, placeholders for missing ones
    python docs/build.py --serve    # build, then serve on http://127.0.0.1:8000 (rebuilds on edits)

The gallery scripts (``docs/gallery/*.py``) run as separate processes, in two lanes at once
(``LANES``: a script that reuses another's output runs after it in the same lane), each writing
its figures into ``docs/gallery/figures/`` (ignored by git). With ``--fast`` (or
``FLAPJAX_DOCS_FAST=1``) the docs hook stands a placeholder in for a missing figure instead of
failing the strict build; this is what the test suite builds.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GALLERY = ROOT / "docs" / "gallery"
FIGURES = GALLERY / "figures"
# lanes run concurrently; the scripts of one lane run in order (lqr_recovery reuses the hover cycle)
LANES = [["hover_limit_cycle", "lqr_recovery", "design_sweep", "vehicle"],
         ["actuator_sweep", "linkage_design", "codesign", "vehicle_design"]]


def _scripts_in_lanes() -> list[list[str]]:
    """``LANES`` plus any gallery script not named there (appended to the shorter lane)."""
    lanes = [list(lane) for lane in LANES]
    named = {s for lane in lanes for s in lane}
    for p in sorted(GALLERY.glob("*.py")):
        if p.stem not in named:
            min(lanes, key=len).append(p.stem)
    return lanes


def _run_lane(lane: list[str], env: dict) -> list[tuple[str, float, int, str]]:
    out = []
    for name in lane:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(GALLERY / f"{name}.py"), str(FIGURES)], cwd=ROOT, env=env,
                              capture_output=True, text=True)
        out.append((name, time.perf_counter() - t0, proc.returncode, proc.stdout + proc.stderr))
        if proc.returncode:
            break
    return out


def gallery(env: dict) -> bool:
    """Run every gallery script; print one line each; ``False`` if one failed."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    env = dict(env, MPLBACKEND="Agg")
    lanes = _scripts_in_lanes()
    with concurrent.futures.ThreadPoolExecutor(len(lanes)) as pool:
        results = [r for lane in pool.map(lambda lane: _run_lane(lane, env), lanes) for r in lane]
    ok = True
    for name, seconds, rc, log in results:
        print(f"gallery: {name:<20} {seconds:6.1f} s  {'ok' if rc == 0 else f'FAILED (exit {rc})'}")
        if rc:
            ok = False
            print("\n".join(log.splitlines()[-30:]), file=sys.stderr)
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="skip the gallery scripts (placeholders for missing figures)")
    ap.add_argument("--serve", action="store_true", help="then serve the site on 127.0.0.1:8000")
    ap.add_argument("--site-dir", default=None, help="output folder (default: site/)")
    args = ap.parse_args(argv)
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    t0 = time.perf_counter()
    if args.fast:
        env["FLAPJAX_DOCS_FAST"] = "1"
    elif not gallery(env):
        return 1
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml")]
    if args.site_dir:
        cmd += ["-d", str(Path(args.site_dir).resolve())]
    rc = subprocess.run(cmd, cwd=ROOT, env=env).returncode
    print(f"docs: {'built' if rc == 0 else 'FAILED'} in {time.perf_counter() - t0:.1f} s "
          f"-> {args.site_dir or ROOT / 'site'}")
    if rc or not args.serve:
        return rc
    return subprocess.run([sys.executable, "-m", "mkdocs", "serve", "--strict", "--no-livereload", "-a", "127.0.0.1:8000",
                           "-f", str(ROOT / "mkdocs.yml")], cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    sys.exit(main())
