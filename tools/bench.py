"""Every performance figure of warp_rover in one run: ``warp-rover bench`` as a script.

    python tools/bench.py [--quick] [--out FILE.json] [--scenes NAME ...]

See ``warp_rover.bench.run_bench`` for what is measured.
"""

from __future__ import annotations

import sys

from warp_rover.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
