"""The command-line reference as reStructuredText, written from an argparse parser (the
``hopper`` parser, ``hopper_pin.cli.command.parser()``): one section per subcommand with every
option, its default and its help. Standard library only, so that ``tests/test_docs.py`` checks it
without Sphinx; ``hopper_cli.py`` is the Sphinx directive that parses it."""

from __future__ import annotations

import argparse


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Each subcommand's parser by name (aliases left out)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            seen, found = set(), {}
            for name, sub in action.choices.items():
                if id(sub) not in seen:
                    seen.add(id(sub))
                    found[name] = sub
            return found
    return {}


def _escape(text: str) -> str:
    return (
        text.replace("\\", "\\\\")
        .replace("*", "\\*")
        .replace("`", "\\`")
        .replace("|", "\\|")
        .replace("_", "\\_")
    )


def _invocation(action: argparse.Action) -> str:
    if not action.option_strings:
        return action.metavar or action.dest
    if action.nargs == 0:
        return ", ".join(action.option_strings)
    if action.metavar is not None:
        metavar = action.metavar if isinstance(action.metavar, str) else " ".join(action.metavar)
    elif action.choices is not None:
        metavar = "{" + ",".join(map(str, action.choices)) + "}"
    else:
        metavar = action.dest.upper()
    if action.nargs in ("+", "*"):
        metavar += " ..."
    return ", ".join(f"{o} {metavar}" for o in action.option_strings)


def _help(action: argparse.Action) -> str:
    text = action.help or ""
    if "%(" in text:
        text = text % {**vars(action), "prog": "hopper"}
    default = action.default
    if default not in (None, argparse.SUPPRESS, False, []) and "default" not in text:
        text += f" (default: {default})"
    return _escape(" ".join(text.split()))


def rst(parser: argparse.ArgumentParser) -> list[str]:
    """The reference as reStructuredText lines: the global options, then one section per
    subcommand (its description and a table of its options)."""
    lines = [".. list-table:: ``hopper`` itself", "   :widths: 35 65", ""]
    lines += _rows(parser, skip_subparsers=True)
    for name, sub in subcommands(parser).items():
        title = f"hopper {name}"
        lines += ["", f".. _cli-{name}:", "", title, "-" * len(title), ""]
        if sub.description:
            lines += [_escape(" ".join(sub.description.split())), ""]
        lines += [f".. list-table:: options of ``hopper {name}``", "   :widths: 35 65", ""]
        lines += _rows(sub)
    return lines


def _rows(parser: argparse.ArgumentParser, skip_subparsers: bool = False) -> list[str]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and skip_subparsers:
            continue
        out += [f"   * - ``{_invocation(action)}``", f"     - {_help(action) or '-'}"]
    return out
