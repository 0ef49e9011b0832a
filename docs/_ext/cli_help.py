"""``{rewardlab-cli}``: the command line reference, rendered from rewardlab's own argparse parsers.

The directive builds the parser that ``rewardlab`` itself runs (:func:`rewardlab.cli.build_parser`)
and renders the top-level ``--help`` followed by one section per sub-command, titled
``rewardlab NAME``, holding that sub-command's ``--help`` exactly as the shell prints it. A new
sub-command appears in the docs the moment it is registered in
:data:`rewardlab.cli.COMMAND_MODULES`, and an option's help text has one source, so the reference
cannot drift from the code.

Usage in a MyST page::

    ```{rewardlab-cli}
    ```

The help is formatted at a fixed width (``COLUMNS``, 100) so that the output does not depend on the
terminal of whoever builds the docs.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

HELP_COLUMNS = "100"


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    """``(name, parser)`` of every sub-command, in registration order (aliases once)."""
    out: list[tuple[str, argparse.ArgumentParser]] = []
    seen: set[int] = set()
    for action in parser._actions:  # argparse keeps sub-parsers only here
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                if id(sub) not in seen:
                    seen.add(id(sub))
                    out.append((name, sub))
    return out


def _help(parser: argparse.ArgumentParser) -> str:
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_COLUMNS
    try:
        return parser.format_help().rstrip() + "\n"
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


class RewardlabCliDirective(SphinxDirective):
    """Render ``rewardlab --help`` and one section per sub-command with its ``--help``."""

    has_content = False
    required_arguments = 0

    def run(self) -> list[nodes.Node]:
        from rewardlab.cli import build_parser

        parser = build_parser()
        out: list[nodes.Node] = [_literal(_help(parser))]
        for name, sub in _subcommands(parser):
            title = f"rewardlab {name}"
            section = nodes.section(
                ids=[nodes.make_id(title)], names=[nodes.fully_normalize_name(title)]
            )
            section += nodes.title(title, "", nodes.literal(title, title))
            if sub.description:
                section += nodes.paragraph(text=" ".join(sub.description.split()))
            section += _literal(_help(sub))
            self.state.document.note_implicit_target(section)
            out.append(section)
        return out


def _literal(text: str) -> nodes.literal_block:
    block = nodes.literal_block(text, text)
    block["language"] = "text"
    return block


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("rewardlab-cli", RewardlabCliDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
