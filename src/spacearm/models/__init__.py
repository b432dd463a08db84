"""Plants: every plant is a :class:`Robot`, a rigid-body tree on a base joint.

* ``Robot.from_urdf(path, base=...)``, ``Robot.packaged(name, ...)``: any tree
  from URDF on a fixed, planar or free-flying base (:mod:`spacearm.models.bases`);
* ``FixedBaseArm(ArmParams(...))``, ``FreeFloatingArm(ArmParams(...),
  BaseParams(...))``: the paper's two-link arm, as such a Robot.

How a Robot's dynamics run in the compiled loop is its backend
(:mod:`spacearm.models.backends`), chosen by the robot itself: the two-link
closed form (sympy), the planar or the spatial tree algorithms, or the tree
with coupled mimic joints.
"""

from spacearm.models import backends
from spacearm.models.arms import FixedBaseArm, FreeFloatingArm
from spacearm.models.backends import closed_form, coupled, tree
from spacearm.models.params import ArmParams, BaseParams, Payload
from spacearm.models.robot import Robot, check_plant, packaged_robots

# the backends, most specialised first (a Robot takes the first that accepts it);
# coupled mimic joints run on the coupled tree only (the others refuse them); the
# fixed-base closed form on glibc's sin and cos is reached by Robot.using only
backends.register(closed_form.FIXED)
backends.register(closed_form.FIXED_GLIBC)   # only by Robot.using: FIXED accepts first
backends.register(closed_form.FREE)
backends.register(tree.PLANAR)
backends.register(coupled.COUPLED)
backends.register(tree.SPATIAL)

__all__ = ["ArmParams", "BaseParams", "FixedBaseArm", "FreeFloatingArm", "Payload", "Robot",
           "check_plant", "packaged_robots"]
