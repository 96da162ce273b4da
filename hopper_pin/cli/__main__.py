"""``python -m hopper_pin.cli SUBCOMMAND ...``."""

import sys

from hopper_pin.cli.main import main

sys.exit(main())
