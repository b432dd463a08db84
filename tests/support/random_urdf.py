"""Random URDF trees for the accuracy tests: serial or branched, revolute,
continuous and prismatic joints with random axes and origins, fixed joints,
and random physical inertias with centre-of-mass offsets."""

from __future__ import annotations

import numpy as np


def _inertia(rng) -> np.ndarray:
    """A random physical inertia: principal moments obeying the triangle
    inequality, in a random orientation."""
    a, b, c = rng.uniform(0.05, 1.0, 3)          # half-extents of a box [m]
    m = 1.0
    d = m / 3.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q @ np.diag(d) @ Q.T


def random_urdf(rng, n: int, *, branched: bool = False, prismatic: bool = True,
                fixed: bool = True, continuous: bool = False, planar: bool = False) -> str:
    """A URDF of ``n`` movable joints.  ``planar``: z axes and origins in the
    x-y plane (for a planar base)."""
    links = ['<link name="base">' + _inertial(rng, 5.0, planar) + "</link>"]
    joints = []
    names = ["base"]
    count = 0
    k = 0
    while count < n:
        parent = names[rng.integers(len(names))] if branched else names[-1]
        kind = "revolute"
        r = rng.uniform()
        if fixed and r < 0.12:
            kind = "fixed"
        elif prismatic and r < 0.35:
            kind = "prismatic"
        elif continuous and r < 0.5:
            kind = "continuous"
        name = f"l{k}"
        k += 1
        links.append(f'<link name="{name}">' + _inertial(rng, rng.uniform(0.3, 3.0), planar)
                     + "</link>")
        if planar:
            xyz = (*rng.uniform(-0.8, 0.8, 2), 0.0)
            rpy = (0.0, 0.0, rng.uniform(-3, 3))
            axis = np.array([0.0, 0.0, 1.0]) if kind != "prismatic" else np.array(
                [*rng.normal(size=2), 0.0])
        else:
            xyz = rng.uniform(-0.8, 0.8, 3)
            rpy = rng.uniform(-3, 3, 3)
            axis = rng.normal(size=3)
        axis = axis / np.linalg.norm(axis)
        limit = '<limit lower="-3" upper="3" effort="50" velocity="5"/>'
        joints.append(
            f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="{name}"/>'
            f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/><axis xyz="{_f(axis)}"/>'
            + (limit if kind in ("revolute", "prismatic") else "") + "</joint>")
        names.append(name)
        if kind != "fixed":
            count += 1
    return f'<robot name="random">{"".join(links)}{"".join(joints)}</robot>'


def _f(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _inertial(rng, mass: float, planar: bool) -> str:
    I = _inertia(rng) * mass
    if planar:
        com = (*rng.uniform(-0.3, 0.3, 2), 0.0)
        rpy = (0.0, 0.0, rng.uniform(-3, 3))
    else:
        com = rng.uniform(-0.3, 0.3, 3)
        rpy = rng.uniform(-3, 3, 3)
    return (f'<inertial><origin xyz="{_f(com)}" rpy="{_f(rpy)}"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{float(I[0, 0])!r}" ixy="{float(I[0, 1])!r}" ixz="{float(I[0, 2])!r}" '
            f'iyy="{float(I[1, 1])!r}" iyz="{float(I[1, 2])!r}" izz="{float(I[2, 2])!r}"/></inertial>')
