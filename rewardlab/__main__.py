"""``python -m rewardlab``: the same as the ``rewardlab`` command."""

import sys

from rewardlab.cli import main

if __name__ == "__main__":
    sys.exit(main())
