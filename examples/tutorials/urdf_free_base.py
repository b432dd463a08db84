"""Tutorial: your own URDF on a free-floating base.

Loads ``my_arm.urdf`` (beside this file) on a free base, moves the arm to a
set-point with computed torque (CTC) and checks what the physics promises:
with no external force, the system's momentum stays what it was (zero), so
the satellite recoils as the arm moves.

Run: ``python examples/tutorials/urdf_free_base.py``
"""

from pathlib import Path

import numpy as np

import spacearm as sa

URDF = Path(__file__).with_name("my_arm.urdf")

robot = sa.Robot.from_urdf(URDF, base="free")       # the base's 6 DOF join the 3 joints
print(robot)
print(f"{robot.n_joints} joints, nq = {robot.nq}, nv = {robot.nv}, "
      f"total mass {robot.total_mass:.1f} kg")

ctrl = sa.CTC(model=robot, kp=25.0, kd=10.0)         # gains: one number, or one per joint
ref = sa.SetPoint(q=(0.3, 0.4, -0.2))                # [rad], one entry per joint
r = sa.simulate(robot, ctrl, ref, t_final=1.0)       # from rest at q = 0
print(r.message)

q_end = r.q[-1]
print("joints at the end [rad]:", np.round(q_end, 4))

# the base is in r.x: the full position (base pose, then joints), then the velocity
q_full, v = r.x[-1, :robot.nq], r.x[-1, robot.nq:]
linear, angular = robot.momentum(q_full, v)
print(f"base moved {np.linalg.norm(q_full[:3]) * 1000:.2f} mm; "
      f"|momentum| at the end: {np.linalg.norm(linear):.1e} kg m/s, "
      f"{np.linalg.norm(angular):.1e} kg m^2/s")
assert r.success
assert np.linalg.norm(linear) < 1e-9 and np.linalg.norm(angular) < 1e-9
