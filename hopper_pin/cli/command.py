"""The ``hopper`` command: ``simulate``, ``find-gait``, ``view``, ``plot``, ``continue``, ``atlas``,
``stabilize``; one module per command, each parsing its options into a frozen settings object
(``settings(args)``: every argument, robot and result file checked) and running it (``run``).

``hopper-simulate``, ``hopper-find-gait``, ``hopper-view`` and ``hopper-plot`` are aliases.
The commands own the process pools and the progress bars; the library is silent and serial.

Exit status: 0 success, 1 no result (a fall, no fixed point), 2 bad arguments, robot or result
file, or an OSError (a file, a server that does not start; one line on stderr), 3 an internal
error (one line; ``--debug`` shows the traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from hopper_pin._version import __version__
from hopper_pin.cli.common import NoResult, Parser, UsageError, one_line
from hopper_pin.errors import HopperModelError, InputError

COMMANDS = {
    "simulate": "hopper_pin.cli.simulate",
    "find-gait": "hopper_pin.cli.find_gait",
    "view": "hopper_pin.cli.view",
    "plot": "hopper_pin.cli.plot",
    "continue": "hopper_pin.cli.continue_branch",
    "atlas": "hopper_pin.cli.atlas",
    "stabilize": "hopper_pin.cli.stabilize",
}
"""Each subcommand's module: ``add_parser(subparsers)``, ``settings(args)`` and ``run(settings)``."""


@dataclass(frozen=True)
class Invocation:
    """A parsed and checked command line: the command's settings and what runs them."""

    command: str
    settings: Any
    run: Callable[[Any], int]


def parser() -> Parser:
    """The ``hopper`` parser with every subcommand (builds without importing the library)."""
    p = Parser(
        prog="hopper",
        description="Passive gaits of legged bodies from URDF: one-legged hoppers and bodies with several feet (hopper-pin).",
    )
    p.add_argument(
        "--version", action=_Version, nargs=0, help="show the version and the compiled core's status"
    )
    sub = p.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=Parser)
    for module in COMMANDS.values():
        importlib.import_module(module).add_parser(sub)
    return p


def parse(argv: Sequence[str]) -> Invocation:
    """``argv`` parsed and checked into the chosen command's settings: robot and result files
    read and checked, nothing run. Raises UsageError, InputError or HopperModelError."""
    args = parser().parse_args(list(argv))
    if getattr(args, "command", None) is None:
        raise UsageError(f"expected a subcommand: {', '.join(COMMANDS)}")
    module = importlib.import_module(args.module)
    return Invocation(args.command, module.settings(args), module.run)


def exit_status(name: str, action: Callable[[], int], debug: bool = False) -> int:
    """Run ``action``; its errors become one line on stderr (prefixed with ``name``) and the
    command's exit status (see the module's docstring)."""
    _quiet_broken_pool()
    try:
        return action()
    except (UsageError, HopperModelError, InputError) as exc:
        print(f"{name}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except NoResult as exc:
        print(f"{name}: {one_line(exc)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader of stdout went away (| head): nothing to say
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{name}: error: {one_line(where)}{one_line(exc.strerror or exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            raise
        first = one_line(exc)[:200]
        print(
            f"{name}: internal error: {type(exc).__name__}: {first} (a bug: rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 3


def main(argv: Sequence[str] | None = None, prog: str = "hopper") -> int:
    """Entry point of ``hopper SUBCOMMAND [options]``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        parser().print_help()
        return 2
    name = prog if prog != "hopper" or argv[0] not in COMMANDS else f"hopper {argv[0]}"

    def action() -> int:
        invocation = parse(argv)
        return invocation.run(invocation.settings)

    return exit_status(name, action, debug="--debug" in argv)


class _Version(argparse.Action):
    """``--version``: the version and whether the compiled core is there (loaded only then)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(f"{parser.prog} {__version__} ({core_status()})")
        parser.exit()


def core_status() -> str:
    """Whether the compiled core and its generated tier are available, in words."""
    from hopper_pin.engine import generated_unavailable, unavailable

    why = unavailable()
    if why is None:
        import pinocchio

        gen = generated_unavailable()
        tier = "generated code available" if gen is None else f"no generated code: {gen}"
        return f"compiled core on Pinocchio {pinocchio.__version__}; {tier}"
    return f"Python path only: {why}"


def _quiet_broken_pool() -> None:
    """After Ctrl-C ends a process pool's workers, the pool's thread (Python 3.11) marks every
    queued future broken, also those ``Executor.map`` has already cancelled, and dies printing
    InvalidStateError. That thread's end is expected then, and not shown."""
    from concurrent.futures import InvalidStateError

    previous = threading.excepthook
    if getattr(previous, "hides_broken_pool", False):  # main() ran before in this process
        return

    def hook(args: threading.ExceptHookArgs) -> None:
        if args.exc_type is InvalidStateError and "cancelled" in str(args.exc_value):
            return
        previous(args)

    hook.hides_broken_pool = True
    threading.excepthook = hook


def _alias(sub: str) -> Callable[[Sequence[str] | None], int]:
    def entry(argv: Sequence[str] | None = None) -> int:
        rest = list(sys.argv[1:] if argv is None else argv)
        if rest[:1] == ["--version"]:
            print(f"hopper-{sub} {__version__} ({core_status()})")
            return 0
        return main([sub, *rest], prog=f"hopper-{sub}")

    entry.__doc__ = f"Entry point of ``hopper-{sub}`` (``hopper {sub}``)."
    return entry


simulate_main = _alias("simulate")
find_gait_main = _alias("find-gait")
view_main = _alias("view")
plot_main = _alias("plot")
