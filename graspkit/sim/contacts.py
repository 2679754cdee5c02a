"""Replaying predictions with MuJoCo's own contacts ("contacts" mode).

The hand/object geom pairs of the grasp become explicit MuJoCo contact pairs (every other
collision off) whose normal stiffness equals K_c's: with solref = (-K, -B) and a constant
impedance solimp = (d, d, ...), MuJoCo's static normal force is K depth / ((1 - d) A), with A
the constraint's ``efc_diagA`` at the reference, so K = k_n (1 - d) A for a normal stiffness
k_n = n^T K_c n. A pair margin of fc0_n / k_n makes the reference carry the normal preload.
Elliptic cones, noslip iterations and a friction impedance ratio of :data:`IMPRATIO` make the
friction stick: MuJoCo's soft friction has no position term, so under a held tangential load it
creeps (measured on the seed power grasp pushed along x: 3e-7 m/s with impratio 10 and 20 noslip
iterations, an error of 1e-2 after a window of 30 s; none left at 1e7).

MuJoCo's mechanics is the rolling-contact model (:mod:`graspkit.scene.rolling`): contacts
re-detected every step, friction (and torsion, condim 4) sticking without a spring. For a
rolling grasp the replay measures fc in that model's frames, about MuJoCo's contact points; for
a material-point grasp in the object-attached frames about the material points, and the
validation reports how far the two models' predictions are apart. The replay's damping and
step come from the modes of the grasp with the sticking directions held rigid
(:class:`~graspkit.sim.modes.ConstrainedModes`).

A run settles by spring mode's criterion within a window of ``periods`` of the slowest mode, and
reports the *difference* to a baseline run without the input (what the reference does by itself
cancels). A run that does not settle at the coarse step is run again at a finer one.

Joint and synergy springs and the external wrench are those of spring mode
(:class:`graspkit.sim.springs.SpringReplay`).
"""

from __future__ import annotations

import mujoco
import numpy as np
import scipy.linalg

from ..errors import SimulationError
from ..model.stiffness import sticking_rows
from ..scene.detection import pair_wrench
from ..scene.grasp import Grasp
from ..scene.rolling import nearest_contact, normal_components, rotation_between
from .modes import ConstrainedModes, tangent_stiffness
from .settle import Replay
from .springs import SpringReplay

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
#: defaults under which the bundled models agree (see the README's contacts-mode section)
PERIODS, SETTLE_TOLERANCE, NOSLIP_ITERATIONS = 10.0, 1e-6, 20
NOSLIP_TOLERANCE, SOLVER_TOLERANCE = 1e-12, 1e-12
#: friction this much harder than the normal direction: its creep under a held load then vanishes
IMPRATIO = 1e7
#: the time step, times 1 / omega of the fastest mode with sticking contacts (the fine one after a
#: replay that did not settle)
STEP_FRACTION, FINE_STEP_FRACTION = 0.1, 0.02
CONDIM = {"hard_finger": 3, "soft_finger": 4, "complete": 6, "planar_hard_finger": 3, "planar_soft_finger": 4}


