"""The MJCF's ranges over a grasp's hand: its joints' ranges and, where the chain's inputs are
MuJoCo actuators, their ctrlranges (steering stops at them, optimization keeps within them)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .chain import input_gears, mujoco_inputs

__all__ = ["Ranges", "joint_ranges", "input_ranges", "range_rows"]


@dataclass(frozen=True)
class Ranges:
    """``index`` into q (joints) or into the chain's input (actuators), ``lo`` and ``hi`` the
    range of ``value0 + gain * d`` with d the deviation, ``names`` what it is ("joint NAME",
    "actuator NAME's ctrl")."""

    index: np.ndarray
    value0: np.ndarray
    gain: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    names: tuple[str, ...]

    def margins(self, d: np.ndarray) -> np.ndarray:
        v = self.value0 + self.gain * np.asarray(d)[self.index]
        return np.minimum(v - self.lo, self.hi - v)

    def describe(self, i: int, d: np.ndarray, what: str = "range") -> str:
        v = self.value0[i] + self.gain[i] * np.asarray(d)[self.index[i]]
        end = "lower" if v - self.lo[i] < self.hi[i] - v else "upper"
        return f"{self.names[i]} reaches the {end} end of its {what} [{self.lo[i]:g}, {self.hi[i]:g}]"


def _kept(index, value0, gain, lo, hi, names, notes, what) -> Ranges | None:
    index, value0, gain, lo, hi = (np.asarray(a) for a in (index, value0, gain, lo, hi))
    slack = 1e-9 * np.maximum(1.0, hi - lo)  # a joint on its limit, to rounding, is inside
    inside = (value0 >= lo - slack) & (value0 <= hi + slack)
    for i in np.flatnonzero(~inside):
        notes.append(f"{names[i]} is outside its {what} [{lo[i]:g}, {hi[i]:g}] at the reference ({value0[i]:.6g}): "
                     "not checked")
    if not np.any(inside):
        return None
    lo, hi = np.minimum(lo, value0), np.maximum(hi, value0)  # on a limit to rounding: the limit is where it stands
    return Ranges(index[inside].astype(int), value0[inside], gain[inside], lo[inside], hi[inside],
                  tuple(n for n, k in zip(names, inside) if k))


def joint_ranges(grasp, qpos, notes: list) -> Ranges | None:
    """The limited hand joints' ranges, over q (``qpos`` the reference's); joints already outside
    their range at the reference are listed in ``notes`` and left out."""
    scene = grasp.scene
    m = scene.model
    rows = [(k, j) for k, j in enumerate(scene.hand_joints) if m.jnt_limited[j]]
    if not rows:
        return None
    q0 = np.array([float(qpos[m.jnt_qposadr[j]]) for _, j in rows])
    return _kept([k for k, _ in rows], q0, np.ones(len(rows)), [m.jnt_range[j][0] for _, j in rows],
                 [m.jnt_range[j][1] for _, j in rows],
                 tuple(f"joint {m.joint(j).name or f'joint{j}'}" for _, j in rows), notes, "range")


def input_ranges(grasp, notes: list) -> Ranges | None:
    """The ctrlranges of the actuators that are the chain's inputs
    (:func:`graspkit.scene.chain.mujoco_inputs`), over the chain's reference input."""
    actuators = mujoco_inputs(grasp)
    if not actuators:
        return None
    m, src = grasp.scene.source_model, grasp.scene.source_data
    limited = [k for k, a in enumerate(actuators) if m.actuator_ctrllimited[a]]
    if not limited:
        return None
    gears = input_gears(m, actuators, grasp)
    ids = [actuators[k] for k in limited]
    return _kept(limited, [float(src.ctrl[a]) for a in ids], gears[limited], [m.actuator_ctrlrange[a][0] for a in ids],
                 [m.actuator_ctrlrange[a][1] for a in ids],
                 tuple(f"actuator {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f'actuator{a}'}'s ctrl"
                       for a in ids), notes, "ctrlrange")


def range_rows(grasp, cf, dw, notes: list):
    """The joint ranges (q = q0 - W_q dw - R_q y, the canonical form ``cf``'s first order) and
    the input actuators' ctrlranges as rows lo <= A y <= hi on the chain's reference input y:
    (A, lo, hi, names), or None where the hand has none."""
    rows, lo, hi, names = [], [], [], []
    joints = joint_ranges(grasp, grasp.scene.qpos_ref, notes)
    if joints is not None:
        load = cf.W["q"] @ dw
        for i, k in enumerate(joints.index):
            rows.append(-cf.R["q"][k])
            lo.append(joints.lo[i] - joints.value0[i] + load[k])
            hi.append(joints.hi[i] - joints.value0[i] + load[k])
            names.append(joints.names[i])
    inputs = input_ranges(grasp, notes)
    if inputs is not None:
        for i, k in enumerate(inputs.index):
            row = np.zeros(cf.R["fc"].shape[1])
            row[k] = inputs.gain[i]
            rows.append(row)
            lo.append(inputs.lo[i] - inputs.value0[i])
            hi.append(inputs.hi[i] - inputs.value0[i])
            names.append(inputs.names[i])
    return None if not rows else (np.array(rows), np.array(lo), np.array(hi), tuple(names))
