"""Names a package imports on first use, so that importing it does not import JAX."""

from __future__ import annotations

import sys
from importlib import import_module


def lazy_getattr(module: str, names: dict[str, str]):
    """A module ``__getattr__`` (PEP 562) for ``module``: each of ``names`` (name -> the
    module that defines it) imported on first use and kept as the module's attribute."""

    def getattr_(name: str):
        if name not in names:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        value = getattr(import_module(names[name]), name)
        setattr(sys.modules[module], name, value)
        return value

    return getattr_
