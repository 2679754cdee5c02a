"""Random spatial serial hands with derivative terms by complex step, independent of graspkit.

A finger is a chain of revolute joints from a fixed base; each joint has an offset (in its
parent link frame) and a unit axis (in its own frame). The object sits on the 6-DoF virtual
chain of MODEL_CONVENTIONS.md: slides along world x, y, z, then hinges about x, y, z in series,
so R(u) = Rx(u3) Ry(u4) Rz(u5) and the hinge axes are e_x, Rx e_y, Rx Ry e_z. Contact frames
(columns n, t1, t2) are attached to the object. Every function is complex-analytic, so
d f/dx = Im f(x + i h) / h (h = 1e-30) gives Q_j, U_j and U_g to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

H = 1e-30


def rotation(axis, angle):
    a = np.asarray(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]], dtype=complex)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


@dataclass
class Contact:
    finger: int
    link: int
    local: np.ndarray  # material point in the link frame
    frame: np.ndarray  # 3x3 columns (n, t1, t2), world at the reference
    size: int  # 3 hard finger, 4 soft finger, 6 complete
    preload: np.ndarray


@dataclass
class SpatialHand:
    bases: list  # (R, p) per finger
    offsets: list  # per finger: list of offsets
    axes: list  # per finger: list of unit axes (local)
    contacts: list
    origin: np.ndarray

    @property
    def nq(self):
        return sum(len(a) for a in self.axes)

    def _links(self, q):
        """Per finger: list of (R, p, world axis, world joint position) of each link."""
        out, k = [], 0
        for (R0, p0), offs, axes in zip(self.bases, self.offsets, self.axes):
            R, p, links = R0.astype(complex), p0.astype(complex), []
            for off, ax in zip(offs, axes):
                p = p + R @ off
                a_world = R @ ax
                R = R @ rotation(ax, q[k])
                links.append((R, p, a_world, p))
                k += 1
            out.append(links)
        return out

    def _object(self, u):
        Rx, Ry, Rz = rotation([1, 0, 0], u[3]), rotation([0, 1, 0], u[4]), rotation([0, 0, 1], u[5])
        axes = [np.array([1.0, 0, 0]), Rx @ np.array([0, 1.0, 0]), Rx @ Ry @ np.array([0, 0, 1.0])]
        return self.origin + u[:3], Rx @ Ry @ Rz, axes

    def _rows(self, Rc, size, dp, dw):
        """Contact-frame rows: force components along n, t1, t2, then moments."""
        rows = [Rc.T @ dp]
        if size == 4:
            rows.append(Rc[:, :1].T @ dw)
        elif size == 6:
            rows.append(Rc.T @ dw)
        return np.vstack(rows)

    def J(self, q, u, point="material"):
        """Hand Jacobian at the hand's material point, or (``"coincident"``) at the hand point
        that coincides with the object's material point."""
        links = self._links(q)
        o, R, _ = self._object(u)
        offsets = np.cumsum([0] + [len(a) for a in self.axes])
        blocks = []
        for c in self.contacts:
            Rl, pl, _, _ = links[c.finger][c.link]
            p = pl + Rl @ c.local if point == "material" else o + R @ (self._reference_point(c) - self.origin)
            dp = np.zeros((3, self.nq), dtype=complex)
            dw = np.zeros((3, self.nq), dtype=complex)
            for j in range(c.link + 1):
                _, _, a, x = links[c.finger][j]
                col = offsets[c.finger] + j
                dp[:, col] = np.cross(a, p - x)
                dw[:, col] = a
            blocks.append(self._rows(R @ c.frame, c.size, dp, dw))
        return np.vstack(blocks)

    def G(self, u):
        o, R, axes = self._object(u)
        cols = []
        for c in self.contacts:
            p = o + R @ (self._reference_point(c) - self.origin)
            dp = np.hstack([np.eye(3), np.column_stack([np.cross(a, p - o) for a in axes])])
            dw = np.hstack([np.zeros((3, 3)), np.column_stack(axes)])
            cols.append(self._rows(R @ c.frame, c.size, dp, dw).T)
        return np.hstack(cols)

    def _reference_point(self, c):
        Rl, pl, _, _ = self._links(np.zeros(self.nq))[c.finger][c.link]
        return np.real(pl + Rl @ c.local)

    def terms(self, point="material"):
        nq, f = self.nq, np.concatenate([c.preload for c in self.contacts])
        q0, u0 = np.zeros(nq), np.zeros(6)
        J, G = np.real(self.J(q0, u0, point)), np.real(self.G(u0))
        Qj = np.column_stack([np.imag(self.J(q0 + 1j * H * e, u0, point).T @ f) / H for e in np.eye(nq)])
        Uj = np.column_stack([np.imag(self.J(q0, u0 + 1j * H * e, point).T @ f) / H for e in np.eye(6)])
        Ug = np.column_stack([np.imag(self.G(u0 + 1j * H * e) @ f) / H for e in np.eye(6)])
        return {"G": G, "J": J, "Qj": Qj, "Uj": Uj, "Ug": Ug, "contact_sizes": [c.size for c in self.contacts]}


