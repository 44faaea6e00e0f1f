"""``python -m plant_sitl``: same as the ``plant-sitl`` console script."""

import sys

from plant_sitl.cli import main

sys.exit(main())
