"""Responses as differences to a baseline run (contacts and mujoco mode).

MuJoCo's reference is not exactly at rest (its regularized friction creeps), so a run with an
input is compared with the run without it, the *baseline*, at the same time step and the same
simulated time: what the reference does by itself cancels whenever a run ends. The baseline's
state at every step is kept (:mod:`graspkit.sim.track`); the first one, at the coarse step, sets
the settle floor (:data:`DRIFT` times its own motion after its window) and the replay's
resolution. The creep a run's input adds is how fast its difference to the baseline still
changes over the last :data:`~graspkit.sim.track.CREEP_SPAN` of it, times its time.
"""

from __future__ import annotations

import numpy as np

from .settle import Replay, deviations
from .track import CREEP_SPAN, Track

__all__ = ["Baselines", "DRIFT", "RESOLUTION"]

RESOLUTION = ("replay resolution: runs are compared with the baseline at their own time; MuJoCo's regularized "
              "friction creeps, and errors below 2 x the creep a run's input adds by its end (each case's 'creep' line) "
              "stay out of the order fit; the reference's own motion over the window, doubled (the bound for a run "
              "that reports no creep): ")
#: a run settles once it moves no more than this many times the baseline run after its window
DRIFT = 2.0


class Baselines:
    """What a replay with baselines adds (a mixin of :class:`~graspkit.sim.contacts.ContactReplay`,
    which supplies ``_window_run``, ``final_state``, ``timestep`` and ``determinate``)."""

    def _init_baselines(self) -> None:
        self._baselines: dict[float, Replay] = {}  # the runs without input, by time step
        self._tracks: dict[float, Track] = {}  # their MuJoCo states at every step
        self.resolution: dict = {}  # variable -> 2 x what the first baseline moves by itself over the window
        self.drift = 0.0  # the baseline's own motion after its window: no run can settle below it

    def prepare(self, progress=None) -> None:
        """Run the baseline at the coarse step now (before :mod:`graspkit.sim.parallel` forks its
        workers, so that they share it instead of each running its own)."""
        self._baseline_at(self.timestep, progress)

    def _difference(self, dw, dref, out: Replay, track: Track) -> Replay:
        """The run's outputs less the baseline's at the same time, and the creep the input adds:
        how fast that difference still changes at the run's end (over CREEP_SPAN of it), times its time."""
        zero = np.zeros_like(dw), np.zeros_like(dref)
        base, t = self._tracks[self.timestep], out.settle.time
        same_time = self._outputs_at(base, t, *zero)
        outputs = {k: v - same_time[k] for k, v in out.outputs.items()}
        earlier = (1.0 - CREEP_SPAN) * t
        run, ref = self._outputs_at(track, earlier, dw, dref), self._outputs_at(base, earlier, *zero)
        creep = {k: (outputs[k] - (run[k] - ref[k])) / CREEP_SPAN for k in outputs}
        return Replay(outputs, out.settle, creep)

    def _outputs_at(self, track: Track, t: float, dw, dref) -> dict:
        """A tracked run's outputs at time ``t``, evaluated as a run's final state is."""
        track.restore(t, self.timestep)
        return deviations(self.final_state(dw, dref, {}), self.fc0, self.q_ref)

    def _baseline_at(self, step: float, progress) -> Replay:
        """The run without input at time step ``step`` (once per step), with its track. The first
        one, at the coarse step, sets the settle floor and the replay's resolution."""
        if step in self._baselines:
            return self._baselines[step]
        base, self._tracks[step] = self._window_run(None, None, progress, None, None)
        self._baselines[step] = base
        if len(self._baselines) == 1:
            b = base.settle
            self.drift = DRIFT * max(b.velocity_displacement, b.residual_displacement)
            drifted = base.outputs
            if self.determinate is not None and not self.determinate.trivial:
                drifted = self.determinate(drifted)  # what a validation compares
            self.resolution = {k: DRIFT * float(np.linalg.norm(v)) for k, v in drifted.items()}
            self.notes.append(RESOLUTION + ", ".join(f"d{k} {v:.1e}" for k, v in self.resolution.items()))
        return base
