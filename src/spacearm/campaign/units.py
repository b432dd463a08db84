"""The units of a campaign's columns: its varied scenario keys and its metrics.

The report (``report.html``) gives them in every table and on every axis.
Per-joint columns (``rmse_1``, ``plant.mass_scale_2``) take the unit of their
key or metric, in the units of that joint's type when the campaign's
robot is given (``kinds``: :func:`spacearm.units.joint_kinds`): a
revolute joint's rad and N m, a prismatic joint's m and N
(:func:`spacearm.units.for_kind`).  Keys ending in ``_deg`` are in
degrees, ``_deg_s`` in deg/s.
"""

from __future__ import annotations

import re

from spacearm.units import for_kind, joint_kinds

# [vary] keys: the scenario sections' units (scenarios/sections.py, mission/scenario.py)
KEYS = {
    "scenario.t_final": "s", "scenario.dt": "s", "scenario.sample_time": "s",
    "scenario.log_every": "samples",
    "arm.m": "kg", "arm.l": "m", "arm.lc": "m", "arm.I": "kg m²", "arm.g": "m/s²",
    "plant.mass_scale": "1", "plant.inertia_scale": "1",
    "base.m": "kg", "base.I": "kg m²", "base.mount": "m",
    "robot.gravity": "m/s²",
    "disturbance.amplitude": "N m", "disturbance.omega": "rad/s", "disturbance.phase": "rad",
    "disturbance.bias": "N m",
    "sensor.noise_q": "rad", "sensor.noise_qd": "rad/s", "sensor.delay": "control samples",
    "sensor.seed": "1",
    "actuator.effectiveness": "1", "actuator.tau_max": "N m",
    "limits.bound": "1",
    "debris.mass": "kg", "debris.radius": "m", "debris.inertia": "kg m²",
    "debris.centre": "m", "debris.velocity": "m/s", "debris.grasp_error": "m",
    "debris.plane_z": "m",
    "approach.t_capture": "s", "approach.ik_gain": "1/s", "approach.min_sigma": "1",
    "approach.reach_margin": "m",
    "gripper.tol_pos": "m", "gripper.tol_vel": "m/s",
    "stow.duration": "s", "stow.hold": "s",
}

# metric columns (metrics.evaluate; mission.run) on revolute joints
METRICS = {
    "rmse": "rad", "max_abs_error": "rad", "iae": "rad s", "ise": "rad² s", "itae": "rad s²",
    "convergence_time": "s", "effort": "N² m² s", "peak_torque": "N m",
    "chattering_tv": "N m/s", "chattering_hf": "1",
    # V = 1/2 s^T M s with s in rad/s and M in kg m^2: joules; V' in watts
    "lyapunov_V0": "J", "lyapunov_V_end": "J", "lyapunov_V_max": "J",
    "lyapunov_Vdot_nonpositive_share": "1", "lyapunov_Vdot_mean": "W",
    "lyapunov_Vdot_end": "W",
    "approach_rmse_deg": "deg", "stow_rmse_deg": "deg", "settling_time": "s",
    "joint_limit_margin_deg": "deg", "torque_limit_share": "1",
    "capture_position_error": "m", "capture_velocity_error": "m/s",
    "settling_time_overall": "s", "base_attitude_excursion_deg": "deg",
}

UNKNOWN = "as in the scenario file"
_JOINT = re.compile(r"(.+)_(\d+)")


def _strip_joint(column: str, table: dict) -> str:
    if column in table:
        return column
    m = _JOINT.fullmatch(column)
    return m.group(1) if m and m.group(1) in table else column


def unit(column: str, kinds: tuple[str, ...] | None = None) -> str:
    """The unit of a metric or varied-key column ("1": a ratio or a share); a
    per-joint column (``rmse_3``) in its joint's units when ``kinds`` gives the
    joints' types."""
    for table in (METRICS, KEYS):
        c = _strip_joint(column, table)
        if c in table:
            m = _JOINT.fullmatch(column) if c != column else None
            j = int(m.group(2)) - 1 if m else -1
            if kinds is not None and 0 <= j < len(kinds):
                return for_kind(table[c], kinds[j])
            return table[c]
    name = column.rsplit(".", 1)[-1]
    name = _JOINT.fullmatch(name).group(1) if _JOINT.fullmatch(name) else name
    if name.endswith("_deg_s"):
        return "deg/s"
    if name.endswith("_deg"):
        return "deg"
    return UNKNOWN


def label(column: str, kinds: tuple[str, ...] | None = None) -> str:
    """``column [unit]``."""
    return f"{column} [{unit(column, kinds)}]"


def campaign_kinds(camp) -> tuple[str, ...] | None:
    """The joint types of a campaign's robot (its scenario's ``[robot]`` table),
    or None: the paper's arm, whose joints turn."""
    raw = getattr(camp, "scenario_raw", None) or {}
    if "robot" not in raw or getattr(camp, "kind", "tracking") != "tracking":
        return None
    from spacearm.scenarios import _robot
    from spacearm.validation import SpacearmError

    try:
        robot = _robot({"robot": raw["robot"]}, camp.scenario_source)
    except SpacearmError:
        return None
    return joint_kinds(robot, robot.n_joints)


__all__ = ["KEYS", "METRICS", "campaign_kinds", "label", "unit"]
