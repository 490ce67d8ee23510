"""``canrig-cli`` directive: the command-line reference, generated from the argparse parsers.

For a parser factory ``module:function`` it renders the parser's ``--help`` text and then, one
section each, every subcommand's (recursively), exactly as a terminal shows them at 100 columns.
Because the text comes from the parser at build time, a new subcommand or flag appears in the
reference without anyone editing a page. Each section gets a label ``cli-<prog with dashes>``
(e.g. ``cli-canrig-run``) for ``{ref}`` links. Usage::

    ```{canrig-cli} canrig.tools.cli.main:build_parser
    ```

Why not sphinx-argparse: it parses every help text as reStructuredText, and canrig's texts are
written for a terminal (``RawDescriptionHelpFormatter`` layouts, ``(a)`` lists, ``*`` and
backquotes), which it renders wrongly and warns about; the literal ``--help`` is what a user sees.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
from collections.abc import Iterator
from typing import Any

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

WIDTH = 100


def load_parser(spec: str) -> argparse.ArgumentParser:
    """Call the factory named ``module:function`` and return its parser."""
    module_name, _, func_name = spec.partition(":")
    module = importlib.import_module(module_name)
    parser = getattr(module, func_name)()
    if not isinstance(parser, argparse.ArgumentParser):
        raise TypeError(f"{spec} returned {type(parser).__name__}, not an ArgumentParser")
    return parser


def walk(parser: argparse.ArgumentParser, help_text: str = "") -> Iterator[tuple[argparse.ArgumentParser, str]]:
    """The parser, then each subparser (depth first), with the one-line help its parent gives it."""
    yield parser, help_text
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield from walk(sub, helps.get(name, ""))


def help_of(parser: argparse.ArgumentParser) -> str:
    """``parser.format_help()`` at a fixed width, so the page does not depend on the terminal."""
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH)
    try:
        return parser.format_help().rstrip() + "\n"
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved


class CanrigCli(SphinxDirective):
    """Render a parser and all its subcommands."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        spec = self.arguments[0]
        parser = load_parser(spec)
        module = importlib.import_module(spec.partition(":")[0])
        self.env.note_dependency(inspect.getfile(module))
        out: list[nodes.Node] = []
        for sub, one_line in walk(parser):
            title = sub.prog
            label = "cli-" + "-".join(title.replace(".", "-").replace("_", "-").split())
            section = nodes.section(ids=[label], names=[label])
            section += nodes.title(text=title)
            if one_line:
                section += nodes.paragraph(text=one_line[:1].upper() + one_line[1:] + ".")
            text = help_of(sub)
            block = nodes.literal_block(text, text)
            block["language"] = "text"
            section += block
            self.state.document.note_explicit_target(section)
            out.append(section)
        return out


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("canrig-cli", CanrigCli)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
