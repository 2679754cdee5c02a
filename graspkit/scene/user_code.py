"""Running code a spec names (``synergy.function = "file.py:S"``), explicitly and guarded.

A spec is data people share, so the code it names runs only from the spec's own folder (or
below it) unless the user opts in: ``--allow-code`` on the command line, ``GRASPKIT_ALLOW_CODE=1``
in the environment, or :func:`allow_code` in Python. Each file is imported once per process
(until it changes), and each call is guarded: ``sys.exit`` and ``os._exit`` become errors, an
exception is reported as the function's own, and a call has ``USER_CODE_BUDGET`` seconds.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from .._budget import BudgetExceeded, wall_budget
from ..errors import SpecError

__all__ = ["import_user_code", "call_user_code", "allow_code", "code_allowed", "USER_CODE_BUDGET"]

USER_CODE_BUDGET = 10.0  # seconds one call of a user's function may take
_MODULES: dict[Path, tuple[float, object]] = {}


def allow_code(allowed: bool = True) -> None:
    """Let specs run code from anywhere (the ``--allow-code`` of the command line)."""
    os.environ["GRASPKIT_ALLOW_CODE"] = "1" if allowed else "0"


def code_allowed() -> bool:
    return os.environ.get("GRASPKIT_ALLOW_CODE", "0") == "1"


class _Exit(BaseException):
    def __init__(self, code):
        self.code = code


def _guarded(key: str, fn, *args):
    saved = os._exit

    def no_exit(code=0):
        raise _Exit(code)

    os._exit = no_exit
    try:
        with wall_budget(USER_CODE_BUDGET):
            return fn(*args)
    except SystemExit as exc:
        raise SpecError(f"{key} called sys.exit({exc.code!r}); a spec's code must return, not end the program") from None
    except _Exit as exc:
        raise SpecError(f"{key} called os._exit({exc.code!r}); a spec's code must return, not end the program") from None
    except BudgetExceeded:
        raise SpecError(f"{key} did not return within {USER_CODE_BUDGET:g} s") from None
    except RecursionError:
        raise SpecError(f"{key} recursed without end (RecursionError)") from None
    except Exception as exc:
        text = (str(exc).splitlines() or [""])[0]
        raise SpecError(f"{key} raised {type(exc).__name__}: {text}") from exc
    finally:
        os._exit = saved


def import_user_code(spec, file: str, key: str):
    """The module ``file`` (relative to the spec's folder), imported once per process."""
    folder = spec.path.parent.resolve()
    path = (Path(file) if Path(file).is_absolute() else folder / file).resolve()
    if not path.is_file():
        raise SpecError(f"{key}: no such file {path}")
    if path.suffix != ".py":
        raise SpecError(f"{key}: {path.name} is not a Python file (.py)")
    if not path.is_relative_to(folder) and not code_allowed():
        raise SpecError(f"{key}: {path} is outside the spec's folder {folder}; a spec runs code from elsewhere only "
                        "when you allow it (--allow-code, or GRASPKIT_ALLOW_CODE=1)")
    stamp = path.stat().st_mtime
    cached = _MODULES.get(path)
    if cached is not None and cached[0] == stamp:
        return cached[1]
    module_spec = importlib.util.spec_from_file_location(f"graspkit_synergy_{path.stem}", path)
    module = importlib.util.module_from_spec(module_spec)
    try:
        _guarded(f"{key}: loading {path.name}", module_spec.loader.exec_module, module)
    except SpecError as exc:
        raise SpecError(str(exc).replace(" raised ", " failed to load: ", 1)) from None
    _MODULES[path] = (stamp, module)
    return module


def call_user_code(key: str, fn, *args):
    """``fn(*args)`` guarded (module doc): a :class:`SpecError` that names ``key`` on any fault."""
    return _guarded(key, fn, *args)
