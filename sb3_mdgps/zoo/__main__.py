"""``python -m sb3_mdgps.zoo``: see :mod:`sb3_mdgps.zoo.cli`."""

import sys

from sb3_mdgps.zoo.cli import main

sys.exit(main())
