"""``python -m sitl``: the simulator process (see :mod:`sitl.runtime.server`)."""

import sys

from sitl.runtime.server import main

if __name__ == "__main__":
    sys.exit(main())
