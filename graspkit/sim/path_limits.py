"""What a steered path may not cross: the contacts' friction cones, the MJCF's joint ranges and,
where the chain's inputs are MuJoCo actuators, their ctrlranges.

Each limit is an *event*: a function of a path point's values that is positive inside, zero on
the limit, with the sentence that says what happens there. :class:`PathLimits` collects them for
a :class:`~graspkit.sim.manifold.Manifold`; the path (:mod:`graspkit.sim.continuation`) stops at
the first one it reaches, located on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.ranges import input_ranges, joint_ranges

__all__ = ["PathLimits", "Event"]


@dataclass(frozen=True)
class Event:
    """``margins(values)`` (one per limit, >= 0 inside), ``what(k, values)`` the sentence for
    limit k reached."""

    name: str
    margins: object
    what: object


class PathLimits:
    """The events of a manifold's paths (module doc); ``notes`` lists limits that are not
    checked (a joint outside its range already at the reference)."""

    def __init__(self, mf):
        self.mf = mf
        self.cones = mf.grasp.friction_cones()
        self.notes: list[str] = []
        self.events = [Event("friction cones", self._friction, self._friction_what)]
        self._joints()
        self._inputs()

    def _friction(self, values) -> np.ndarray:
        return self.cones.margins(self.mf.fc0 + values["fc"])

    def _friction_what(self, k: int, values) -> str:
        c = self.mf.grasp.contacts[k]
        fn = self.cones.parts(self.mf.fc0 + values["fc"])[0][k]
        small = 1e-9 * max(float(np.max(np.abs(self.mf.fc0), initial=0.0)), 1e-300)
        return f"contact {k} ({c.hand_body}/{c.hand_geom}) {'detaches' if fn <= small else 'slips'}"

    def _joints(self) -> None:
        mf = self.mf
        r = joint_ranges(mf.grasp, mf.qpos_ref, self.notes)
        if r is not None:
            self.events.append(Event("joint ranges", lambda v: r.margins(v["q"]), lambda i, v: r.describe(i, v["q"])))

    def _inputs(self) -> None:
        mf = self.mf
        r = input_ranges(mf.grasp, self.notes)
        if r is not None:
            ref = mf.reference
            self.events.append(Event("ctrl ranges", lambda v: r.margins(v[ref]),
                                     lambda i, v: r.describe(i, v[ref], "ctrlrange")))

    def first_crossing(self, before: dict, after: dict):
        """(event, limit index) of the limits inside at ``before`` and outside at ``after``, the
        one deepest outside first; None if none."""
        worst = None
        for e in self.events:
            a, b = e.margins(before), e.margins(after)
            crossed = np.flatnonzero((a >= 0) & (b < 0))
            for k in crossed:
                depth = -b[k] / max(a[k] - b[k], 1e-300)  # the fraction of the step beyond the limit
                if worst is None or depth > worst[0]:
                    worst = (depth, e, int(k))
        return None if worst is None else worst[1:]

    def outside(self, values):
        """(event, index) of a limit already crossed at ``values`` (the reference), or None."""
        for e in self.events:
            margins = e.margins(values)
            if np.any(margins < 0):
                return e, int(np.argmin(margins))
        return None
