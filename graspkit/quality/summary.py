"""Every quality measure of one grasp at once, as analyze reports them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .classification import Classification, classify
from .ellipsoids import Ellipsoid, compliance_ellipsoid, force_manipulability, kinematic_manipulability
from .indices import QualityIndices, quality_indices
from .wrench_space import WrenchSpace, wrench_space

__all__ = ["GraspQuality", "assess"]


@dataclass(frozen=True)
class GraspQuality:
    """``indices`` on (G, J); ``synergy_space`` on (G, J S) for a chain with a synergy matrix;
    ``ellipsoids`` by name (kinematic, force, compliance); ``gws`` (L1) when friction cones are known;
    ``classification``; ``notes`` on what is not computed and why."""

    indices: QualityIndices | None
    synergy_space: QualityIndices | None
    ellipsoids: dict
    gws: WrenchSpace | None
    classification: Classification
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        doc = dict(self.indices.to_dict()) if self.indices is not None else {}
        doc["synergy_space"] = self.synergy_space.to_dict() if self.synergy_space is not None else None
        doc["ellipsoids"] = {k: e.to_dict() for k, e in self.ellipsoids.items()}
        doc["gws"] = self.gws.to_dict() if self.gws is not None else None
        doc["notes"] = list(self.notes)
        return doc

    def report_lines(self) -> list[str]:
        lines = ["quality (SynGrasp's indices on G, J" + ("; J S in the synergy space" if self.synergy_space else "") + "):"]
        if self.indices is not None:
            for name, value in self.indices.to_dict().items():
                syn = getattr(self.synergy_space, name) if self.synergy_space is not None else None
                lines.append(f"  {name.replace('_', ' '):34s} {value:.4g}" + (f"   (synergies: {syn:.4g})" if syn is not None
                                                                                 and "G" not in name else ""))
        for name, e in self.ellipsoids.items():
            axes = np.array2string(e.semi_axes, precision=4) if e.semi_axes.size else "none"
            extra = f", {e.unbounded.shape[1]} unbounded" if e.unbounded is not None and e.unbounded.size else ""
            lines.append(f"  {name} ellipsoid semi-axes {axes}{extra}")
        if self.gws is not None:
            g = self.gws
            lines.append(f"  grasp wrench space ({g.norm}, {g.edges} edges, torque scale {g.torque_scale:.3g} m): epsilon "
                         f"{g.epsilon:.4g}, volume {g.volume:.4g}, force closure {'yes' if g.force_closure else 'no'}")
        flags = self.classification.flags()
        lines.append("  classification: " + ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in flags.items()))
        lines.extend(f"  note: {n}" for n in self.notes)
        return lines


def assess(model, canonical, decomposition, *, cones=None, length: float | None = None,
           edges: int = 8) -> GraspQuality:
    """The quality of a grasp model from its canonical form and decomposition; the grasp wrench
    space needs the contacts' friction ``cones`` (and a torque scale ``length`` [m], default from G)."""
    notes = []
    G, J = model.G, model.J
    try:
        indices = quality_indices(G, J)
        synergy = quality_indices(G, J @ model.S) if "S" in model.actuation.parameters else None
    except InputError as exc:  # G rank deficient: the indices on G^+ are undefined
        indices, synergy = None, None
        notes.append(str(exc))
    ellipsoids: dict[str, Ellipsoid] = {}
    kin = decomposition.subspaces.get("kinematic_grasp")
    ref = model.actuation.reference
    if kin is not None and ref in canonical.inputs:
        blocks = kin.blocks()
        ellipsoids["kinematic"] = kinematic_manipulability(blocks["u"], blocks[ref])
        held = decomposition.space.subspace("object_held", zero=("u",)).blocks()
        ellipsoids["force"] = force_manipulability(held["w"], held[model.actuation.force])
    if canonical.inputs[0] == "w":
        ellipsoids["compliance"] = compliance_ellipsoid(canonical.grasp_compliance)
    gws = None
    if cones is not None:
        gws = wrench_space(G, cones, length=length, edges=edges)
    else:
        notes.append("the grasp wrench space needs friction coefficients (a spec's contacts.friction or its MJCF)")
    return GraspQuality(indices, synergy, ellipsoids, gws, classify(G, J), tuple(notes))
