"""``python -m offboard``: same as the ``offboard`` console script."""

import sys

from offboard.cli import main

sys.exit(main())
