"""One analysis model for many configurations (batches).

:func:`graspkit.scene.scene.load_scene` compiles the MJCF with the object's virtual chain for
every configuration, since the chain's pose and axes are the object's at the reference. A
:class:`SceneTemplate` compiles it once, at a generic pose, and for each configuration writes the
object's pose (``body_pos``, ``body_quat``) and the chain's axes (``jnt_axis``) into the compiled
model, then recomputes MuJoCo's configuration-dependent constants (``mj_setConst``: the inverse
weights behind ``efc_diagA`` and the contact stiffness). The generic orientation keeps MuJoCo from
taking axis-aligned shortcuts (``body_simple``, ``dof_simplenum``) that a move would invalidate;
where the compiled model has them anyway, the template compiles per configuration instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from .derivatives import Tree
from .mjcf import compile_mjcf, subtree
from .scene import CHAIN_AXES, analysis_model, object_body
from .spec import GraspSpec

__all__ = ["SceneTemplate"]

#: a rotation with no axis of the object's frame along a world axis (nothing axis-aligned)
_GENERIC = np.array([0.8, 0.36, 0.3, 0.38]) / np.linalg.norm([0.8, 0.36, 0.3, 0.38])


@dataclass
class SceneTemplate:
    """The source model and the analysis model of one spec, compiled once for many scenes."""

    spec: GraspSpec
    source_model: mujoco.MjModel
    model: mujoco.MjModel
    data: mujoco.MjData = field(repr=False)
    object_body: int
    chain: list[int]
    in_place: bool  # False: the compiled model has shortcuts a move would break; compile per scene
    compiles: int = 1
    work: mujoco.MjData = field(default=None, repr=False)  # the extraction's MjData of ``model``
    _tree: Tree | None = field(default=None, repr=False)
    #: the source model's MjData, reset for each scene
    source_data: mujoco.MjData = field(default=None, repr=False)
    #: what load_scene derives once from the models' structure, by name (the checked object and
    #: joints of the source model, the bodies the hand moves in the analysis model)
    derived: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if self.work is None:
            self.work = mujoco.MjData(self.model)
        if self.source_data is None:
            self.source_data = mujoco.MjData(self.source_model)

    @property
    def tree(self) -> Tree:
        """The analysis model's dof structure (moving the object in place keeps it)."""
        if self._tree is None:
            self._tree = Tree(self.model)
        return self._tree

    @classmethod
    def build(cls, spec: GraspSpec, model: mujoco.MjModel | None = None) -> SceneTemplate:
        m = model if model is not None else compile_mjcf(spec.mjcf)
        obj = object_body(spec, m)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, _GENERIC)
        axes = [R.reshape(3, 3).T @ np.eye(3)[axis] for _, _, axis in CHAIN_AXES[spec.planar]]
        am, chain, _ = analysis_model(spec, spec.object, (np.zeros(3), _GENERIC, axes))
        tree = sorted(subtree(am, obj))
        dofs = am.jnt_dofadr[chain]
        in_place = not (np.any(am.body_simple[tree]) or np.any(am.dof_simplenum[dofs]))
        return cls(spec, m, am, mujoco.MjData(am), obj, chain, in_place)

    def place(self, place) -> tuple[mujoco.MjModel, mujoco.MjData, list[int], None]:
        """The analysis model with the object at ``place`` (:func:`graspkit.scene.scene.placement`):
        (model, data, chain joints, no MjSpec). The model and data are the template's own, unless
        it cannot move in place."""
        if not self.in_place:
            am, chain, _ = analysis_model(self.spec, self.spec.object, place)
            self.compiles += 1
            return am, mujoco.MjData(am), chain, None
        pos, quat, axes = place
        am = self.model
        am.body_pos[self.object_body] = pos
        am.body_quat[self.object_body] = quat
        for j, axis in zip(self.chain, axes):
            am.jnt_axis[j] = axis
        mujoco.mj_setConst(am, self.data)
        return am, self.data, self.chain, None
