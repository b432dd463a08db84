"""Write the packaged URDFs of ``src/spacearm/models/robots/``.

Run ``python scripts/make_robots.py`` after changing a parameter here; each
parameter's source is written beside it, in this file and in the URDF.
A test checks that the committed files are what this script writes.
"""

from __future__ import annotations

import math
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "src" / "spacearm" / "models" / "robots"


def _f(*v: float) -> str:
    return " ".join(f"{x:.12g}" for x in v)


def link(name: str, mass: float, com=(0.0, 0.0, 0.0), inertia=(0.0, 0.0, 0.0),
         note: str = "") -> str:
    ixx, iyy, izz = inertia
    comment = f"    <!-- {note} -->\n" if note else ""
    return (f'  <link name="{name}">\n{comment}    <inertial>\n'
            f'      <origin xyz="{_f(*com)}" rpy="0 0 0"/>\n      <mass value="{mass:.12g}"/>\n'
            f'      <inertia ixx="{ixx:.12g}" ixy="0" ixz="0" iyy="{iyy:.12g}" iyz="0" '
            f'izz="{izz:.12g}"/>\n    </inertial>\n  </link>\n')


def joint(name: str, parent: str, child: str, kind: str = "revolute", xyz=(0.0, 0.0, 0.0),
          rpy=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), limit: tuple | None = None,
          note: str = "") -> str:
    comment = f"    <!-- {note} -->\n" if note else ""
    lim = ""
    if limit is not None:
        lo, hi, effort, velocity = limit
        lim = (f'    <limit lower="{lo:.12g}" upper="{hi:.12g}" effort="{effort:.12g}" '
               f'velocity="{velocity:.12g}"/>\n')
    ax = f'    <axis xyz="{_f(*axis)}"/>\n' if kind != "fixed" else ""
    return (f'  <joint name="{name}" type="{kind}">\n{comment}'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{_f(*xyz)}" rpy="{_f(*rpy)}"/>\n{ax}{lim}  </joint>\n')


def robot(name: str, header: str, body: str) -> str:
    return (f'<?xml version="1.0"?>\n<!-- {header}\n     Written by scripts/make_robots.py; '
            f'do not edit by hand. -->\n<robot name="{name}">\n{body}</robot>\n')


def rod(m: float, length: float, radius: float = 0.0) -> tuple[float, float, float]:
    """Uniform cylinder along x: (Ixx, Iyy, Izz) about its centre."""
    axial = 0.5 * m * radius ** 2
    trans = m * (3.0 * radius ** 2 + length ** 2) / 12.0
    return axial, trans, trans


def box(m: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    """Uniform box of edges a, b, c: inertia about its centre."""
    return m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0


def paper_2link() -> str:
    src = ("Lewis, Abdallah and Dawson, Control of Robot Manipulators (the two-link "
           "arm the paper cites for CTC): point masses m1 = m2 = 1 kg at the link ends, "
           "a1 = a2 = 1 m")
    body = link("base", 100.0, inertia=(20.0, 20.0, 20.0),
                note="spacecraft base for base=planar|free: spacearm's BaseParams default "
                     "(m0 = 100 kg, I0 = 20 kg m^2 about z; the same about x and y so "
                     "that the inertia is physical); the link frame is its centre of mass")
    body += link("link1", 1.0, com=(1.0, 0.0, 0.0), note=f"{src}; I = 0 (point mass)")
    body += link("link2", 1.0, com=(1.0, 0.0, 0.0), note=f"{src}; I = 0 (point mass)")
    body += '  <link name="end_effector"/>\n'
    body += joint("joint1", "base", "link1", kind="continuous", xyz=(0.5, 0.0, 0.0),
                  note="mount at (0.5, 0) m from the base centre of mass (BaseParams); "
                       "continuous: the paper gives no limit")
    body += joint("joint2", "link1", "link2", kind="continuous", xyz=(1.0, 0.0, 0.0),
                  note="a1 = 1 m")
    body += joint("ee", "link2", "end_effector", kind="fixed", xyz=(1.0, 0.0, 0.0),
                  note="a2 = 1 m")
    return robot("paper_2link", "The paper's two-link planar arm (z axes, x-y plane). "
                 "With base=fixed and gravity=(0, -9.8, 0) it is spacearm's FixedBaseArm; "
                 "with base=planar it is FreeFloatingArm.", body)


def planar_3link() -> str:
    base_m, base_a = 50.0, 0.5
    body = link("base", base_m, inertia=box(base_m, base_a, base_a, base_a),
                note=f"base: {base_m} kg, a {base_a} m cube (uniform box); a representative "
                     "air-bearing test-bed platform, chosen for spacearm")
    lengths = (1.0, 0.8, 0.6)
    masses = (2.0, 1.5, 1.0)
    parent = "base"
    for i, (length, m) in enumerate(zip(lengths, masses), start=1):
        body += link(f"link{i}", m, com=(length / 2, 0.0, 0.0),
                     inertia=rod(m, length, 0.03),
                     note=f"uniform tube of {m} kg, {length} m, radius 0.03 m, "
                          "centre of mass at mid-length (chosen for spacearm)")
        xyz = (base_a / 2, 0.0, 0.0) if i == 1 else (lengths[i - 2], 0.0, 0.0)
        body += joint(f"joint{i}", parent, f"link{i}", xyz=xyz,
                      limit=(-math.radians(170), math.radians(170), 20.0, 2.0),
                      note="+-170 deg, 20 N m, 2 rad/s: typical of small planar test-bed "
                           "actuators (chosen for spacearm)")
        parent = f"link{i}"
    body += '  <link name="end_effector"/>\n'
    body += joint("ee", parent, "end_effector", kind="fixed", xyz=(lengths[-1], 0.0, 0.0))
    return robot("planar_3link", "A three-link planar arm on a free-floating base (load "
                 "with base='planar').", body)


# a 7-DOF spatial arm: shoulder yaw-pitch-roll, elbow pitch, forearm roll, wrist
# pitch-roll (an SRS arm, the layout of ERA and of most 7-DOF servicing arms).  A
# joint is named by its axis at q = 0 in its link's frame (x along the link: roll,
# y: pitch, z: yaw); the last two joints were "wrist_roll" and "wrist_yaw" before
# 2026-12-24, although both roll about x (the axes, hence every result, are as before)
ARM7 = (
    # (name, axis, offset from the previous joint, mass, length along x for inertia)
    ("shoulder_yaw", (0, 0, 1), (0.0, 0.0, 0.0), 3.0, 0.2),
    ("shoulder_pitch", (0, 1, 0), (0.0, 0.0, 0.2), 3.0, 0.2),
    ("shoulder_roll", (1, 0, 0), (0.0, 0.0, 0.0), 5.0, 1.0),
    ("elbow", (0, 1, 0), (1.0, 0.0, 0.0), 4.0, 1.0),
    ("forearm_roll", (1, 0, 0), (0.0, 0.0, 0.0), 2.0, 0.2),
    ("wrist_pitch", (0, 1, 0), (1.0, 0.0, 0.0), 2.0, 0.2),
    ("wrist_roll", (1, 0, 0), (0.0, 0.0, 0.0), 1.0, 0.2),
)
ARM7_NOTE = ("link masses of a few kg and 1 m booms: the order of magnitude of "
             "lightweight servicing arms (chosen for spacearm); uniform cylinders of "
             "radius 0.05 m, centre of mass at mid-length")


def arm7(prefix: str, parent: str, mount_xyz, mount_rpy) -> str:
    body = ""
    prev = parent
    for k, (name, axis, offset, m, length) in enumerate(ARM7):
        lname = f"{prefix}{name}_link"
        body += link(lname, m, com=(length / 2, 0.0, 0.0), inertia=rod(m, length, 0.05),
                     note=ARM7_NOTE if k == 0 else "")
        xyz, rpy = (mount_xyz, mount_rpy) if k == 0 else (offset, (0.0, 0.0, 0.0))
        body += joint(f"{prefix}{name}", prev, lname, xyz=xyz, rpy=rpy, axis=axis,
                      limit=(-math.radians(270), math.radians(270), 100.0, 0.5),
                      note="+-270 deg, 100 N m, 0.5 rad/s (orders of magnitude of "
                           "space-arm joints, chosen for spacearm)" if k == 0 else "")
        prev = lname
    body += f'  <link name="{prefix}end_effector"/>\n'
    body += joint(f"{prefix}tool", prev, f"{prefix}end_effector", kind="fixed",
                  xyz=(0.2, 0.0, 0.0))
    return body


def servicer_base(a: float = 1.5, m: float = 500.0) -> str:
    return link("base", m, inertia=box(m, a, a, a),
                note=f"servicer bus: {m:.0f} kg, a {a} m cube (uniform box); the class of "
                     "ESA's e.Deorbit and ClearSpace-1 servicers (about 500 kg)")


def servicer_7dof() -> str:
    body = servicer_base() + arm7("", "base", (0.75, 0.0, 0.0), (0.0, 0.0, 0.0))
    return robot("servicer_7dof", "A 7-DOF spatial arm on a free-flying servicer (load "
                 "with base='free').", body)


def dual_arm_servicer() -> str:
    body = servicer_base()
    body += arm7("left_", "base", (0.75, 0.4, 0.0), (0.0, 0.0, 0.0))
    body += arm7("right_", "base", (0.75, -0.4, 0.0), (0.0, 0.0, 0.0))
    return robot("dual_arm_servicer", "Two 7-DOF arms on one servicer: a kinematic tree "
                 "(load with base='free').", body)


ROBOTS = {"paper_2link": paper_2link, "planar_3link": planar_3link,
          "servicer_7dof": servicer_7dof, "dual_arm_servicer": dual_arm_servicer}


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for name, make in ROBOTS.items():
        (OUT / f"{name}.urdf").write_text(make())
        print(f"wrote {OUT / name}.urdf")


if __name__ == "__main__":
    main()
