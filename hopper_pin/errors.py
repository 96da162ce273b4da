"""Errors shared by the model layer."""


class HopperModelError(ValueError):
    """A robot file or parameter that cannot make a valid hopper; the message is one line."""


class InputError(ValueError):
    """An argument of the library or the command line that is out of range or malformed; the
    message is one line naming the argument and what would be right."""


__all__ = ["HopperModelError", "InputError"]
