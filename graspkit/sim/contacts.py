"""Replaying predictions with MuJoCo's own contacts ("contacts" mode).

The hand/object geom pairs of the grasp become explicit MuJoCo contact pairs whose normal
stiffness and preload are K_c's and fc0's (:mod:`graspkit.sim.pairs`). Elliptic cones, noslip
iterations and a large friction impedance ratio make the friction stick: MuJoCo's soft friction
has no position term, so under a held tangential load it creeps (measured on the seed power grasp
pushed along x: 3e-7 m/s with impratio 10 and 20 noslip iterations, an error of 1e-2 after a
window of 30 s; none left at 1e7). On the Shadow hand's wrapping grasps the creep is proportional
to 1 / impratio (2.2e-4 N/s of the determined contact forces at 1e7, 2.3e-9 at 1e12) and does not
change with the noslip iterations (20 to 1000) or the time step; above 1e7 some replays diverge
there (MuJoCo: bad acceleration at 1e8 and 1e9), so the ratio stays 1e7 and the creep is measured.

MuJoCo's mechanics is the rolling-contact model (:mod:`graspkit.scene.rolling`): contacts
re-detected every step, friction (and torsion, condim 4) sticking without a spring. For a
rolling grasp the replay measures fc in that model's frames, about MuJoCo's contact points; for
a material-point grasp in the object-attached frames about the material points, and the
validation reports how far the two models' predictions are apart. The replay's damping and
step come from the modes of the grasp with the sticking directions held rigid
(:class:`~graspkit.sim.modes.ConstrainedModes`).

A run reports the *difference* to a baseline run without the input at the same time step and
the same simulated time (its state at every step is kept, :mod:`graspkit.sim.track`): what the
reference does by itself cancels whenever a run ends. It settles by spring mode's criterion
within a window of ``periods`` of the slowest mode, watching the velocity it adds to the
baseline's at the same time, with a floor: a run counts as settled once it moves no more than
:data:`DRIFT` times the baseline does at the end of its window. Once that velocity is steady (a
creep), the residual it waits for excludes graspkit's damping of it, the force that holds a
steady creep. The creep a run's input adds (how fast its difference to the baseline still
changes at its end, times its time) comes with it, and errors below twice that are not resolved.
For the rolling model the velocity that must die out is its part in the motions sticking allows,
and a validation compares what sticking determines (:mod:`graspkit.sim.sticking`). A run that
does not settle at the coarse step is run again at a finer one.

Joint and synergy springs and the external wrench are those of spring mode
(:class:`graspkit.sim.springs.SpringReplay`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import SimulationError
from ..scene.detection import pair_wrenches
from ..scene.grasp import Grasp
from ..scene.rolling import nearest_contacts, rotations_between
from .modes import ConstrainedModes, tangent_stiffness
from .baseline import DRIFT, Baselines
from .pairs import contact_pairs_model
from .settle import Replay
from .springs import SpringReplay
from .sticking import Determinate, sticking_system
from .track import Track

__all__ = ["ContactReplay", "LIMITATIONS"]

LIMITATIONS = (
    "contacts mode on the material-point model: MuJoCo's contact points roll (re-detected every step) and its friction "
    "sticks without a tangential spring, so the replay follows the rolling-contact model; the 'model difference' line "
    "says how far the two models' predictions are apart"
)
LIMITATIONS_ROLLING = (
    "contacts mode, rolling-contact model: graspkit predicts MuJoCo's contact mechanics (re-detected points and "
    "normals, sticking friction); responses are differences to a baseline run without the input"
)
#: defaults under which the bundled models agree (see docs/guides/contact-models.md). The settle
#: tolerance: MuJoCo's replays keep slow decays (0.13 s on the tripod, ten time constants of its slowest
#: mode) that the velocity test took for settled at 1e-6 (5e-5 of the pinch synergy's du unfinished
#: there); at 1e-8 some runs do not settle within the window
PERIODS, SETTLE_TOLERANCE, NOSLIP_ITERATIONS = 10.0, 1e-7, 20
#: a run has settled into a steady creep once the velocity it adds changes by less than the
#: settle tolerance over both of these spans [1 / omega_min] (incommensurate: no mode's period fits both)
STEADY = (1.0, 0.618)
STEADY_EVERY = 16  # steps between those checks (each costs four velocity look-ups)
#: the time step, times 1 / omega of the fastest mode with sticking contacts (the fine one after a
#: replay that did not settle). At 0.1 the replays carry a first-order error of their own (the tripod's
#: pinch synergy: du 4e-10 m from amplitude 3e-3 down, order 1.3; the seed's third joint input: dfc
#: order 1.79); at 0.03 and 0.02 the errors fall with the amplitude squared
STEP_FRACTION, FINE_STEP_FRACTION = 0.03, 0.01


class ContactReplay(Baselines, SpringReplay):
    """Contacts-mode replay (see the module doc). ``impedance`` is d, ``friction`` the sliding
    friction coefficient of every pair, ``noslip`` MuJoCo's noslip iterations; a run settles by
    spring mode's criterion (``tolerance`` of the input's displacement scale, or the baseline's
    drift) within a window of ``periods`` of the slowest mode."""

    mode = "contacts"
    _steady = False  # the last settling check found a steady creep
    _stepping, _watched = False, True  # within a step's evaluation; a recording watches every frame

    def __init__(self, grasp: Grasp, *, impedance: float = 0.9, friction: float = 2.0, periods: float = PERIODS,
                 tolerance: float = SETTLE_TOLERANCE, noslip: int = NOSLIP_ITERATIONS, **kwargs):
        if grasp.model.actuation.rigid and not getattr(self, "inputs", None):  # mujoco mode's MuJoCo inputs: MuJoCo's chain
            raise SimulationError(f"contacts mode replays chains on free joints; the actuation "
                                  f"{grasp.model.actuation.describe()} ties the joints to the synergy (use spring mode)")
        self.impedance, self.friction, self.noslip = impedance, friction, int(noslip)
        self.rolling = grasp.spec.conventions.contact == "rolling"
        Kn, A, normals = sticking_system(grasp)
        self._sticking = Kn, A
        super().__init__(grasp, tolerance=tolerance, **kwargs)
        self.periods = float(periods)
        self.window = periods * 2 * np.pi / self.omega_min
        self._init_baselines()
        self._track: Track | None = None  # the running one's
        # the rolling model: what sticking determines is compared, the rest reported beside
        self.determinate = Determinate(A, normals, grasp.model.J.shape[1]) if self.rolling else None
        self.retried = 0  # replays run again at the fine step
        self._pairs, self._normals_ref = _pairs(grasp, self.contacts)
        self.notes.extend(_notes(grasp, self.rolling, self.determinate))
        self._object_bodies = object_bodies(self.model, grasp)

    def settings(self) -> str:
        return _settings(self)

    def _damping_and_step(self) -> None:
        """MuJoCo's mechanics: normal springs, sticking friction (:class:`ConstrainedModes`)."""
        self._M = self._mass()
        Kn, A = self._sticking
        K = tangent_stiffness(self.grasp.model, self.network, Kc=Kn)
        self.modes = ConstrainedModes(K, self._M, A)
        self.omega_min, self.omega_max, self.C = self.modes.omega_min, self.modes.omega_max, self.modes.C
        # MuJoCo's constraints are implicit; graspkit's explicit modal damping bounds the step
        self.model.opt.timestep = STEP_FRACTION / self.omega_max

    def run(self, *, dw=None, dref=None, progress=None, on_frame=None, frame_every=None) -> Replay:
        """The response to the input, settled by spring mode's criterion within the window: (run
        with input) - (baseline without, at the same time step and simulated time), so that what
        the reference itself does cancels; ``creep`` the creep the input adds (:mod:`graspkit.sim.track`)."""
        dw = np.zeros_like(self.w0) if dw is None else np.asarray(dw, dtype=float)
        dref = np.zeros(self.nref) if dref is None else np.asarray(dref, dtype=float)
        self._baseline_at(self.timestep, progress)
        out, track = self._window_run(dw, dref, progress, on_frame, frame_every)
        if out.settle.settled:
            return self._difference(dw, dref, out, track)
        # a larger input can set up an oscillation that the coarse step sustains: this one again, finer
        coarse = self.timestep
        self.model.opt.timestep = FINE_STEP_FRACTION / self.omega_max
        try:
            self._baseline_at(self.timestep, progress)
            out, track = self._window_run(dw, dref, progress, on_frame, frame_every)
            result = self._difference(dw, dref, out, track)
        finally:
            self.model.opt.timestep = coarse
        if not self.retried:
            self.notes.append(f"replays that did not settle at the time step {coarse:.3g} s ran again at "
                              f"{FINE_STEP_FRACTION / self.omega_max:.3g} s (against a baseline at that step)")
        self.retried += 1
        return result

    def displacement_scale(self, dw, dref) -> float:
        """The input's displacement scale, or the baseline's drift over the tolerance where that is
        larger: the reference itself creeps (MuJoCo's friction has no position term), so a run
        counts as settled once it moves no more than the baseline does."""
        return max(super().displacement_scale(dw, dref), self.drift / self.tolerance)

    def settling_velocity(self, v: np.ndarray) -> np.ndarray:
        """The velocity a run waits for (:func:`graspkit.sim.settle.settle`): the one its input adds
        to the baseline's at the same time, or, once smaller, how much that still changes over the
        :data:`STEADY` spans (a steady creep: its effect is the run's ``creep``); for the rolling
        model the part in the motions sticking allows (motion against sticking is creep, which a
        validation does not compare, :mod:`graspkit.sim.sticking`)."""
        self._steady = False
        base = self._tracks.get(self.timestep) if self._track is not None else None
        if base is None:
            return self._allowed(v)
        t, step = self.data.time, self.timestep
        added = self._allowed(v - base.velocity(t, step)[self.dofs])  # what the input adds to the baseline's
        if t < STEADY[0] / self.omega_min or len(self._track) % STEADY_EVERY:
            return added
        # or how much that still changes: a steady creep, which MuJoCo's friction keeps up under a load
        change = [added - self._allowed(self._track.velocity(t - s / self.omega_min, step)[self.dofs]
                                        - base.velocity(t - s / self.omega_min, step)[self.dofs]) for s in STEADY]
        change = np.maximum(*np.abs(change))
        self._steady = bool(np.max(change) < np.max(np.abs(added)))
        return change if self._steady else added

    def settling_residual(self, r: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The force a run waits to vanish: the residual, less in a steady creep the damping that holds it."""
        return r - self.C @ v if self._steady else r

    def _allowed(self, v: np.ndarray) -> np.ndarray:
        return v if self.determinate is None or self.determinate.trivial else self.determinate.motions @ v

    def evaluate(self, dw, dref):
        self._stepping = True  # fc is measured at the run's end (final_state), each step only when watched
        try:
            out = super().evaluate(dw, dref)
        finally:
            self._stepping = False
        if self._track is not None:
            self._track.record(self.data.time)  # the state a run that settles now ends in
        return out

    def final_state(self, dw, dref, state: dict) -> dict:
        if self._track is not None and (not self._track.times or self._track.times[-1] != self.data.time):
            self._track.record(self.data.time)  # the end of the window: the state after the last step
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)  # contact forces consistent with the final positions
        qfrc = np.zeros(m.nv)
        state = self._state_forces(dw, dref, qfrc)
        return {**state, "residual": self._residual(qfrc)}

    def begin(self) -> None:
        self.reference_residual()  # at rest at the reference, with MuJoCo's contact forces there (the first residual)

    def advance(self, r: np.ndarray, v: np.ndarray, steps: int) -> float:
        """Spring mode's step; a run whose object no longer touches anything stops (MuJoCo let go of it)."""
        t = super().advance(r, v, steps)
        if steps % 64 == 0 and not self._holds_object():
            raise SimulationError(f"the object left the hand at t = {t:.3g} s (no contact of it is left): MuJoCo does "
                                  "not hold the grasp under this input (a smaller amplitude may stay in the linear regime)")
        return t

    def _holds_object(self) -> bool:
        d = self.data
        if d.ncon == 0:
            return False
        return bool(self._object_bodies[self.model.geom_bodyid[d.contact.geom[: d.ncon]]].any())

    def _window_run(self, dw, dref, progress, on_frame, frame_every) -> tuple[Replay, Track]:
        """A run within the window, and its track."""
        saved = self.max_time
        self.max_time, self._track, self._watched = self.window, Track(self.data), on_frame is not None
        try:
            out = SpringReplay.run(self, dw=dw, dref=dref, progress=progress, on_frame=on_frame, frame_every=frame_every)
            return out, self._track
        finally:
            self.max_time, self._track, self._watched = saved, None, True

    # --- the model with calibrated contact pairs ----------------------------------------------------
    def _build_model(self, grasp: Grasp) -> mujoco.MjModel:
        m, self._pairs, notes = contact_pairs_model(grasp, impedance=self.impedance, friction=self.friction,
                                                    noslip=self.noslip)
        self.notes.extend(notes)
        return m

    # --- forces: MuJoCo's, measured ---------------------------------------------------------------
    def _contact_forces(self, qfrc: np.ndarray) -> np.ndarray:
        """fc from MuJoCo's contacts (mj_contactForce), in the validated model's frames: the
        object-attached frames about the material points, or for the rolling model the frames
        of MuJoCo's own contact (:mod:`graspkit.scene.rolling`) about its point. MuJoCo applies
        the forces itself; nothing is added to ``qfrc``. None while stepping unwatched (nothing reads it)."""
        if self._stepping and not self._watched:
            return None
        m, d = self.model, self.data
        Rc, p_o = self.forces.now()[:2]
        if self.rolling:
            Rc, p_o = mujoco_frames(d, self._pairs, self._normals_ref, Rc, p_o)
        F, M = pair_wrenches(m, d, self._pairs, p_o)
        return self.forces.components(Rc, F, M)

    def _residual(self, qfrc: np.ndarray) -> np.ndarray:
        return qfrc[self.dofs] + self.data.qfrc_constraint[self.dofs]

    def reference_residual(self) -> float:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.qpos_ref
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        qfrc = np.zeros(m.nv)
        self._state_forces(np.zeros_like(self.w0), np.zeros(self.nref), qfrc)
        d.qfrc_applied[:] = qfrc
        mujoco.mj_forward(m, d)
        return float(np.max(np.abs(self._residual(d.qfrc_applied))))


def _settings(r: ContactReplay) -> str:
    """The settings line of a contacts-mode replay."""
    own = f"{r.drift / DRIFT:.1e}" if r._baselines else "measured by the first run"
    return (f"mode contacts ({'rolling' if r.rolling else 'material-point'} model), settled when the residual "
            f"force and the velocity the input adds (or its change over {STEADY[0]:g} and {STEADY[1]:g} time "
            f"constants of the slowest mode: a steady creep) imply displacements below {r.tolerance:g} of the "
            f"input's or {DRIFT:g} x the baseline's own after its window ({own}), whichever is larger, within "
            f"{r.periods:g} periods of the slowest mode ({r.window:.3g} s), time step {r.timestep:g} s, noslip "
            f"iterations {r.noslip}, slowest/fastest mode {r.omega_min:.3g}/{r.omega_max:.3g} rad/s "
            "(sticking contacts)")


def _notes(grasp: Grasp, rolling: bool, determinate) -> list[str]:
    """What a contacts-mode validation says first: which model it checks, and where the analysis
    found the grasp over-constrained or a contact on its cone's boundary (why a replay disagrees)."""
    notes = [LIMITATIONS_ROLLING if rolling else LIMITATIONS]
    notes += [n.removeprefix("contacts: ") for n in grasp.notes
              if ("sticking" in n and "rank" in n) or "locks" in n or "cone's boundary" in n or "no normal force" in n]
    if determinate is not None and not determinate.trivial:
        notes.append("compared: what sticking determines, the motions it allows and the friction forces that load "
                     "the grasp (normal forces whole); the rest is the sticking springs' O(1e-6) in the model and "
                     "creep or solver resolution in MuJoCo, shown per case as 'not determined by sticking'")
    return notes


def _pairs(grasp: Grasp, contacts) -> tuple[list, np.ndarray]:
    """The grasp's (hand geom, object geom) pairs, and each reference normal in its material
    contact frame's axes (for :func:`mujoco_frames`)."""
    cs = grasp.scene.contacts
    normals = np.array([mc.frame.T @ np.asarray(c.normal, float) for c, mc in zip(cs, contacts)])
    return [(c.hand_geom, c.object_geom) for c in cs], normals


def mujoco_frames(d: mujoco.MjData, pairs, normal_ref: np.ndarray, Rc: np.ndarray,
                  p_o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_c, points) of the rolling model (:mod:`graspkit.scene.rolling`): each contact's object-
    attached frame ``Rc`` turned from its reference normal (``normal_ref``, in the frame's axes)
    onto the normal of MuJoCo's contact of its geom pair nearest the material point ``p_o``,
    about that contact's point. Where a pair has separated (no force) ``Rc`` and ``p_o`` stay."""
    k, n = nearest_contacts(d, pairs, p_o)
    found = k >= 0
    if not found.any():
        return Rc, p_o
    a = (Rc[found] @ normal_ref[found][..., None])[..., 0]  # the reference normal, carried by the object
    Rc, p_o = Rc.copy(), p_o.copy()
    Rc[found] = rotations_between(a, n[found]) @ Rc[found]
    p_o[found] = d.contact.pos[k[found]]
    return Rc, p_o


def object_bodies(m: mujoco.MjModel, grasp: Grasp) -> np.ndarray:
    """Mask (nbody,) of the object's bodies (its body's subtree)."""
    from ..scene.mjcf import subtree

    out = np.zeros(m.nbody, dtype=bool)
    out[list(subtree(m, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, grasp.spec.object)))] = True
    return out
