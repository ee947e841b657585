"""``python -m formation``: the command line of :mod:`formation.cli`."""

import sys

from formation.cli import main

__all__: list[str] = []

if __name__ == "__main__":
    sys.exit(main())
