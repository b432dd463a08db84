"""The mass matrix (spatial.crba, in world axes about the composites'
centres of mass) against an independent sum over bodies in long double, and
independent of where the base is (translation invariance): an algorithm
that works about the world origin loses digits as the base moves away."""

import warnings

import numpy as np
import pytest

from spacearm.models import spatial as sp
from spacearm.models.robot import Robot, packaged_robots

warnings.simplefilter("ignore")
L = np.longdouble
PATH = packaged_robots()["servicer_7dof"]


def _rot(axis, th):
    a = axis / np.sqrt((axis * axis).sum())
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]], dtype=L)
    return np.eye(3, dtype=L) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)


def reference_mass_matrix(robot, q) -> np.ndarray:
    """sum_i m_i Jv_i^T Jv_i + Jw_i^T Ic_i Jw_i over the bodies, Jacobians at
    the centres of mass, in long double (revolute joints, fixed base)."""
    T, B = robot.tree.topo, robot.tree.body.astype(L)
    q = np.asarray(q, dtype=L)
    nb, n = T.shape[0], robot.nv
    R, o, a = [None] * nb, [None] * nb, [None] * nb
    for i in range(nb):
        p = T[i, sp.T_PARENT]
        Rp, op = (np.eye(3, dtype=L), np.zeros(3, dtype=L)) if p < 0 else (R[p], o[p])
        axis = B[i, sp.B_AXIS:sp.B_AXIS + 3]
        R[i] = Rp @ B[i, sp.B_ROT:sp.B_ROT + 9].reshape(3, 3) @ _rot(axis, q[T[i, sp.T_QI]])
        o[i] = op + Rp @ B[i, sp.B_POS:sp.B_POS + 3]
        a[i] = R[i] @ axis
    M = np.zeros((n, n), dtype=L)
    for i in range(nb):
        c = o[i] + R[i] @ B[i, sp.B_COM:sp.B_COM + 3]
        Ic = R[i] @ B[i, sp.B_ICOM:sp.B_ICOM + 9].reshape(3, 3) @ R[i].T
        Jv, Jw = np.zeros((3, n), dtype=L), np.zeros((3, n), dtype=L)
        j = i
        while j >= 0:
            v = T[j, sp.T_VI]
            Jv[:, v], Jw[:, v] = np.cross(a[j], c - o[j]), a[j]
            j = T[j, sp.T_PARENT]
        M += B[i, sp.B_MASS] * Jv.T @ Jv + Jw.T @ Ic @ Jw
    return M


def _scaled_error(H, M):
    s = np.sqrt(np.outer(np.diag(M), np.diag(M)))
    return float(np.max(np.abs(np.asarray(H, dtype=L) - M) / s))


def test_mass_matrix_against_a_long_double_sum_over_bodies():
    robot = Robot.from_urdf(PATH, "fixed")
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(16):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        worst = max(worst, _scaled_error(robot.mass_matrix(q), reference_mass_matrix(robot, q)))
    # measured 3.7e-14 (each entry against sqrt(M_ii M_jj); 3.3e-14 before the
    # ancestors' entries by axis lines, 2026-12-24); Pinocchio 7.5e-15
    assert worst < 1e-13


@pytest.mark.parametrize("distance", [10.0, 1e3, 1e5])
def test_mass_matrix_does_not_depend_on_where_the_base_is(distance):
    robot = Robot.from_urdf(PATH, "free")
    rng = np.random.default_rng(4)
    for _ in range(4):
        q = np.concatenate([[0.0, 0.0, 0.0], rng.normal(size=4), rng.uniform(-2, 2, 7)])
        q[3:7] /= np.linalg.norm(q[3:7])
        far = q.copy()
        far[:3] = distance * rng.normal(size=3) / np.sqrt(3)
        H0, H1 = robot.mass_matrix(q), robot.mass_matrix(far)
        scale = np.sqrt(np.outer(np.diag(H0), np.diag(H0)))
        assert np.max(np.abs(H1 - H0) / scale) < 1e-13
