"""report.html of the capture mission: one self-contained page.

The plots (PNG) and the animation (GIF) are embedded as base64, so the page
can be mailed or archived alone.  It holds the comparison table (one row per
controller), the impact and the plan, the mass sweep, the scenario as run
(TOML), and plain notes of what is modelled and what is not.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

import numpy as np

from spacearm.mission.run import Mission

NOTES = """
<ul>
<li><b>Modelled.</b> A planar free-floating chaser (base x0, y0, th0 and two joints),
equations of motion from the Lagrangian (sympy, <code>models/derivation.py</code>); no
gravity, no external force or torque, so linear and angular momentum are conserved;
the controllers (CTC, SMC, NSMCTC) use the generalized inertia matrix H*(q) of the
nominal chaser, which is exact only at zero momentum; RK4 integration, zero-order hold
on the torque, sensor noise and delay, loss of effectiveness and saturation of the
drives, the joint safe region.</li>
<li><b>The capture</b> is a perfectly inelastic, instantaneous impact: the debris becomes
part of link 2 where it is at t_c and the generalized momentum is conserved
(M_c xd+ = M_a xd- + J_d^T p_d). The controllers are not told the debris' mass or
inertia: after the capture their model is wrong by exactly the debris, and the system's
momentum is no longer zero.</li>
<li><b>"Stopping the tumble"</b> means stopping the debris' rotation <i>relative to the
chaser</i> (joint rates to zero at the stow pose). The base has no attitude control and
nothing external acts, so the angular momentum the debris brought is conserved: at the
end the whole stack (base, arm, debris) turns slowly together (the final base rate in
the table).</li>
<li><b>Not modelled.</b> Contact dynamics and the gripper (the grasp is rigid as soon as
the end effector is within the gripper's tolerance; the relative position and velocity
at that instant are simply frozen in); collisions (the approach path is only checked
against the debris disc, not the base or the arm); flexibility, friction, actuator
dynamics; orbital mechanics (relative motion over tens of seconds is taken as free
drift); the third dimension; estimation of the debris' motion (the planner knows it
exactly); base attitude or position control.</li>
<li><b>Reading the comparison.</b> Each controller flies with the gains of the
scenario's <code>[controllers.*]</code> tables; they are not matched in stiffness, so
compare the peak torques with the errors (a stiffer law tracks better and pushes
harder). A capture miss with a correct joint tracking (small approach RMSE) is not the
controller's: with a model error of the links the planner's zero-momentum base recoil
differs from the true one, and perfectly tracked joint references put the end effector
elsewhere; a joint-space controller cannot see it (a Cartesian servo on the grasp point
would).</li>
<li>The sensor delay buffer restarts at the capture (the second simulation is a new run
continued from the first; the controller's own state carries over).</li>
</ul>
"""


def _img(path: Path, mime: str, alt: str, width: str | None = None) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    w = f' style="max-width:{width}"' if width else ' style="max-width:100%"'
    return f'<img alt="{html.escape(alt)}" src="data:{mime};base64,{data}"{w}>'


def _f(v, fmt: str = ".3g", scale: float = 1.0) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, (list, tuple)):   # a vector (3-D momentum)
        return _pair(v, fmt, scale)
    return format(v * scale, fmt)


def _pair(v, fmt=".3g", scale=1.0) -> str:
    if v is None:
        return "–"
    return " / ".join(_f(x, fmt, scale) for x in v)


def _joints(values, fmt: str) -> str:
    return "(" + ", ".join(format(float(v), fmt) for v in values) + ")"


def _joints_deg(q) -> str:
    return _joints(np.degrees(q), ".4g")


def _chaser(sc) -> str:
    """The chaser in a few words: its base and mass."""
    p = sc.plant
    base_mass = float(p.tree.link_mass[0])   # the root link's own mass
    tl = p.two_link
    if tl is not None and tl.base is not None:
        return f"base {tl.base.m:g} kg / {tl.base.I:g} kg m²"
    return (f"{p.name} ({p.n_joints} joints, {p.total_mass:.4g} kg) on a {p.base} base "
            f"of {base_mass:.4g} kg")


def _table(head, rows) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def comparison_rows(mission: Mission) -> tuple[list[str], list[list[str]]]:
    head = ["controller", "result", "approach RMSE q1 / q2 [deg]", "capture error [mm]",
            "capture speed error [mm/s]",
            "base attitude excursion [deg]", "RMSE after capture q1 / q2 [deg]",
            "settling time after capture [s]", "peak torque j1 / j2 [N m]",
            "joint-limit margin j1 / j2 [deg]", "final debris rate rel. base [deg/s]",
            "final stack rate [deg/s]"]
    rows = []
    for name, run in mission.runs.items():
        m = run.metrics
        cap = m.get("capture") or {}
        after = m.get("after_capture") or {}
        ok = ('<span class="ok">completed</span>' if run.success else
              f'<span class="fail">failed</span><br><small>{html.escape(run.message)}</small>')
        rows.append([
            f"<b>{name.upper()}</b>", ok,
            _pair(m.get("approach_rmse_deg"), ".3g"),
            _f(cap.get("position_error_m"), ".3g", 1e3),
            _f(cap.get("velocity_error_m_s"), ".3g", 1e3),
            _f(m["base"]["attitude_excursion_deg"], ".2f"),
            _pair(after.get("rmse_deg"), ".3g"),
            _f(after.get("settling_time_overall_s"), ".2f"),
            _pair(m["peak_torque_Nm"], ".3g"),
            _pair(m["joint_limit_margin_deg"], ".1f"),
            _f(after.get("relative_spin_final_deg_s"), ".2g"),
            _f(after.get("stack_rate_final_deg_s"), ".3g"),
        ])
    return head, rows


def build_html(mission: Mission, folder: Path, images: list[Path], gif: Path | None,
               scenario_toml: str) -> str:
    sc = mission.scenario
    d = sc.debris
    plan = mission.plan.summary()
    head, rows = comparison_rows(mission)
    n = sc.plant.n_joints
    lims = [sc.actuator.limit(j, n) for j in range(n)]
    lo, hi = sc.limits.bounds(n)
    safe = " / ".join(f"[{math.degrees(a):.4g}, {math.degrees(b):.4g}]" for a, b in zip(lo, hi))
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>spacearm mission: {html.escape(sc.name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
        "color:#222}table{border-collapse:collapse;margin:1em 0;font-size:0.9em}"
        "td,th{border:1px solid #bbb;padding:0.3em 0.6em;text-align:right;vertical-align:top}"
        "th{background:#eee}td:first-child,th:first-child{text-align:left}"
        ".ok{color:#1a7f37}.fail{color:#c62828;font-weight:bold}"
        "pre{background:#f6f6f6;padding:1em;overflow:auto;font-size:0.85em}</style>",
        "</head><body>",
        f"<h1>Debris capture: {html.escape(sc.name)}</h1>",
        f"<p>{html.escape(sc.doc['scenario'].get('description', ''))}</p>",
        f"<p>A {d.mass:g} kg debris object (radius {d.radius:g} m, inertia {d.inertia:.3g} "
        f"kg m², tumbling at {math.degrees(d.spin):.3g} deg/s, drifting at "
        f"{math.hypot(*d.velocity):.3g} m/s) is met by the end effector at "
        f"t_c = {sc.t_capture:g} s with matching velocity, grasped, and stowed at "
        f"q = {_joints_deg(sc.stow_q)} deg over "
        f"{sc.stow_duration:g} s, then held for {sc.hold:g} s. The chaser: "
        f"{html.escape(_chaser(sc))}, no attitude control; "
        f"drive limits {_joints(lims, '.4g')} N m "
        f"({'a torque at its limit fails the run' if sc.on_limit == 'fail' else 'saturating'}); "
        f"joint safe region {safe} deg.</p>",
        "<h2>Comparison</h2>",
        _table(head, rows),
        "<p><small>Capture errors: end effector vs grasp point at t_c (true states). "
        "RMSE: e = q − q_ref over the stabilisation. Settling: from t_c until |q − q_stow| ≤ "
        f"{sc.metrics['settle_band_deg']:g} deg and |qd| ≤ {sc.metrics['settle_rate_deg_s']:g}"
        " deg/s for good (the stow reference itself takes "
        f"{sc.stow_duration:g} s). Margins: the smallest distance to the safe region over the "
        "whole mission. Stack rate: the base's rate at the end, the residual rotation of the "
        "whole stack that carries the debris' angular momentum.</small></p>",
    ]
    if gif is not None:
        parts += [f"<h2>Animation ({html.escape(sc.animation['controller'].upper())})</h2>",
                  _img(gif, "image/gif", "animation of base, arm and debris"),
                  "<p><small>Dashed: the planned end-effector path; +: the system's centre of "
                  "mass (fixed while the chaser flies alone).</small></p>"]
    parts += ["<h2>Plan</h2>", _table(
        ["quantity", "value"],
        [["end-effector path length [m]", _f(plan["path_length_m"], ".3g")],
         ["reference miss at t_c, position [m] / velocity [m/s]",
          f"{plan['reference_position_error_m']:.2e} / "
          f"{plan['reference_velocity_error_m_s']:.2e}"],
         ["smallest singular value of J* [m/rad]", _f(plan["sigma_min_m_rad"], ".3g")],
         ["clearance of the path to the debris rim [m]", _f(plan["debris_clearance_m"], ".3g")],
         ["joints at t_c [deg]", _pair(plan["q_capture_deg"], ".4g")],
         ["joint rates at t_c [deg/s]", _pair(plan["qd_capture_deg_s"], ".3g")],
         ["peak nominal torque [N m]", _pair(plan["peak_reference_torque_Nm"], ".3g")],
         ["base attitude change over the approach [deg]",
          _f(plan["base_attitude_change_deg"], ".3g")]])]
    imp_rows = []
    for name, run in mission.runs.items():
        cap = run.metrics.get("capture") or {}
        if "linear_momentum_rel_error" in cap:
            imp_rows.append([name.upper(), _pair(cap["linear_momentum_before"], ".6g"),
                             _f(cap["angular_momentum_before"], ".6g"),
                             f"{cap['linear_momentum_rel_error']:.1e} / "
                             f"{cap['angular_momentum_rel_error']:.1e}",
                             f"{cap['kinetic_energy_before_J']:.4g} → "
                             f"{cap['kinetic_energy_after_J']:.4g}",
                             _pair(cap["joint_rates_before_deg_s"], ".3g") + " → "
                             + _pair(cap["joint_rates_after_deg_s"], ".3g")])
    if imp_rows:
        parts += ["<h2>Impact</h2>", _table(
            ["controller", "linear momentum [kg m/s]", "angular momentum about O [kg m²/s]",
             "relative change linear / angular", "kinetic energy [J]",
             "joint rates [deg/s]"], imp_rows)]
    sweeps = {n: r.sweep for n, r in mission.runs.items() if r.sweep}
    if sweeps:
        parts.append("<h2>Debris-mass sweep</h2><p>The stabilisation flown again for each "
                     "debris mass (same approach and capture; inertia scaled with the mass), "
                     "one batch per controller.</p>")
        for name, rows_ in sweeps.items():
            parts.append(f"<h3>{name.upper()}</h3>")
            parts.append(_table(
                ["mass [kg]", "result", "RMSE q1 / q2 [deg]", "max |e| [deg]",
                 "settling [s]", "peak torque [N m]", "margin [deg]"],
                [[_f(r["debris_mass_kg"], ".3g"),
                  '<span class="ok">ok</span>' if r["success"] else
                  f'<span class="fail">failed</span><br><small>{html.escape(r["message"])}'
                  "</small>",
                  _pair(r["rmse_deg"]), _pair(r["max_abs_error_deg"]),
                  _f(r["settling_time_overall_s"], ".2f"), _pair(r["peak_torque_Nm"]),
                  _pair(r["joint_limit_margin_deg"], ".1f")] for r in rows_]))
    parts.append("<h2>Plots</h2>")
    for p in images:
        parts.append(f"<p>{_img(p, 'image/png', p.stem)}</p>")
    parts += ["<h2>What is modelled and what is not</h2>", NOTES,
              "<h2>Scenario (as run)</h2>", f"<pre>{html.escape(scenario_toml)}</pre>",
              f"<p><small>Runtime: {html.escape(_runtime(mission))}</small></p>",
              "</body></html>"]
    return "\n".join(parts)


def _runtime(mission: Mission) -> str:
    return ", ".join(f"{k} {v:.1f} s" for k, v in mission.runtime.items())


def write_report(mission: Mission, path: Path, images: list[Path], gif: Path | None,
                 scenario_toml: str) -> Path:
    path = Path(path)
    path.write_text(build_html(mission, path.parent, images, gif, scenario_toml),
                    encoding="utf-8")
    return path


__all__ = ["build_html", "comparison_rows", "write_report"]
