"""Sphinx configuration of the hapc-drake docs (MyST Markdown pages, autodoc from docstrings).

Build (as .ci/run does): python -m sphinx -W --keep-going -n -b html docs docs/_build/html
Needs the `docs` extra: pip install '.[docs]'."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent))  # the checkout's package, if not installed

from hapc_drake import __version__  # noqa: E402

project = "hapc-drake"
author = "the hapc-drake authors"
copyright = "the hapc-drake authors, BSD-3-Clause"
release = version = __version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    "hapc_reference",  # docs/_ext: the CLI and fields reference, generated at build time
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "Thumbs.db", ".DS_Store"]

# MyST: headings down to ### get anchors, so `[text](page.md#a-heading)` links are checked
# (an unresolved one is a warning, which -W makes an error).
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence", "deflist", "fieldlist"]

# autodoc: our docstrings are plain prose, with `code` in single backticks (rST's default role,
# made literal here, so it renders as in Markdown).
default_role = "literal"
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_class_signature = "mixed"
autodoc_default_options = {"undoc-members": False}

# -n (nitpicky) checks every cross-reference; the types of other packages (no intersphinx:
# CI has no internet) are not ours to resolve.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(pydrake|numpy|np|numpy\.typing|pandas|pd|matplotlib|dask|distributed|numba"
               r"|pathlib|os|typing|collections|numbers|argparse|dataclasses|functools)"
               r"(\..*)?"),
    (r"py:.*", r"(Path|PathLike|Diagram|LeafSystem|DiagramBuilder|ArrayLike|NDArray|DataFrame"
               r"|Figure|Any|Mapping|Sequence|Iterable|Iterator|Callable)"),
    # internal types a documented signature names but the API does not expose
    (r"py:class", r"hapc_drake\.((results|sim)\.run_log\.RunLog|config\.muscle_bank\.MuscleBank)"),
]

# The link check (-b linkcheck) is of internal links only: CI has no internet.
linkcheck_ignore = [r"https?://.*", r"mailto:.*"]

html_theme = "furo"
html_title = f"hapc-drake {release}"
html_static_path = []

# Smart quotes and ellipses, but no dashes: `--flag` in help texts and prose stays two hyphens.
smartquotes_action = "qe"