def random_rotation(rng):
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def random_spatial_hand(rng, *, fingers=3, joints=3, sizes=(3, 4, 6)):
    bases, offsets, axes, contacts = [], [], [], []
    for f in range(fingers):
        angle = 2 * np.pi * f / fingers
        bases.append((random_rotation(rng), np.array([np.cos(angle), np.sin(angle), -1.0]) * 0.1))
        offsets.append([rng.normal(scale=0.04, size=3) for _ in range(joints)])
        axes.append([v / np.linalg.norm(v) for v in rng.normal(size=(joints, 3))])
        for link in sorted({joints - 1, int(rng.integers(0, joints))}):
            size = int(rng.choice(sizes))
            contacts.append(Contact(f, link, rng.normal(scale=0.02, size=3), random_rotation(rng), size,
                                    rng.normal(scale=1.0, size=size)))
    return SpatialHand(bases, offsets, axes, contacts, rng.normal(scale=0.02, size=3))


def _v(x):
    return " ".join(f"{float(v):.17g}" for v in np.real(x))


def _quat(R):
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(np.real(R)).ravel())
    return q


def hand_mjcf(hand: SpatialHand) -> str:
    """The hand as MJCF: same kinematics, small spheres for mass, the object on its literal
    6-DoF chain (slides x, y, z, hinges x, y, z at its origin)."""
    parts = ['<mujoco model="random_hand"><option gravity="0 0 0"/><worldbody>']
    parts.append(f'<body name="object" pos="{_v(hand.origin)}">')
    for name, kind, axis in (("ux", "slide", "1 0 0"), ("uy", "slide", "0 1 0"), ("uz", "slide", "0 0 1"),
                             ("urx", "hinge", "1 0 0"), ("ury", "hinge", "0 1 0"), ("urz", "hinge", "0 0 1")):
        parts.append(f'<joint name="{name}" type="{kind}" axis="{axis}"/>')
    parts.append('<geom type="sphere" size="0.01" mass="1" contype="0" conaffinity="0"/></body>')
    for f, ((R0, p0), offs, axes) in enumerate(zip(hand.bases, hand.offsets, hand.axes)):
        for j, (off, ax) in enumerate(zip(offs, axes)):
            pos = p0 + R0 @ off if j == 0 else off
            quat = f' quat="{_v(_quat(R0))}"' if j == 0 else ""
            parts.append(f'<body name="f{f}l{j}" pos="{_v(pos)}"{quat}><joint name="f{f}j{j}" axis="{_v(ax)}"/>')
            parts.append('<geom type="sphere" size="0.005" mass="0.01" contype="0" conaffinity="0"/>')
        parts.append("</body>" * len(offs))
    parts.append("</worldbody></mujoco>")
    return "".join(parts)
