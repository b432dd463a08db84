"""The corpus of real robot descriptions, and their comparison with Pinocchio.

The URDFs are those of ``example-robot-data`` (a test dependency; BSD-3-Clause,
each robot under its own licence in its folder), the robots Pinocchio's own
tests and benchmarks use: arms of 6 and 7 DOF (UR, Panda, Kinova, xArm, Z1),
hands and grippers with mimic joints (Talos, PR2, Baxter, Romeo, Tiago Pro),
quadrupeds and humanoids of 12 to 50 joints, CAD-exported inertias.

:func:`compare` loads one file with spacearm and with Pinocchio on a base and
returns the largest relative differences of M, C v + g, forward dynamics,
the centre of mass and the kinetic energy at random states, joints matched by
name (Pinocchio's continuous joints read as (cos, sin)).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

GRAVITY = np.array([0.3, -0.2, -9.81])


def corpus_dir() -> Path | None:
    """The ``robots`` folder of example-robot-data, or None if not installed."""
    for entry in sys.path:
        d = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    return None


def corpus_files() -> list[Path]:
    d = corpus_dir()
    if d is None:
        return []
    return sorted(p for p in d.rglob("*.urdf") if p.stat().st_size > 0)


def corpus_id(path: Path) -> str:
    d = corpus_dir()
    return str(path.relative_to(d)) if d is not None else path.name


def rel(a, b) -> float:
    """max |a - b| / max |b| (0 when both are zero)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = float(np.max(np.abs(b))) if b.size else 0.0
    err = float(np.max(np.abs(a - b))) if b.size else 0.0
    return err / scale if scale > 0 else err


def pinocchio_model(text: str, base: str, mimic: bool = False):
    """Pinocchio's model of a URDF text (None if Pinocchio refuses it)."""
    import pinocchio as pin

    try:
        if base == "free":
            model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer(), mimic)
        else:
            model = pin.buildModelFromXML(text, mimic)
    except Exception:  # noqa: BLE001 - Pinocchio raises RuntimeError, ValueError...
        return None
    model.gravity.linear = GRAVITY
    return model


def _maps(robot, model):
    """(our q -> Pinocchio's q, our v index of each Pinocchio v index)."""
    import pinocchio as pin

    names = robot.joint_names
    nb = robot.n_base
    nqb = robot.base_type.nq
    vmap = np.zeros(model.nv, dtype=int)
    parts = []   # per Pinocchio joint: (kind, our q index, pin q index)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if "Mimic" in jm.shortname():   # Pinocchio's own mimic support: no coordinate
            continue
        name = model.names[j]
        if jm.shortname() == "JointModelFreeFlyer":
            vmap[jm.idx_v:jm.idx_v + 6] = np.arange(6)
            parts.append(("free", 0, jm.idx_q))
            continue
        k = names.index(name)
        vmap[jm.idx_v] = nb + k
        parts.append(("cont" if jm.nq == 2 else "one", nqb + k, jm.idx_q))

    def to_pin(q):
        out = np.zeros(model.nq)
        for kind, ours, theirs in parts:
            if kind == "free":
                out[theirs:theirs + 7] = q[:7]
            elif kind == "cont":
                out[theirs], out[theirs + 1] = np.cos(q[ours]), np.sin(q[ours])
            else:
                out[theirs] = q[ours]
        return out

    assert pin is not None
    return to_pin, vmap


def compare(path: Path, base: str, mimic: str = "independent", n_states: int = 3,
            seed: int = 0) -> dict:
    """Load ``path`` here and in Pinocchio on ``base``; the result:

    ``{"pinocchio": bool, "spacearm": "ok" | error text, "warnings": [...],
    "n_joints": int, "errors": {quantity: largest relative difference}}``.
    """
    import pinocchio as pin

    from spacearm.models.robot import Robot
    from spacearm.validation import SpacearmError

    text = path.read_text(encoding="utf-8")
    model = pinocchio_model(text, base, mimic == "couple")
    out: dict = {"pinocchio": model is not None, "errors": {}, "warnings": []}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            robot = Robot.from_urdf(path, base=base, gravity=GRAVITY, mimic=mimic)
    except SpacearmError as exc:
        out["spacearm"] = str(exc)
        return out
    out["spacearm"] = "ok"
    out["warnings"] = [str(w.message) for w in caught]
    out["n_joints"] = robot.n_joints
    if model is None:
        return out
    data = model.createData()
    to_pin, vmap = _maps(robot, model)
    rng = np.random.default_rng(seed)
    errs = {k: 0.0 for k in ("M", "Cv+g", "forward dynamics", "centre of mass",
                             "kinetic energy")}
    lo, hi = robot.joint_limits
    for _ in range(n_states):
        q = robot.neutral()
        nqb = robot.base_type.nq
        qj = rng.uniform(-1.5, 1.5, robot.n_joints)
        finite = np.isfinite(lo) & np.isfinite(hi)
        qj[finite] = rng.uniform(lo[finite], hi[finite])
        q[nqb:] = qj
        if base == "free":
            q[:3] = rng.normal(size=3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        v = rng.normal(size=robot.nv)
        tau = rng.normal(size=robot.nv)
        qp = to_pin(q)
        vp = v[vmap]
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        errs["M"] = max(errs["M"], rel(robot.mass_matrix(q)[np.ix_(vmap, vmap)], M))
        b = pin.nonLinearEffects(model, data, qp, vp)
        errs["Cv+g"] = max(errs["Cv+g"], rel(robot.bias_forces(q, v)[vmap], b))
        if mimic == "couple":   # Pinocchio's ABA does not take mimic joints
            a = np.linalg.solve(M, tau[vmap] - b)
        else:
            a = pin.aba(model, data, qp, vp, tau[vmap])
        errs["forward dynamics"] = max(errs["forward dynamics"],
                                       rel(robot.forward_dynamics(q, v, tau)[vmap], a))
        if base == "free":   # a fixed base's root link does not move: not in ours
            com = pin.centerOfMass(model, data, qp)
            errs["centre of mass"] = max(errs["centre of mass"],
                                         rel(robot.center_of_mass(q), com))
        if mimic == "couple":   # nor does its kinetic energy: 1/2 v^T M v from its M
            ke = 0.5 * vp @ M @ vp
        else:
            ke = pin.computeKineticEnergy(model, data, qp, vp)
        errs["kinetic energy"] = max(errs["kinetic energy"],
                                     rel(robot.energy(q, v)[0], ke))
    out["errors"] = errs
    return out
