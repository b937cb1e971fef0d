"""``python -m helpers COMMAND ...``: the same command line as ``gymbar`` (:mod:`helpers.cli`)."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
