"""Shared helpers of the CLI happy-path tests (importable: tests/ is on sys.path, see conftest.py)."""

import hashlib


def snapshot(folder):
    """``{relative path: (mtime_ns, sha256)}`` of every file below ``folder``: equal snapshots mean
    that no file was written, replaced or removed."""
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(folder.rglob("*")) if p.is_file()}