class ContactReplay(SpringReplay):
    """Contacts-mode replay (see the module doc). ``impedance`` is d, ``friction`` the sliding
    friction coefficient of every pair, ``noslip`` MuJoCo's noslip iterations; a run settles by
    spring mode's criterion (``tolerance`` of the input's displacement scale) within a window of
    ``periods`` of the slowest mode."""

    mode = "contacts"

    def __init__(self, grasp: Grasp, *, impedance: float = 0.9, friction: float = 2.0, periods: float = PERIODS,
                 tolerance: float = SETTLE_TOLERANCE, noslip: int = NOSLIP_ITERATIONS, **kwargs):
        if grasp.model.actuation.rigid:
            raise SimulationError(
                f"contacts mode replays chains on free joints; the actuation {grasp.model.actuation.describe()} ties "
                "the joints to the synergy (use spring mode)"
            )
        self.impedance, self.friction, self.noslip = impedance, friction, int(noslip)
        self.rolling = grasp.spec.conventions.contact == "rolling"
        self._sticking = _sticking_rows(grasp)
        super().__init__(grasp, tolerance=tolerance, **kwargs)
        self.periods = float(periods)
        self.window = periods * 2 * np.pi / self.omega_min
        self._baseline: Replay | None = None
        self.retried = 0  # replays run again at the fine step
        self.notes.append(LIMITATIONS_ROLLING if self.rolling else LIMITATIONS)
        # where sticking over-constrains the grasp the analysis said so: why a replay disagrees there
        self.notes.extend(n.removeprefix("contacts: ") for n in grasp.notes if ("sticking" in n and "rank" in n) or "locks" in n)

    def settings(self) -> str:
        return (f"mode contacts ({'rolling' if self.rolling else 'material-point'} model), settled when the residual "
                f"force and the velocity imply displacements below {self.tolerance:g} of the input's, within "
                f"{self.periods:g} periods of the slowest mode ({self.window:.3g} s), time step {self.timestep:g} s, noslip "
                f"iterations {self.noslip}, slowest/fastest mode {self.omega_min:.3g}/{self.omega_max:.3g} rad/s "
                "(sticking contacts)")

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
        with input) - (baseline without), so that what the reference itself does cancels."""
        if self._baseline is None:
            self._baseline = self._window_run(None, None, progress, None, None)
        out = self._window_run(dw, dref, progress, on_frame, frame_every)
        if not out.settle.settled:
            # a larger input can set up an oscillation that the coarse step sustains: this one again, finer
            coarse = self.timestep
            self.model.opt.timestep = FINE_STEP_FRACTION / self.omega_max
            try:
                out = self._window_run(dw, dref, progress, on_frame, frame_every)
            finally:
                self.model.opt.timestep = coarse
            if not self.retried:
                self.notes.append(f"replays that did not settle at the time step {coarse:.3g} s ran again at "
                                  f"{FINE_STEP_FRACTION / self.omega_max:.3g} s")
            self.retried += 1
        outputs = {k: out.outputs[k] - self._baseline.outputs[k] for k in out.outputs}
        return Replay(outputs, out.settle)

    def begin(self) -> None:
        self.reference_residual()  # at rest at the reference, with MuJoCo's contact forces there (the first residual)

    def _window_run(self, dw, dref, progress, on_frame, frame_every) -> Replay:
        saved = self.max_time
        self.max_time = self.window
        try:
            return SpringReplay.run(self, dw=dw, dref=dref, progress=progress, on_frame=on_frame, frame_every=frame_every)
        finally:
            self.max_time = saved

    # --- the model with calibrated contact pairs ----------------------------------------------------
    def _build_model(self, grasp: Grasp) -> mujoco.MjModel:
        scene = grasp.scene
        if scene.mjspec is None:
            raise SimulationError("contacts mode needs the scene's MjSpec (load the grasp with graspkit.scene.grasp.load_grasp)")
        spec = scene.mjspec.copy()
        for geom in spec.geoms:
            geom.contype, geom.conaffinity = 0, 0
        for pair in list(spec.pairs):  # the MJCF's own pairs (e.g. hand/hand): the model has none of them
            spec.delete(pair)
        pairs = {}
        for i, (c, info) in enumerate(zip(scene.contacts, grasp.contacts)):
            key = (c.hand_geom, c.object_geom)
            if key not in pairs:
                names = [_geom_name(spec, scene, g, i) for g in key]
                pair = spec.add_pair(geomname1=names[0], geomname2=names[1])
                pair.condim = CONDIM[info.model]
                # torsional and rolling friction as generous as the sliding one over the scene's extent: all stick
                reach = self.friction * float(scene.model.stat.extent)
                pair.friction = [self.friction, self.friction, reach, reach, reach]
                pair.solref = [-1.0, -1.0]
                pair.solimp = [self.impedance, self.impedance, 0.001, 0.5, 2.0]
                pairs[key] = len(pairs)
        try:
            m = spec.compile()
        except ValueError as exc:
            raise SimulationError(f"contacts mode could not build its contact pairs: {str(exc).strip()}") from None
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        m.opt.noslip_iterations = max(int(m.opt.noslip_iterations), self.noslip)
        m.opt.noslip_tolerance = min(float(m.opt.noslip_tolerance), NOSLIP_TOLERANCE)
        m.opt.tolerance = min(float(m.opt.tolerance), SOLVER_TOLERANCE)
        m.opt.impratio = max(float(m.opt.impratio), IMPRATIO)
        # the compiled model numbers its pairs in its own order: look each one up by its geoms
        self._pairs = {key: next(p for p in range(m.npair) if {int(m.pair_geom1[p]), int(m.pair_geom2[p])} == set(key))
                       for key in pairs}
        self._calibrate(m, grasp)
        return m

    def _normal(self, grasp: Grasp, i: int) -> tuple[float, float]:
        """(k_n, fc0_n): the normal stiffness and normal preload of contact i."""
        mc, info = grasp.material[i], grasp.contacts[i]
        start = sum(c.size for c in grasp.material[:i])
        block = grasp.model.Kc[start : start + mc.size, start : start + mc.size]
        K6 = mc.B.T @ block @ mc.B
        n = mc.frame.T @ np.asarray(info.normal)
        f6 = mc.B.T @ grasp.fc[start : start + mc.size]
        return float(n @ K6[:3, :3] @ n), float(n @ f6[:3])

    def _calibrate(self, m: mujoco.MjModel, grasp: Grasp) -> None:
        scene = grasp.scene
        d = mujoco.MjData(m)
        d.qpos[:] = scene.qpos_ref
        m.pair_margin[:] = 1e-3 * float(m.stat.extent)  # detect the touching pairs for A
        mujoco.mj_forward(m, d)
        done = set()
        for i, c in enumerate(scene.contacts):
            p = self._pairs[(c.hand_geom, c.object_geom)]
            if p in done:
                continue
            done.add(p)
            hits = [k for k in range(d.ncon) if {int(d.contact[k].geom1), int(d.contact[k].geom2)} == {c.hand_geom, c.object_geom}]
            if not hits:
                raise SimulationError(f"contacts mode: MuJoCo finds no contact for pair {p} (contact {i}) at the reference")
            k_n, f_n = self._normal(grasp, i)
            if k_n <= 0:
                raise SimulationError(f"contacts mode: contact {i} has no normal stiffness (n^T K_c n = {k_n:g})")
            A = float(d.efc_diagA[d.contact[hits[0]].efc_address])
            dist = float(d.contact[hits[0]].dist)
            K = k_n * (1.0 - self.impedance) * A
            # critical damping of the normal direction (effective mass 1 / A), in solref's units
            B = 2.0 * (1.0 - self.impedance) * np.sqrt(k_n * A)
            m.pair_solref[p] = [-K, -B]
            m.pair_margin[p] = dist + f_n / k_n
            if f_n < 0:
                self.notes.append(f"contact {i} has a pulling normal preload ({f_n:g}); MuJoCo's contacts only push")

    # --- forces: MuJoCo's, measured ---------------------------------------------------------------
    def _contact_forces(self, qfrc: np.ndarray) -> np.ndarray:
        """fc from MuJoCo's contacts (mj_contactForce), in the validated model's frames: the
        object-attached frames about the material points, or for the rolling model the frames
        of MuJoCo's own contact (:mod:`graspkit.scene.rolling`) about its point. MuJoCo applies
        the forces itself; nothing is added to ``qfrc``."""
        m, d = self.model, self.data
        scene = self.grasp.scene
        out = []
        for c, mc in zip(scene.contacts, self.contacts):
            Rc, p_o = self.forces.contact_frame(mc)
            if self.rolling:
                Rc, p_o = mujoco_contact_frame(d, c, mc, Rc, p_o)
            F, M = pair_wrench(m, d, c.hand_geom, c.object_geom, p_o)
            out.append(mc.B @ np.concatenate([Rc.T @ F, Rc.T @ M]))
        return np.concatenate(out)

    def _residual(self, qfrc: np.ndarray) -> np.ndarray:
        return qfrc[self.dofs] + self.data.qfrc_constraint[self.dofs]

    def final_state(self, dw, dref, state: dict) -> dict:
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)  # contact forces consistent with the final positions
        qfrc = np.zeros(m.nv)
        state = self._state_forces(dw, dref, qfrc)
        return {**state, "residual": self._residual(qfrc)}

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


def _sticking_rows(grasp: Grasp) -> tuple[np.ndarray, np.ndarray]:
    """(K_n, A): MuJoCo's contacts as springs along the normals alone (K_c's normal stiffness
    n^T K_c n per contact) and the rows A over (q, u) of the directions its friction holds
    (:func:`graspkit.model.stiffness.sticking_rows`)."""
    gm = grasp.model
    normals = [normal_components(mc, c.normal) for c, mc in zip(grasp.contacts, grasp.material)]
    blocks, start = [], 0
    for n, mc in zip(normals, grasp.material):
        sl = slice(start, start + mc.size)
        start += mc.size
        blocks.append(float(n @ gm.Kc[sl, sl] @ n) * np.outer(n, n))
    return scipy.linalg.block_diag(*blocks), sticking_rows(gm.J, gm.G, normals, [mc.size for mc in grasp.material])


def mujoco_contact_frame(d: mujoco.MjData, c, mc, Rc: np.ndarray, p_o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_c, point) of the rolling model for MuJoCo's contact of the pair of ``c`` nearest the
    material point ``p_o`` (:mod:`graspkit.scene.rolling`); ``Rc`` is the object-attached frame."""
    found = nearest_contact(d, c.hand_geom, c.object_geom, p_o)
    if found is None:
        return Rc, p_o  # the pair separated: no force, the frame does not matter
    con, n = found
    turn = Rc @ mc.frame.T  # R_o R_o(0)^T
    return rotation_between(turn @ np.asarray(c.normal), n) @ Rc, np.array(con.pos)


def _geom_name(spec, scene, g: int, i: int) -> str:
    m = scene.model
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
    if name:
        return name
    body = spec.body(scene.body_name(int(m.geom_bodyid[g])))
    if body is None:
        raise SimulationError(f"contacts mode: contact {i}'s geom {g} is unnamed, on an unnamed body; name them")
    geom = body.geoms[g - int(m.body_geomadr[m.geom_bodyid[g]])]
    geom.name = f"graspkit_geom{g}"
    return geom.name
