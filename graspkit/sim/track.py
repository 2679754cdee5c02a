"""A contacts-mode run's MuJoCo state at every step, to be evaluated again at any of its times.

MuJoCo's regularized friction creeps under a held load at a constant rate (measured on the
Shadow hand's wrapping grasps: proportional to 1 / impratio, independent of the noslip iterations
and the time step). A run's track serves :class:`graspkit.sim.contacts.ContactReplay` twice:

- a run is compared with the baseline (no input) at its own time, whenever it settles, and it
  waits only for the velocity it adds to the baseline's at the same time;
- the creep the input adds (how fast the run's difference to the baseline still changes over
  its last :data:`CREEP_SPAN`, times the run's time) bounds what the run resolves, with the
  baseline's own motion over the window.
"""

from __future__ import annotations

import bisect

import numpy as np

__all__ = ["Track", "CREEP_SPAN"]

#: the creep rate is measured over this last fraction of a run
CREEP_SPAN = 0.02


class Track:
    """The states (time, qpos, qvel, qfrc_applied, qacc_warmstart) of a run on ``data``, one per
    :meth:`record` call (every step of a contacts-mode run), in time order."""

    def __init__(self, data):
        self.data = data
        self.times: list[float] = []
        self.states: list[tuple] = []

    def record(self, t: float) -> None:
        d = self.data
        self.times.append(float(t))
        self.states.append((d.time, d.qpos.copy(), d.qvel.copy(), d.qfrc_applied.copy(), d.qacc_warmstart.copy()))

    def _at(self, t: float, step: float) -> tuple:
        """The last state recorded at or before ``t`` (to half a time step ``step``)."""
        k = bisect.bisect_right(self.times, t + 0.5 * step) - 1  # the list grows while a run records
        return self.states[min(max(k, 0), len(self.states) - 1)]

    def restore(self, t: float, step: float) -> None:
        """Put the state at time ``t`` back into the data (then evaluate it, e.g. ``mj_forward``)."""
        d = self.data
        d.time, d.qpos[:], d.qvel[:], d.qfrc_applied[:], d.qacc_warmstart[:] = self._at(t, step)

    def velocity(self, t: float, step: float) -> np.ndarray:
        """qvel at time ``t`` (no copy)."""
        return self._at(t, step)[2]

    def __len__(self) -> int:
        return len(self.times)
