"""The ``hopper-cli`` directive: the command-line reference written from the ``hopper`` parser
itself (``hopper_pin.cli.command.parser()``, through ``cli_text.rst``), so that the reference
cannot drift from the command."""

from __future__ import annotations

from cli_text import rst
from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles


class HopperCli(SphinxDirective):
    """``.. hopper-cli::``: the whole command-line reference, from the parser."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        from hopper_pin.cli.command import parser

        container = nodes.container()
        nested_parse_with_titles(self.state, StringList(rst(parser()), "hopper_cli"), container)
        return container.children


def setup(app):
    """Register the directive (Sphinx's extension hook)."""
    app.add_directive("hopper-cli", HopperCli)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
