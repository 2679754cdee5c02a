"""Reading a spec's TOML tables: every error names ``[section] key`` and says what was expected;
and the limits of a spec's numbers (steps, stiffness and preload magnitudes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SpecError

__all__ = ["Table", "in_scale", "read_friction", "SCALE_RANGE", "STEP_RANGE"]


class Table:
    """Reads one TOML table, naming ``[section] key`` in every error, refusing unknown keys."""

    def __init__(self, path: Path, section: str, table, known: tuple[str, ...]):
        self.path, self.section = path, section
        where = f"[{section}]" if section else "the top level"
        if not isinstance(table, dict):
            raise SpecError(f"{path}: {where} must be a table, got {type(table).__name__}")
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise SpecError(f"{path}: unknown key(s) {', '.join(unknown)} in {where}; valid keys: {', '.join(known)}")
        self.table = table

    def name(self, key: str) -> str:
        return f"{self.path}: {self.section + '.' if self.section else ''}{key}"

    def get(self, key, default=None):
        return self.table.get(key, default)

    def choice(self, key, default, choices):
        value = self.table.get(key, default)
        if value not in choices:
            raise SpecError(f"{self.name(key)} is {value!r}; expected one of {', '.join(map(repr, choices))}")
        return value

    def number(self, key, default, *, positive=True):
        value = self.table.get(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise SpecError(f"{self.name(key)} is {value!r}; expected a finite number")
        if positive and value <= 0:
            raise SpecError(f"{self.name(key)} is {value!r}; expected a positive number")
        return float(value)

    def boolean(self, key, default):
        value = self.table.get(key, default)
        if not isinstance(value, bool):
            raise SpecError(f"{self.name(key)} is {value!r}; expected true or false")
        return value

    def string(self, key, default=None, *, required=False):
        value = self.table.get(key, default)
        if value is None and not required:
            return None
        if not isinstance(value, str) or not value:
            raise SpecError(f"{self.name(key)} is {'missing' if value is None else repr(value)}; expected a name (a string)")
        return value

    def strings(self, key):
        value = self.table.get(key)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value) or not value:
            raise SpecError(f"{self.name(key)} must be a non-empty list of names (strings), got {value!r}")
        return tuple(value)

    def array(self, key, *, ndim=None):
        value = self.table.get(key)
        if value is None:
            return None
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise SpecError(f"{self.name(key)} must be numbers (a number, a list or a list of lists), got {value!r}") from None
        if ndim is not None and array.ndim != ndim:
            raise SpecError(f"{self.name(key)} must have {ndim} dimension(s), got shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise SpecError(f"{self.name(key)} has non-finite entries")
        return value if isinstance(value, (int, float)) else array


#: the magnitudes a stiffness or a preload entry may have: the FGM holds them beside unit
#: kinematic terms, and double precision resolves about 1e16 between its largest and smallest
SCALE_RANGE = (1e-10, 1e10)


def in_scale(t: "Table", key: str, values: np.ndarray, unit: str) -> None:
    if not np.all(np.isfinite(values)):
        raise SpecError(f"{t.name(key)} has non-finite entries (nan or inf); expected finite numbers")
    big = np.abs(values[values != 0])
    lo, hi = SCALE_RANGE
    if big.size and (big.max() > hi or big.min() < lo):
        bad = big.max() if big.max() > hi else big.min()
        raise SpecError(f"{t.name(key)} has an entry of magnitude {bad:.3g}, outside {lo:g} .. {hi:g} ({unit}): the FGM "
                        "could not balance it against its other terms in double precision; rescale (e.g. other units) "
                        "or model a rigid part as rigid")


#: the central-difference steps graspkit accepts (relative: rad, or x the model extent for slides)
STEP_RANGE = (1e-6, 0.05)


def read_friction(t: Table) -> tuple[float, float | None] | None:
    value = t.get("friction")
    if value is None:
        return None
    values = [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    if (not isinstance(values, list) or not 1 <= len(values) <= 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v > 0 for v in values)):
        raise SpecError(f"{t.name('friction')} is {value!r}; expected a positive sliding friction coefficient, or "
                        "[sliding, torsional] (the torsional one in meters)")
    return float(values[0]), (float(values[1]) if len(values) == 2 else None)
