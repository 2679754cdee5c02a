"""The ``graspkit`` command line, one command a module (each its parser and its body, the helpers
they share in :mod:`graspkit.cli.common`): a thin face over :mod:`graspkit.analysis`."""

from .main import main

__all__ = ["main"]
