"""Replaying predictions with MuJoCo's own contacts ("contacts" mode).

The hand/object geom pairs of the grasp become explicit MuJoCo contact pairs (every other
collision off) whose normal stiffness equals K_c's: with solref = (-K, -B) and a constant
impedance solimp = (d, d, ...), MuJoCo's static normal force is K depth / ((1 - d) A), with A
the constraint's ``efc_diagA`` at the reference, so K = k_n (1 - d) A for a normal stiffness
k_n = n^T K_c n. A pair margin of fc0_n / k_n makes the reference carry the normal preload.
Elliptic cones with noslip iterations keep friction from creeping under a held load.

What this mode cannot represent, and why its agreement is reported separately:

- MuJoCo's friction has no tangential spring: tangential contact compliance (the tangential
  part of K_c) is replaced by an almost rigid friction constraint;
- contacts are re-detected every step, so contact points roll and slide over the surfaces
  instead of staying material points. This changes first-order preload effects too: on a pinch
  under gravity, pushing along the pinch axis, the model (and spring mode) tilts the box by
  -8e-6 rad per 3.8e-3 N through the moment of the weight-carrying friction forces at their
  material points; MuJoCo, whose friction acts at the re-detected contact points, does not tilt
  it (2e-8), while the displacement along the push agrees to 0.15%;
- soft-finger and complete contacts' moment stiffness is not represented (condim 4/6 adds
  torsional friction, again without a spring).

- friction creeps: MuJoCo's soft friction lets a held tangential load slide slowly even with
  noslip iterations (measured on a pinch grasp under gravity: 8e-7 m/s with 20 noslip
  iterations, 3.5 cm/s without), so a grasp that leans on friction has no strict static
  equilibrium here.

Because of the creep, a contacts-mode run simulates a fixed window (``periods`` of the slowest
mode) and reports the *difference* between the run with the input and a baseline run without
it: the creep cancels to first order. A run counts as settled when the motion left at the end
of the window, |v| / omega_min, is below ``settle_fraction`` of the input's displacement scale;
the residual and velocity are reported either way.

Joint and synergy springs and the external wrench are those of spring mode
(:class:`graspkit.sim.springs.SpringReplay`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import SimulationError
from ..scene.detection import pair_wrench
from ..scene.grasp import Grasp
from .settle import Replay, Settle
from .springs import SpringReplay

__all__ = ["ContactReplay", "LIMITATIONS"]

LIMITATIONS = (
    "contacts mode: MuJoCo's friction has no tangential spring (the tangential part of K_c is not represented), "
    "contact points roll and slide instead of staying material points, and moment stiffness of soft-finger or "
    "complete contacts is not represented, and friction creeps under a held tangential load (responses are "
    "differences to a baseline run over the same window); compare its agreement with spring mode's"
)
CONDIM = {"hard_finger": 3, "soft_finger": 4, "complete": 6, "planar_hard_finger": 3, "planar_soft_finger": 4}


class ContactReplay(SpringReplay):
    """Contacts-mode replay (see the module doc). ``impedance`` is d, ``friction`` the sliding
    friction coefficient of every pair."""

    mode = "contacts"

    def __init__(self, grasp: Grasp, *, impedance: float = 0.9, friction: float = 2.0, periods: float = 10.0,
                 settle_fraction: float = 1e-2, **kwargs):
        if grasp.model.actuation.rigid:
            raise SimulationError(
                f"contacts mode replays chains on free joints; the actuation {grasp.model.actuation.describe()} ties "
                "the joints to the synergy (use spring mode)"
            )
        self.impedance, self.friction = impedance, friction
        self.settle_fraction = settle_fraction
        super().__init__(grasp, **kwargs)
        self.window = periods * 2 * np.pi / self.omega_min
        self._baseline: Replay | None = None
        self.notes.append(LIMITATIONS)

    def run(self, *, dw=None, dref=None, progress=None, on_frame=None, frame_every=None) -> Replay:
        """The response to the input over the window: (run with input) - (baseline without)."""
        if self._baseline is None:
            self._baseline = self._window_run(None, None, progress, None, None)
        out = self._window_run(dw, dref, progress, on_frame, frame_every)
        outputs = {k: out.outputs[k] - self._baseline.outputs[k] for k in out.outputs}
        dw0 = np.zeros_like(self.w0) if dw is None else np.asarray(dw, float)
        ds0 = np.zeros(self.nref) if dref is None else np.asarray(dref, float)
        scale = self.displacement_scale(dw0, ds0)
        st = out.settle
        settled = st.velocity_displacement <= self.settle_fraction * scale
        return Replay(outputs, Settle(settled, st.time, st.steps, st.residual, st.velocity, st.residual_displacement,
                                      st.velocity_displacement, self.settle_fraction * scale, st.wall_time))

    def _window_run(self, dw, dref, progress, on_frame, frame_every) -> Replay:
        saved = self.max_time, self.tolerance
        self.max_time, self.tolerance = self.window, 0.0  # run the whole window
        try:
            return SpringReplay.run(self, dw=dw, dref=dref, progress=progress, on_frame=on_frame,
                                    frame_every=frame_every)
        finally:
            self.max_time, self.tolerance = saved

    # --- the model with calibrated contact pairs ----------------------------------------------------
    def _build_model(self, grasp: Grasp) -> mujoco.MjModel:
        scene = grasp.scene
        if scene.mjspec is None:
            raise SimulationError("contacts mode needs the scene's MjSpec (load the grasp with graspkit.scene.grasp.load_grasp)")
        spec = scene.mjspec.copy()
        for geom in spec.geoms:
            geom.contype, geom.conaffinity = 0, 0
        pairs = {}
        for i, (c, info) in enumerate(zip(scene.contacts, grasp.contacts)):
            key = (c.hand_geom, c.object_geom)
            if key not in pairs:
                names = [self._geom_name(spec, scene, g, i) for g in key]
                pair = spec.add_pair(geomname1=names[0], geomname2=names[1])
                pair.condim = CONDIM[info.model]
                pair.friction = [self.friction, self.friction, 0.005, 1e-4, 1e-4]
                pair.solref = [-1.0, -1.0]
                pair.solimp = [self.impedance, self.impedance, 0.001, 0.5, 2.0]
                pairs[key] = len(pairs)
        try:
            m = spec.compile()
        except ValueError as exc:
            raise SimulationError(f"contacts mode could not build its contact pairs: {str(exc).strip()}") from None
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        m.opt.noslip_iterations = max(int(m.opt.noslip_iterations), 20)
        m.opt.impratio = max(float(m.opt.impratio), 10.0)
        self._pairs = pairs
        self._calibrate(m, grasp)
        return m

    @staticmethod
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
        """fc from MuJoCo's contacts (mj_contactForce), in graspkit's object-attached frames.
        MuJoCo applies them itself; nothing is added to ``qfrc``."""
        m, d = self.model, self.data
        scene = self.grasp.scene
        out = []
        for c, mc in zip(scene.contacts, self.contacts):
            Rc, p_o = self.forces.contact_frame(mc)
            F, M = pair_wrench(m, d, c.hand_geom, c.object_geom, p_o)
            out.append(mc.B @ np.concatenate([Rc.T @ F, Rc.T @ M]))
        return np.concatenate(out)

    def _residual(self, qfrc: np.ndarray) -> np.ndarray:
        return qfrc[self.dofs] + self.data.qfrc_constraint[self.dofs]

    def final_state(self, dw, dref, state: dict) -> dict:
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)  # contact forces consistent with the final positions
        qfrc = np.zeros(m.nv)
        return self._state_forces(dw, dref, qfrc)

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
