"""The named properties of Sec. 3.2 read off the canonical form (eq. 19) as physical maps, with
their ranks at the analysis' tolerance and one line each of what they tell."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .canonical import CanonicalForm

__all__ = ["Property", "property_table", "MEANINGS"]


#: what each named property maps, as the report says it ({ref}: the second input)
_MAPS = {
    "controllable_internal_forces": "dfc per d{ref} (-R_f)",
    "contact_force_transmission": "dfc per dw (-W_f)",
    "controllable_object_displacements": "du per d{ref} (-R_u)",
    "grasp_compliance": "du per dw (C_g = -W_u)",
    "grasp_stiffness": "dw per du (K_g = -W_w)",
}


#: what each property tells, in one line (the report's table)
MEANINGS = {
    "controllable_internal_forces": "the contact forces the reference input changes with no load change; its rank is "
                                    "how many independent squeezes the hand controls",
    "contact_force_transmission": "how a load on the object spreads over the contacts",
    "controllable_object_displacements": "the object motions the reference input makes with no load change; its rank "
                                         "is how many object directions the hand steers",
    "grasp_compliance": "the object's displacement per load (the table below)",
    "grasp_stiffness": "the load per displacement of the object",
}


@dataclass(frozen=True)
class Property:
    """A property of Sec. 3.2 as a physical map: ``value`` with entries below ``tolerance`` (the
    analysis' rank tolerance on the canonical form's scale) as 0, its ``rank`` at that tolerance."""

    name: str
    maps: str
    value: np.ndarray
    rank: int
    tolerance: float


def property_table(cf: CanonicalForm, dec) -> list[Property]:
    """The canonical form's properties with their ranks: what the text output and the report list."""
    zero = dec.tolerances["rtol"] * max(float(np.max(np.abs(cf.phi_i))), 1.0) if cf.phi_i.size else 0.0
    out = []
    for name, value in _properties(cf).items():
        value = np.where(np.abs(value) <= zero, 0.0, value)
        rank = int(np.linalg.matrix_rank(value, tol=zero)) if value.size else 0
        out.append(Property(name, _MAPS[name].format(ref=cf.inputs[1]), value, rank, zero))
    return out


def _properties(cf: CanonicalForm) -> dict[str, np.ndarray]:
    """The named properties of Sec. 3.2 as physical maps (output per input, eq. 18): the
    spans of R_f and R_u are the paper's subspaces, their signs those of the response."""
    props = {"controllable_internal_forces": -cf.controllable_internal_forces}
    if cf.inputs[0] == "w":
        props["contact_force_transmission"] = cf.contact_force_transmission
        props["controllable_object_displacements"] = -cf.controllable_object_displacements
        props["grasp_compliance"] = cf.grasp_compliance
    else:
        props["grasp_stiffness"] = cf.grasp_stiffness
    return props
