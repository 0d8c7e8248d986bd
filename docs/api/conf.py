"""Sphinx configuration of the sheetlab API reference (built from the numpydoc docstrings).

Build (fails on any warning)::

    python -m sphinx -W -b html docs/api docs/_build
"""

import os
import re
import sys

# the packages of this checkout, not an installed copy
sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
# numba caches outside the package folders while autodoc imports the modules
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..",
                                                      "_build", ".numba_cache"))

project = "sheetlab"
author = "the sheetlab team"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]

napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_preprocess_types = False

# each object documented once, in the module that defines it (re-exports through a
# module's __all__ are not documented again)
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # the numpydoc sections state the types
autoclass_content = "class"

exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path = []
nitpicky = False


# The docstrings are plain-text numpydoc in which ``|x|`` is an absolute value or a
# norm, not a reStructuredText substitution: escape those bars (outside inline
# literals and table rows) so they print as written.
_BARS = re.compile(r"(?<![\w|`\\])\|(?=[^\s|])([^|`\n]*?[^\s|\\])\|(?![\w|`])")
_LITERAL = re.compile(r"(``.*?``|`[^`]*`)")


def _escape_bars(line: str) -> str:
    if line.lstrip().startswith(("| ", "+-", "+=")):   # grid tables, line blocks
        return line
    parts = _LITERAL.split(line)
    for i in range(0, len(parts), 2):   # the text between inline literals
        parts[i] = _BARS.sub(lambda m: "\\|" + m.group(1) + "\\|", parts[i])
    return "".join(parts)


def _plain_bars(app, what, name, obj, options, lines):
    lines[:] = [_escape_bars(line) for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", _plain_bars)
