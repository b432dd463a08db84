"""The tumbling debris: a rigid disc drifting at constant velocity and spinning.

Nothing acts on the debris before the capture, so its centre of mass moves
in a straight line and it spins at a constant rate.  The object is given at
the capture time ``t_c`` (where the chaser must meet it), which makes the
scenario easy to read and to edit:

* ``centre`` (2,) [m]: its centre of mass at ``t_c``, in the inertial frame
  (the chaser's base centre of mass starts at the origin);
* ``velocity`` (2,) [m/s]: its drift;
* ``spin`` [rad/s]: its rotation rate about z (positive counter-clockwise);
* ``grasp_angle`` [rad]: the direction of the grasp point on the rim, seen
  from the centre, at ``t_c`` (pointing back at the chaser for a grasp from
  the outside).

The grasp point is ``g(t) = c(t) + r (cos phi(t), sin phi(t))`` with
``phi(t) = grasp_angle + spin (t - t_c)``; its velocity is
``v + spin r (-sin phi, cos phi)`` and its acceleration the centripetal
``-spin^2 r (cos phi, sin phi)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from spacearm.validation import SpacearmError, check_pair, check_positive, check_real


@dataclass(frozen=True)
class Debris:
    """A tumbling rigid body with a grasp point on its rim.

    Parameters
    ----------
    mass : float
        [kg] (the true one; the controllers do not know it).
    radius : float
        Rim radius: distance from the centre of mass to the grasp point [m].
    inertia : float
        About the centre of mass, about z [kg m^2].
    spin : float
        Rotation rate [rad/s].
    centre : (float, float)
        Centre of mass at the capture time [m].
    velocity : (float, float)
        Drift velocity of the centre of mass [m/s].
    grasp_angle : float
        Direction of the grasp point from the centre at the capture time [rad].
    t_capture : float
        The capture time t_c [s].
    plane_z : float
        The height of the plane it moves in [m] (a chaser on a free base
        reaches it in 3-D).
    """

    mass: float
    radius: float
    inertia: float
    spin: float
    centre: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    grasp_angle: float = math.pi
    t_capture: float = 0.0
    plane_z: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", check_positive("mass", self.mass))
        object.__setattr__(self, "radius", check_positive("radius", self.radius))
        inertia = check_real("inertia", self.inertia)
        if inertia < 0:
            raise SpacearmError(f"inertia: expected a number >= 0, got {self.inertia!r}")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "spin", check_real("spin", self.spin))
        object.__setattr__(self, "centre", check_pair("centre", self.centre))
        object.__setattr__(self, "velocity", check_pair("velocity", self.velocity))
        object.__setattr__(self, "grasp_angle", check_real("grasp_angle", self.grasp_angle))
        object.__setattr__(self, "t_capture", check_real("t_capture", self.t_capture))
        object.__setattr__(self, "plane_z", check_real("plane_z", self.plane_z))

    @staticmethod
    def disc_inertia(mass: float, radius: float) -> float:
        """Uniform disc about its centre: m r^2 / 2 [kg m^2]."""
        return 0.5 * mass * radius * radius

    def with_mass(self, mass: float) -> Debris:
        """The same object with another mass; the inertia scales with it
        (same shape, same density distribution)."""
        mass = check_positive("mass", mass)
        return replace(self, mass=mass, inertia=self.inertia * mass / self.mass)

    def _t(self, t) -> np.ndarray:
        return np.asarray(t, dtype=float) - self.t_capture

    def centre_at(self, t) -> np.ndarray:
        """Centre of mass (..., 2) at time(s) t [m]."""
        s = self._t(t)[..., None]
        return np.asarray(self.centre) + np.asarray(self.velocity) * s

    def angle_at(self, t) -> np.ndarray:
        """Direction of the grasp point from the centre [rad] (the body's
        attitude, up to a constant)."""
        return self.grasp_angle + self.spin * self._t(t)

    def grasp_point(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration (..., 2) of the grasp point."""
        phi = self.angle_at(t)
        u = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        n = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)
        r, w = self.radius, self.spin
        pos = self.centre_at(t) + r * u
        vel = np.asarray(self.velocity) + w * r * n + 0.0 * u
        acc = -w * w * r * u
        return pos, vel, acc

    def grasp_point_3d(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`grasp_point` in 3-D: at the height ``plane_z``, moving in its plane."""
        pos, vel, acc = self.grasp_point(t)
        z = np.zeros(pos.shape[:-1] + (1,))
        return (np.concatenate([pos, z + self.plane_z], axis=-1),
                np.concatenate([vel, z], axis=-1), np.concatenate([acc, z], axis=-1))

    def centre_3d(self, t) -> np.ndarray:
        """Its centre of mass in 3-D [m]."""
        c = self.centre_at(t)
        return np.concatenate([c, np.zeros(c.shape[:-1] + (1,)) + self.plane_z], axis=-1)

    def inertia_tensor(self) -> np.ndarray:
        """Its inertia about its centre of mass in world axes, a thin disc in
        its plane: ``inertia`` about z, half of it about x and y [kg m^2]."""
        return np.diag([0.5 * self.inertia, 0.5 * self.inertia, self.inertia])

    def momentum(self) -> tuple[np.ndarray, float]:
        """Linear momentum (2,) [kg m/s] and spin angular momentum about its
        own centre of mass [kg m^2/s]."""
        return self.mass * np.asarray(self.velocity), self.inertia * self.spin

    def angular_momentum_about(self, t: float, point=(0.0, 0.0)) -> float:
        """Angular momentum about a fixed point at time t [kg m^2/s]."""
        p, h = self.momentum()
        r = self.centre_at(t) - np.asarray(point, float)
        return float(h + r[0] * p[1] - r[1] * p[0])
