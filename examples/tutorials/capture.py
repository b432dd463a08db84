"""Tutorial: capturing a tumbling debris object from a free-floating base.

The packaged ``capture`` mission (docs/mission.md): the arm on a recoiling
base plans an approach to the debris' grasp point, follows it with computed
torque (CTC), grasps (an impulsive impact that conserves momentum) and
stabilises the stack.  ``spacearm mission capture --out DIR`` flies it with
CTC, SMC and NSMCTC and writes a GIF, plots and a report; here, one
controller from Python.

Run: ``python examples/tutorials/capture.py``
"""

from spacearm.mission import fly, load_capture

sc = load_capture("capture")
run = fly(sc, "ctc", sweep=False)          # approach, grasp, stabilise
print(run.message)
m = run.metrics
print(f"phase reached: {m['phase_reached']}; success: {run.success}")
cap = m["capture"]
print(f"grasp missed by {cap['position_error_m'] * 100:.2e} cm, "
      f"{cap['velocity_error_m_s'] * 100:.2e} cm/s")
print("momentum through the impact, relative error: "
      f"linear {cap['linear_momentum_rel_error']:.1e}, "
      f"angular {cap['angular_momentum_rel_error']:.1e}")
print("after the capture, momentum drift:", m["after_capture"]["momentum_drift"])
assert run.success
assert cap["linear_momentum_rel_error"] < 1e-10 and cap["angular_momentum_rel_error"] < 1e-10
