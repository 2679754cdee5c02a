"""Lazy re-exports for the stage packages (PEP 562), so that importing a package loads only
the modules whose names are used: ``import graspkit`` stays free of MuJoCo and Rerun."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping


def exporter(package: str, exports: Mapping[str, str]) -> Callable[[str], object]:
    """A module ``__getattr__`` that imports ``package + "." + exports[name]`` on first use."""

    def __getattr__(name: str) -> object:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{module}"), name)

    return __getattr__
