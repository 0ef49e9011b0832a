"""Sphinx configuration of rewardlab's documentation (Sphinx + furo + MyST, Gymnasium's stack).

Build from the repository root, warnings as errors, as CI does::

    sphinx-build -W --keep-going -b html docs docs/_build/html

The pages are MyST Markdown; every fenced ``python`` block on them runs in the test suite
(``tests/test_readme.py``). The API reference is autodoc over the public names; the command line
reference is rendered from rewardlab's argparse parsers by ``_ext/cli_help.py``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # document this checkout, not another installed rewardlab
sys.path.insert(0, str(DOCS / "_ext"))

import rewardlab  # noqa: E402

project = "rewardlab"
author = "the rewardlab authors"
copyright = "the rewardlab authors, MIT License"
release = version = rewardlab.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "cli_help",
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext"]

# MyST: "#slug" links to headings (levels 1-3) work as on GitHub.
myst_heading_anchors = 3

# autodoc: members in source order; a package's members are its ``__all__`` (``:members:`` on
# each automodule of docs/api/).
autodoc_member_order = "bysource"
autodoc_typehints = "description"
# rewardlab.sb3 imports Stable-Baselines3 at import time; without the sb3 extra (a docs-only
# install) autodoc reads it against a mock, so that the docs build with the `docs` extra alone.
_HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None
autodoc_mock_imports = [] if _HAS_SB3 else ["stable_baselines3"]
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
# a method without a docstring of its own is not documented with its base class's (Gymnasium's)
autodoc_inherit_docstrings = False

html_theme = "furo"
html_title = f"rewardlab {release}"
pygments_style = "sphinx"


def _skip_namedtuple_fields(app, what, name, obj, skip, options):
    """A NamedTuple's fields are documented by its docstring's "Attributes:", not a second time."""
    if (getattr(obj, "__doc__", None) or "").startswith("Alias for field number"):
        return True
    return None


def setup(app) -> None:
    app.connect("autodoc-skip-member", _skip_namedtuple_fields)
