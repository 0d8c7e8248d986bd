"""numba's on-disk cache for this package, kept out of the package folders.

``njit(cache=True)`` from this module is numba's, except that the compiled
code of this package's functions goes to a per-user cache folder,
:func:`cache_root` (``$NUMBA_CACHE_DIR`` when set, else
``$XDG_CACHE_HOME/sheetlab/numba``, ``~/.cache/sheetlab/numba``;
``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows), not to
``__pycache__`` beside the sources: an install's caches then never outlive
it inside ``site-packages`` (where they shadowed a later editable install).
Nothing global changes: no environment variable is written and numba's own
locators are untouched; each decorated function gets a cache object whose
locator handles only files of this package (anything else falls back to
numba's user-wide locator, then to a temporary folder). The same module
lives in ``imaging`` (each package its own copy: they stay decoupled).
"""

from __future__ import annotations

import os
import sys
import tempfile

import numba
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    UserWideCacheLocator,
    _CacheLocator,
    _SourceFileBackedLocatorMixin,
)

__all__ = ["njit", "cache_root", "cache_folder", "cache_is_warm"]

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
_APP = "sheetlab"


def cache_root() -> str:
    """The folder numba's compiled code of this package goes to (not created here)."""
    explicit = numba.config.CACHE_DIR
    if explicit:
        return os.path.abspath(explicit)
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.expanduser("~\\AppData\\Local")
    elif sys.platform == "darwin":
        base = os.path.expanduser("~/Library/Caches")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    return os.path.join(base, _APP, "numba")


def cache_folder(py_file: str) -> str:
    """Where the compiled functions of source file ``py_file`` are cached."""
    return os.path.join(cache_root(), _CacheLocator.get_suitable_cache_subpath(py_file))


def cache_is_warm(py_files) -> bool:
    """Whether every one of ``py_files`` has compiled functions in the cache (an index
    file): if not, the next call of its kernels compiles them first."""
    for f in py_files:
        d = cache_folder(os.path.abspath(f))
        stem = os.path.splitext(os.path.basename(f))[0]
        try:
            names = os.listdir(d)
        except OSError:
            return False
        if not any(n.startswith(stem + ".") and n.endswith(".nbi") for n in names):
            return False
    return True


class _PackageLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """Functions defined in this package's files, cached under :func:`cache_root`."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = cache_folder(py_file)

    def get_cache_path(self):
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        path = os.path.abspath(py_file)
        if os.path.commonpath([path, _PACKAGE_DIR]) != _PACKAGE_DIR:
            return None
        return super().from_function(py_func, py_file)


class _TempLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """Last resort (no writable cache folder): a per-user temporary folder."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        uid = os.getuid() if hasattr(os, "getuid") else 0
        self._cache_path = os.path.join(tempfile.gettempdir(), f"{_APP}-numba-{uid}",
                                        self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self):
        return self._cache_path


class _Impl(CompileResultCacheImpl):
    _locator_classes = [_PackageLocator, UserWideCacheLocator, _TempLocator]


class _Cache(FunctionCache):
    _impl_class = _Impl


def njit(*args, cache: bool = False, **options):
    """``numba.njit`` whose ``cache=True`` caches under :func:`cache_root`."""
    def wrap(func):
        disp = numba.njit(cache=False, **options)(func)
        if cache:
            disp._cache = _Cache(disp.py_func)
        return disp
    if args and callable(args[0]) and len(args) == 1:
        return wrap(args[0])
    if args:
        raise TypeError("njit with explicit signatures is not supported here (lazy only)")
    return wrap
