"""Sphinx configuration of canrig's documentation site (``make docs``).

Markdown pages (MyST), the furo theme, autodoc for the API pages, and four small local
extensions under ``docs/_ext/``: the CLI reference generated from the argparse parsers, the
configuration reference generated from the parameter dataclasses, the API pages generated from
the packages, and the sequence diagram of one tick drawn with matplotlib. Nothing here reaches
the network.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

project = "canrig"
author = "the canrig engineers"
copyright = "canrig contributors"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "canrig_cli",
    "canrig_config",
    "canrig_api",
    "tick_diagram",
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
templates_path: list[str] = []

# MyST: $...$ and $$...$$ maths, labels on headings for :ref:, anchors for [text](page.md#anchor).
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# autodoc: members in source order (docs/_ext/canrig_api.py names them per module), type hints in
# the signature (the docstrings give the units).
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"show-inheritance": True}

html_theme = "furo"
html_title = "canrig"
html_static_path = ["_static"]
html_show_sourcelink = False
