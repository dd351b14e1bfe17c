"""``python -m spinlin``: the same as the ``spinlin`` console script (:mod:`spinlin.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
