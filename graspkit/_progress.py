"""What long work reports: ``Step``, a progress line that counts (done of total), so that a
terminal can draw it as one bar redrawn in place; to any other reader it is the plain line."""

from __future__ import annotations

__all__ = ["Step"]


class Step(str):
    """A progress message (a ``str``, printed as it is) that also says how far the work is:
    ``done`` of ``total`` units, and the ``label`` of the unit at hand."""

    done: int
    total: int
    label: str

    def __new__(cls, text: str, done: int, total: int, label: str = "") -> "Step":
        self = super().__new__(cls, text)
        self.done, self.total, self.label = int(done), int(total), label
        return self
