"""The ``hopper`` command (``command.py``), one module per subcommand over ``common.py``."""

from hopper_pin.cli.command import find_gait_main, main, plot_main, simulate_main, view_main

__all__ = ["find_gait_main", "main", "plot_main", "simulate_main", "view_main"]
