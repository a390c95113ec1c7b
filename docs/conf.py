"""Sphinx configuration of the drake-vs documentation (``sphinx-build -W docs docs/_build/html``).

Sphinx with MyST (the pages are Markdown) and the PyData theme.  Why this tool: the package's
docstrings are reST (literals, roles such as ``:func:``), which Sphinx's autodoc reads as they
are, where mkdocstrings expects Markdown or Google-style docstrings; MyST keeps the guides in
Markdown, readable on a repository host too; the PyData theme is the one NumPy and SciPy use.
The scenario reference is generated from the schema, the CLI reference from the argument
parser (both by ``_ext/scenario_reference.py``), the API reference from the docstrings
(autodoc); MathJax is bundled (sphinx-mathjax-offline), so the site works offline."""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "_ext"))
sys.path.insert(0, os.path.dirname(HERE))

import drake_vs  # noqa: E402

project = "drake-vs"
author = "the drake-vs developers"
copyright = "2026, the drake-vs developers"
release = version = drake_vs.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",   # MathJax copied into the site: the pages render math offline
    "sphinx.ext.viewcode",
    "scenario_reference",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "README.md"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
suppress_warnings = []
nitpicky = False

autodoc_member_order = "bysource"
# members defined in each module only (a module's __all__ may re-export another's class)
autodoc_default_options = {"members": True, "show-inheritance": False, "ignore-module-all": True}
autodoc_typehints = "description"

html_theme = "pydata_sphinx_theme"
html_title = f"drake-vs {release}"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
html_static_path = []
