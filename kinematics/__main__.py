"""Entry point of ``python -m kinematics``."""

import sys

from kinematics.cli import main

sys.exit(main())
