"""The ``hopper`` command."""
