"""The task types of the solution space's decomposition (Sec. 4.1): which variables vanish and
which do not, and Sec. 6's external structural force for each actuation chain."""

from __future__ import annotations

from dataclasses import dataclass

from ..model.actuation import Actuation

__all__ = ["Task", "TASKS", "tasks_for"]


@dataclass(frozen=True)
class Task:
    """A (non-)nullity pattern of Sec. 4.1: ``zero`` variables vanish, ``nonzero`` ones do not."""

    zero: tuple[str, ...]
    nonzero: tuple[str, ...]
    description: str = ""


#: the task types of Sec. 4.1 and the redundant motions
TASKS: dict[str, Task] = {
    "internal": Task(("w",), (), "Sec. 4.1.1: dw = 0"),
    "pure_squeeze": Task(("w", "u"), ("fc",), "Sec. 4.1.2: dw = 0, dfc != 0, du = 0"),
    "spurious_squeeze": Task(("w",), ("fc", "u"), "Sec. 4.1.3: dw = 0, dfc != 0, du != 0"),
    "kinematic_grasp": Task(("w", "fc"), ("u",), "Sec. 4.1.4: dw = 0, dfc = 0, du != 0"),
    "external_structural": Task(
        ("eta", "sigma_r"), ("w", "fc"), "Sec. 4.1.5: dw != 0, dfc != 0, deta = 0, dsigma_r = 0"
    ),
    "redundant_motions": Task(("w", "fc", "u"), ("q",), "dw = 0, dfc = 0, du = 0, dq != 0"),
}


def tasks_for(act: Actuation) -> dict[str, Task]:
    """The task types for an actuation chain, with Sec. 6's external structural force:
    dw != 0, dfc != 0 and, at the underactuation level, dtau* = 0 and dq* = 0 (``act.level``:
    the level's force, its displacement and the reference input; for the soft synergy deta,
    dsigma, dsigma_r, which eq. 13 makes the same subspace as Sec. 4.1.5's deta = dsigma_r = 0).
    The other task types involve only w, fc, u and q and are the same for every chain."""
    tasks = dict(TASKS)
    level = ", ".join(f"d{v}" for v in act.level)
    tasks["external_structural"] = Task(
        act.level, ("w", "fc"), f"Sec. 6: dw != 0, dfc != 0, {level} = 0 (the underactuation level)"
    )
    return tasks
