"""Errors shared by the model layer."""


class HopperModelError(ValueError):
    """A robot file or parameter that cannot make a valid hopper; the message is one line."""
