"""Named blocks of a vector or of the rows/columns of a matrix.

The FGM's variables and equations are addressed by name (``"fc"``, ``"hand_equilibrium"``),
never by hand-computed offsets; :class:`BlockLayout` is the one place that knows the offsets.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ShapeError

__all__ = ["BlockLayout"]


@dataclass(frozen=True)
class BlockLayout:
    """An ordered partition of ``range(total)`` into named, contiguous blocks."""

    names: tuple[str, ...]
    sizes: tuple[int, ...]
    offsets: tuple[int, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if len(self.names) != len(self.sizes):
            raise ValueError("names and sizes differ in length")
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"block names repeat: {self.names}")
        offsets, start = [], 0
        for size in self.sizes:
            offsets.append(start)
            start += int(size)
        object.__setattr__(self, "offsets", tuple(offsets))

    @classmethod
    def from_pairs(cls, pairs: Iterable[tuple[str, int]]) -> "BlockLayout":
        pairs = list(pairs)
        return cls(tuple(n for n, _ in pairs), tuple(int(s) for _, s in pairs))

    @property
    def total(self) -> int:
        return sum(self.sizes)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __iter__(self):
        return iter(self.names)

    def _position(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"unknown block {name!r}; the blocks are {', '.join(self.names)}") from None

    def size(self, name: str) -> int:
        return self.sizes[self._position(name)]

    def slice(self, name: str) -> slice:
        i = self._position(name)
        return slice(self.offsets[i], self.offsets[i] + self.sizes[i])

    def indices(self, names: Iterable[str]) -> np.ndarray:
        """Positions of the named blocks' entries, in the order given."""
        parts = [np.arange(s.start, s.stop) for s in map(self.slice, names)]
        return (parts[0] if len(parts) == 1 else np.concatenate(parts)) if parts else np.zeros(0, dtype=int)

    def span(self, names: Iterable[str]) -> slice | None:
        """One slice over the named blocks when they are adjacent in this order, else None."""
        start = stop = None
        for part in map(self.slice, names):
            if stop is not None and part.start != stop:
                return None
            start, stop = part.start if start is None else start, part.stop
        return None if start is None else slice(start, stop)

    def sub(self, names: Iterable[str]) -> "BlockLayout":
        """The layout of the named blocks only, in the order given."""
        names = tuple(names)
        return BlockLayout(names, tuple(self.size(n) for n in names))

    def split(self, vector: np.ndarray, axis: int = 0) -> dict[str, np.ndarray]:
        """Split ``vector`` (or the rows of a matrix, ``axis=0``) into its named blocks."""
        vector = np.asarray(vector)
        if vector.shape[axis] != self.total:
            raise ShapeError(f"expected {self.total} entries along axis {axis}, got {vector.shape[axis]}")
        index = (slice(None),) * (axis % vector.ndim)
        return {n: vector[index + (self.slice(n),)].copy() for n in self.names}

    def join(self, blocks: Mapping[str, np.ndarray], *, missing_zero: bool = True) -> np.ndarray:
        """Inverse of :meth:`split` for vectors; absent blocks are zero when ``missing_zero``."""
        unknown = set(blocks) - set(self.names)
        if unknown:
            raise InputError(f"unknown block(s) {sorted(unknown)}; the blocks are {', '.join(self.names)}")
        out = np.zeros(self.total)
        for name in self.names:
            if name in blocks and blocks[name] is not None:
                value = np.asarray(blocks[name], dtype=float).reshape(-1)
                if value.size != self.size(name):
                    raise ShapeError(f"{name}: expected {self.size(name)} entries, got {value.size}")
                out[self.slice(name)] = value
            elif not missing_zero:
                raise InputError(f"block {name!r} is missing")
        return out
