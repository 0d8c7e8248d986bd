"""sheetlab: thin elastic sheets in viscous shear flow.

Ties together :mod:`imaging` (camera frames -> curvature tables) and
:mod:`sim` (regularized-Stokeslet simulation of a triangulated sheet):
the command line, physical conditions <-> dimensionless numbers, the
experiment-vs-simulation comparison, and the plots.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("sheetlab")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
