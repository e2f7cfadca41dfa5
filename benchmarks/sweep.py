"""The benchmark of every subsystem; same as ``flapjax bench``.

    python benchmarks/sweep.py [--json] [--only CASES] [--quick] [--scipy-points N] [--max-wings N]
"""

import sys

from flapjax.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
