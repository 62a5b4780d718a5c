"""Lazy re-exports for package ``__init__`` modules: a name is imported from its module on first use.

So ``import capture`` (or ``import triangulate.config``, which runs ``triangulate/__init__``) costs nothing
until a name is used, and OpenCV, scipy or h5py load only in the commands that need them.
"""

from __future__ import annotations

import importlib


def lazy_exports(package: str, exports: dict[str, str]):
    """``(__getattr__, __dir__)`` for a package that re-exports ``{name: module}`` lazily (PEP 562)."""

    def __getattr__(name: str):
        if name in exports:
            value = getattr(importlib.import_module(exports[name]), name)
            globals_of(package)[name] = value  # cache: later lookups skip __getattr__
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(globals_of(package)) | set(exports))

    return __getattr__, __dir__


def globals_of(package: str) -> dict:
    import sys

    return vars(sys.modules[package])
