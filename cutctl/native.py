"""The package's compiled helpers: plain C shared libraries loaded with ctypes.

``setup.py`` builds each as an optional setuptools extension (``cutctl/sim/_fastloop.c``,
``cutctl/ik/_ik_step.c``); none uses the Python C API, so each is found by its file
name beside its loader module and opened with :class:`ctypes.CDLL`. A loader mirrors the
library's structures with ``ctypes.Structure`` and checks their sizes against the
library's own ``*_struct_size()``, so a stale build is refused rather than misread.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
from pathlib import Path


def open_library(folder: Path, stem: str) -> ctypes.CDLL | None:
    """The built library ``stem`` (e.g. ``_fastloop``) in ``folder``, or None if absent."""
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"{stem}{suffix}"
        if path.is_file():
            return ctypes.CDLL(str(path))
    return None


def check_struct_size(library: ctypes.CDLL, function: str,
                      structure: type[ctypes.Structure], what: str) -> None:
    """Refuse a library whose ``function()`` size of a struct differs from ``structure``'s.

    Raises:
        RuntimeError: The sizes differ (the library was built from other sources).
    """
    size = getattr(library, function)
    size.restype = ctypes.c_int64
    if size() != ctypes.sizeof(structure):
        raise RuntimeError(f"{what} is {size()} bytes in C, {ctypes.sizeof(structure)} here "
                           f"(rebuild the package)")
