"""``python -m hopper_pin.cli SUBCOMMAND ...``."""

import sys

from hopper_pin.cli.command import main

sys.exit(main())
