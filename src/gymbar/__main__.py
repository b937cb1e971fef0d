"""``python -m gymbar COMMAND ...``: the same command line as ``gymbar`` (:mod:`gymbar.cli`)."""
import sys

from gymbar.cli import main

if __name__ == "__main__":
    sys.exit(main())
