"""Random kinematic trees for the accuracy tests, written as URDF and as MJCF.

Serial or branched, revolute, continuous and prismatic joints with random
axes and origins, fixed joints, and random physical inertias with
centre-of-mass offsets.  The MJCF is written from the same numbers with
numpy alone (independently of spacearm's URDF reader): the link inertia is
rotated into the link frame here, and URDF's roll-pitch-yaw is MuJoCo's
extrinsic "XYZ" Euler sequence.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _f(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _rpy(r, p, y) -> np.ndarray:
    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    return rz(y) @ ry(p) @ rx(r)


@dataclass
class Link:
    name: str
    mass: float
    com: np.ndarray
    rpy: np.ndarray
    inertia: np.ndarray            # in the inertial frame (rotated by rpy)
    children: list = field(default_factory=list)


@dataclass
class Joint:
    name: str
    kind: str
    child: Link
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray


def _link(rng, name, mass) -> Link:
    a, b, c = rng.uniform(0.05, 1.0, 3)   # half-extents of a box [m]
    d = mass / 3.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Link(name, mass, rng.uniform(-0.3, 0.3, 3), rng.uniform(-3, 3, 3),
                Q @ np.diag(d) @ Q.T)


def random_tree(rng, n: int, *, branched: bool = False, prismatic: bool = True,
                fixed: bool = True, continuous: bool = False, planar: bool = False) -> Link:
    """A random tree of ``n`` movable joints; returns its root link.

    ``planar``: every body moves in the x-y plane (joint origins turned
    about z only, revolute axes along +z or -z, prismatic axes in the
    plane); the links keep full inertias (products of inertia included)
    and out-of-plane offsets."""
    root = _link(rng, "base", 5.0)
    links = [root]
    count = k = 0
    while count < n:
        parent = links[rng.integers(len(links))] if branched else links[-1]
        r = rng.uniform()
        kind = "revolute"
        if fixed and r < 0.12:
            kind = "fixed"
        elif prismatic and r < 0.35:
            kind = "prismatic"
        elif continuous and r < 0.5:
            kind = "continuous"
        k += 1
        child = _link(rng, f"l{k}", float(rng.uniform(0.3, 3.0)))
        axis = rng.normal(size=3)
        xyz = rng.uniform(-0.8, 0.8, 3)
        rpy = rng.uniform(-3, 3, 3)
        if planar:
            rpy[:2] = 0.0
            axis = (np.array([0.0, 0.0, rng.choice([-1.0, 1.0])]) if kind != "prismatic"
                    else np.array([axis[0], axis[1], 0.0]))
        parent.children.append(Joint(f"j{k}", kind, child, xyz, rpy, axis / np.linalg.norm(axis)))
        links.append(child)
        if kind != "fixed":
            count += 1
    return root


def _walk(link):
    yield link
    for j in link.children:
        yield from _walk(j.child)


def to_urdf(root: Link) -> str:
    parts = []
    for link in _walk(root):
        I = link.inertia
        parts.append(
            f'<link name="{link.name}"><inertial><origin xyz="{_f(link.com)}" '
            f'rpy="{_f(link.rpy)}"/><mass value="{link.mass!r}"/><inertia '
            f'ixx="{float(I[0, 0])!r}" ixy="{float(I[0, 1])!r}" ixz="{float(I[0, 2])!r}" '
            f'iyy="{float(I[1, 1])!r}" iyz="{float(I[1, 2])!r}" izz="{float(I[2, 2])!r}"/>'
            "</inertial></link>")
    for link in _walk(root):
        for j in link.children:
            limit = ('<limit lower="-3" upper="3" effort="50" velocity="5"/>'
                     if j.kind in ("revolute", "prismatic") else "")
            parts.append(
                f'<joint name="{j.name}" type="{j.kind}"><parent link="{link.name}"/>'
                f'<child link="{j.child.name}"/><origin xyz="{_f(j.xyz)}" rpy="{_f(j.rpy)}"/>'
                f'<axis xyz="{_f(j.axis)}"/>{limit}</joint>')
    return f'<robot name="random">{"".join(parts)}</robot>'


def random_urdf(rng, n: int, **kw) -> str:
    return to_urdf(random_tree(rng, n, **kw))


def _mj_inertial(link: Link) -> str:
    R = _rpy(*link.rpy)
    I = R @ link.inertia @ R.T   # in the link frame
    return (f'<inertial pos="{_f(link.com)}" mass="{link.mass!r}" fullinertia="'
            f'{_f([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>')


def _mj_body(link: Link) -> str:
    out = _mj_inertial(link)
    for j in link.children:
        joint = ""
        if j.kind != "fixed":
            kind = "slide" if j.kind == "prismatic" else "hinge"
            joint = f'<joint name="{j.name}" type="{kind}" axis="{_f(j.axis)}"/>'
        out += (f'<body name="{j.child.name}" pos="{_f(j.xyz)}" euler="{_f(j.rpy)}">'
                f"{joint}{_mj_body(j.child)}</body>")
    return out


def to_mjcf(root: Link, base: str = "planar", gravity=(0.0, 0.0, 0.0)) -> str:
    """MJCF of the tree; ``base`` "planar" (slide x, slide y, hinge z) or "fixed"."""
    base_joints = ('<joint name="bx" type="slide" axis="1 0 0"/>'
                   '<joint name="by" type="slide" axis="0 1 0"/>'
                   '<joint name="bth" type="hinge" axis="0 0 1"/>') if base == "planar" else ""
    return (f'<mujoco><compiler angle="radian" eulerseq="XYZ"/>'
            f'<option gravity="{_f(gravity)}"/><worldbody>'
            f'<body name="{root.name}">{base_joints}{_mj_body(root)}</body>'
            "</worldbody></mujoco>")
