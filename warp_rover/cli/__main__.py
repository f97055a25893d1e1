"""``python -m warp_rover.cli``: the same as the ``warp-rover`` console script."""

import sys

from . import main

sys.exit(main())
