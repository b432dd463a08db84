"""The n-DOF dynamics against Pinocchio, on the same model, in one run.

Workload: the packaged 7-DOF arm on a free-flying servicer
(``servicer_7dof``, base="free": nq = 14, nv = 13), loaded by spacearm and by
Pinocchio from the same URDF.

* **Forward dynamics (ABA).**  spacearm: ``spatial.aba`` called N times from
  compiled code, as the simulation kernel calls it (preallocated workspace, no
  Python in between); the figure is the time per call.  Pinocchio: ``pin.aba``
  called N times from a Python loop, as a Python user calls it.  The two
  agree to ~1e-15 (printed).  Also RNEA and CRBA, the same way.
* **The same call from Python.**  ``Robot.forward_dynamics`` (validation and
  allocation per call), for what a user of the Python API pays.
* **Memory.**  The workspace of the O(n) algorithms against n (serial chains
  of 2 to 64 joints): bytes per joint, constant if memory grows linearly.
* **A whole closed loop.**  ``spacearm.simulate``: CTC (holding the exact
  model, H* and C* at zero momentum) on the free-flying servicer, 10 s at
  1 kHz, RK4 (one step per control period), warm.  Baseline: SPARTpy's
  free-floating ODE right-hand side (``SPART.space_robot_ode``, its compiled C
  core) integrated over the same 10 s by RK4 at 1 ms from Python, four
  evaluations per step, no controller at all.  SPART needs an inertial on
  every link: both load the same URDF with 1 g on the massless end-effector
  frame.
* **The paper's arm: general path against the closed form.**  A 10 s CTC run
  at 1 kHz of the two-link arm through the closed-form (sympy) plant and
  model, and through the same arm as a URDF tree (``Robot.from_arm``), which
  runs on the planar 3-vector algorithms (``models.planar``); for reference
  also the same tree forced onto the 6-vector algorithms.  CPU time (these
  runs are single-threaded), best of three interleaved rounds.

Each timing is the best of ``--repeat`` rounds of ``--n`` calls.  Run:
``python benchmarks/bench_robot.py`` (about 20 s, most of it compiling).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from numba import njit

import spacearm as sa
from spacearm.models import spatial as sp
from spacearm.models.robot import Robot, packaged_robots

HERE = Path(__file__).resolve().parent


@njit
def _aba_loop(topo, body, g, q, v, tau, W, out, n):
    for _ in range(n):
        sp.aba(topo, body, g, q, v, tau, W, out)


@njit
def _rnea_loop(topo, body, g, q, v, a, W, out, n):
    for _ in range(n):
        sp.rnea(topo, body, g, q, v, a, W, out)


@njit
def _crba_loop(topo, body, q, W, H, n):
    for _ in range(n):
        sp.crba(topo, body, q, W, H)


def best(fn, n, repeat) -> float:
    """Best time per call [s] of ``fn()`` doing n calls."""
    fn()  # warm
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) / n)
    return min(times)


def chain_urdf(n: int) -> str:
    links = ['<link name="l0"><inertial><mass value="10"/><inertia ixx="1" ixy="0" ixz="0" '
             'iyy="1" iyz="0" izz="1"/></inertial></link>']
    joints = []
    for k in range(1, n + 1):
        links.append(f'<link name="l{k}"><inertial><origin xyz="0.25 0 0"/><mass value="1"/>'
                     '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>'
                     "</inertial></link>")
        axis = ("0 0 1", "0 1 0", "1 0 0")[k % 3]
        # revolute, not continuous: Pinocchio gives a continuous joint two
        # coordinates (cos, sin), and the states are drawn in its coordinates
        joints.append(f'<joint name="j{k}" type="revolute"><parent link="l{k - 1}"/>'
                      f'<child link="l{k}"/><origin xyz="0.5 0 0"/><axis xyz="{axis}"/>'
                      '<limit lower="-3.14" upper="3.14" effort="100" velocity="10"/></joint>')
    return f'<robot name="chain">{"".join(links)}{"".join(joints)}</robot>'


K_STATES = 64   # random states cycled through, as the native harness does


@njit
def _aba_states(topo, body, g, Q, V, W, out, n):
    for k in range(n):
        sp.aba(topo, body, g, Q[k % K_STATES], V[k % K_STATES], V[(k + 1) % K_STATES], W, out)


@njit
def _rnea_states(topo, body, g, Q, V, W, out, n):
    for k in range(n):
        sp.rnea(topo, body, g, Q[k % K_STATES], V[k % K_STATES], V[(k + 1) % K_STATES], W, out)


@njit
def _crba_states(topo, body, Q, W, H, n):
    for k in range(n):
        sp.crba(topo, body, Q[k % K_STATES], W, H)


def _cpu_best(fn, n, repeat) -> float:
    """Best CPU time per call [s] of ``fn()`` doing n calls (CPU time: a
    descheduled moment on a shared machine does not count)."""
    fn()
    b = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        fn()
        b = min(b, (time.process_time() - t) / n)
    return b


def native(binary, urdf_path, base, repeat) -> tuple[float, float, float] | None:
    """Pinocchio's own C++ (aba, rnea, crba) [s] from the harness of
    ../shared/bench (best of ``repeat`` runs of its best-of-5)."""
    if binary is None:
        return None
    best3 = [float("inf")] * 3
    for _ in range(repeat):
        out = subprocess.run([str(binary), str(urdf_path), base], capture_output=True,
                             text=True, check=True).stdout.split()
        best3 = [min(b, float(x) * 1e-6) for b, x in zip(best3, out)]
    return tuple(best3)


def algorithms(urdf_path, base, n, rounds, binary) -> dict:
    """ABA, RNEA, CRBA per call: spacearm compiled, Pinocchio's C++, rounds
    interleaved (ours, then the harness, in each round)."""
    robot = Robot.from_urdf(urdf_path, base=base)
    model = (pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer()) if base == "free"
             else pin.buildModelFromUrdf(str(urdf_path)))
    model.gravity.linear = np.zeros(3)
    data = model.createData()
    assert (model.nq, model.nv) == (robot.nq, robot.nv), "the same coordinates in both"
    np.random.seed(1)
    Q = np.array([pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
                  for _ in range(K_STATES)])
    V = np.random.default_rng(1).uniform(-1, 1, size=(K_STATES, model.nv))
    topo, body, g = robot.tree.topo, robot.tree.body, np.zeros(3)
    W = sp.make_workspace(topo.shape[0])
    out = np.zeros(robot.nv)
    H = np.zeros((robot.nv, robot.nv))
    ours = dict.fromkeys(("aba", "rnea", "crba"), float("inf"))
    theirs = [float("inf")] * 3
    for _ in range(rounds):
        ours["aba"] = min(ours["aba"], _cpu_best(
            lambda: _aba_states(topo, body, g, Q, V, W, out, n), n, 3))
        ours["rnea"] = min(ours["rnea"], _cpu_best(
            lambda: _rnea_states(topo, body, g, Q, V, W, out, n), n, 3))
        ours["crba"] = min(ours["crba"], _cpu_best(
            lambda: _crba_states(topo, body, Q, W, H, n), n, 3))
        nat = native(binary, urdf_path, base, 1)
        if nat is not None:
            theirs = [min(a, b) for a, b in zip(theirs, nat)]
    sp.aba(topo, body, g, Q[0], V[0], V[1], W, out)
    ref = pin.aba(model, data, Q[0], V[0], V[1])
    err = float(np.max(np.abs(out - ref)) / np.max(np.abs(ref)))
    return {"nv": robot.nv, "spacearm_s": ours,
            "native_s": dict(zip(ours, theirs)) if binary else None, "aba_max_diff": err}


def python_api(urdf_path, n, rounds) -> dict:
    """Robot's methods against pin's Python calls, per call, interleaved."""
    robot = Robot.from_urdf(urdf_path, base="free")
    model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
    model.gravity.linear = np.zeros(3)
    data = model.createData()
    np.random.seed(2)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v, x = np.random.default_rng(2).normal(size=(2, model.nv))
    link = robot.link_names[-1]
    fid = model.getFrameId(link)
    frame = pin.LOCAL_WORLD_ALIGNED
    pairs = {
        "forward_dynamics / pin.aba": (lambda: robot.forward_dynamics(q, v, x),
                                       lambda: pin.aba(model, data, q, v, x)),
        "inverse_dynamics / pin.rnea": (lambda: robot.inverse_dynamics(q, v, x),
                                        lambda: pin.rnea(model, data, q, v, x)),
        "mass_matrix / pin.crba": (lambda: robot.mass_matrix(q), lambda: pin.crba(model, data, q)),
        "jacobian / pin.computeFrameJacobian": (
            lambda: robot.jacobian(q, link),
            lambda: pin.computeFrameJacobian(model, data, q, fid, frame)),
    }
    res = {}
    for name, (ours, theirs) in pairs.items():
        def loop(fn):
            def run():
                for _ in range(n):
                    fn()
            return run
        a = b = float("inf")
        for _ in range(rounds):
            a = min(a, _cpu_best(loop(ours), n, 3))
            b = min(b, _cpu_best(loop(theirs), n, 3))
        res[name] = {"spacearm_s": a, "pin_s": b}
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=20000, help="calls per round")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved rounds")
    ap.add_argument("--native", default=str(HERE / "results" / "pin_native"),
                    help="the native Pinocchio harness (../shared/bench/build_pin_native.sh "
                         "VENV OUT builds it; default: %(default)s; missing: skipped)")
    ap.add_argument("--algorithms-only", action="store_true",
                    help="only the algorithms and the Python API (no closed loops)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    n, rep = args.n, args.repeat
    binary = Path(args.native) if Path(args.native).is_file() else None
    if binary is None:
        print(f"no native harness at {args.native}: Pinocchio's C++ column skipped")

    path = packaged_robots()["servicer_7dof"]
    with tempfile.TemporaryDirectory() as tmp:
        chain = Path(tmp) / "chain30.urdf"
        chain.write_text(chain_urdf(30))
        cases = {"servicer_7dof, free base": (path, "free"),
                 "servicer_7dof, fixed base": (path, "fixed"),
                 "30-joint chain, free base": (chain, "free")}
        algo = {name: algorithms(p, base, n, rep, binary) for name, (p, base) in cases.items()}
    print(f"one call, compiled, best of {rep} interleaved rounds x {n} calls over "
          f"{K_STATES} random states (CPU time)")
    print(f"{'model':<28}{'':<6}{'spacearm [us]':>14}{'Pinocchio C++ [us]':>20}{'ratio':>8}")
    for name, r in algo.items():
        for alg in ("aba", "rnea", "crba"):
            ours = r["spacearm_s"][alg]
            theirs = r["native_s"][alg] if r["native_s"] else float("nan")
            print(f"{name + ' (nv ' + str(r['nv']) + ')':<28}{alg:<6}{ours * 1e6:>14.3f}"
                  f"{theirs * 1e6:>20.3f}{theirs / ours:>7.2f}x")
        print(f"{'':<28}max |ABA - pin.aba| / max |pin.aba| {r['aba_max_diff']:.1e}")
    api = python_api(path, n // 4, rep)
    print("from Python, servicer_7dof free base, per call:")
    for name, r in api.items():
        print(f"  {name:<38}{r['spacearm_s'] * 1e6:>8.2f} us{r['pin_s'] * 1e6:>8.2f} us"
              f"{r['pin_s'] / r['spacearm_s']:>7.2f}x")
    doc = {"algorithms": algo, "python_api": api}
    if not args.algorithms_only:
        doc.update(_loops(path, rep))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(doc, f, indent=2)


def _loops(path, rep) -> dict:
    mem = []
    for nj in (2, 4, 8, 16, 32, 64):
        r = Robot.from_urdf_string(chain_urdf(nj), base="free")
        nbytes = (sp.make_workspace(r.tree.topo.shape[0]).nbytes + r.tree.body.nbytes
                  + r.tree.topo.nbytes + sp.rk4_scratch_size(r.nq, r.nv) * 8)
        mem.append((nj, nbytes))
    print("memory of the plant (tree arrays, ABA workspace, RK4 scratch) against n:")
    for nj, nbytes in mem:
        print(f"  n = {nj:>3}: {nbytes:>7} B, {nbytes / (nj + 1):.0f} B per body")
    loop = closed_loop(path, rep)
    print(f"10 s CTC closed loop at 1 kHz on the free flyer: spacearm {loop['spacearm_s']:.3f} s; "
          f"SPARTpy ODE, RK4 from Python {loop['spartpy_s']:.3f} s: "
          f"{loop['spartpy_s'] / loop['spacearm_s']:.1f}x")
    two = two_link(rep)
    print(f"paper arm, 10 s CTC at 1 kHz: closed form {two['closed_s'] * 1e3:.2f} ms, tree "
          f"(planar algorithms) {two['tree_s'] * 1e3:.2f} ms: "
          f"{two['tree_s'] / two['closed_s']:.2f}x; tree on the 6-vector algorithms "
          f"{two['spatial_s'] * 1e3:.2f} ms: {two['spatial_s'] / two['closed_s']:.2f}x; max |q "
          f"difference| {two['max_dq']:.1e} rad")
    return {"memory_bytes": mem, "closed_loop": loop, "two_link": two}


def _best_call(fn, repeat, clock=time.perf_counter):
    fn()
    best = float("inf")
    for _ in range(repeat):
        t = clock()
        fn()
        best = min(best, clock() - t)
    return best


def closed_loop(path, repeat) -> dict:
    robot = Robot.from_urdf(path, base="free")
    ref = sa.Sine(offset=0.17, amplitude=0.3, period=10.0, phase=0.0)
    ctrl = sa.CTC(model=robot, kp=25.0, kd=10.0)
    ours = _best_call(lambda: sa.simulate(robot, ctrl, ref, 10.0, dt=1e-3), repeat)

    from SPARTpy import SPART
    text = path.read_text().replace(
        '<link name="end_effector"/>',
        '<link name="end_effector"><inertial><mass value="0.001"/><inertia ixx="1e-6" '
        'ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>')
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(text)
    spart = SPART(f.name)
    _, y0, tau = spart.space_robot_ode_input(
        0.0, np.eye(3), np.zeros(3), np.zeros(6), np.full(7, 0.17), np.zeros(7),
        np.zeros((6, 1)), np.full((7, 1), 0.1))

    def rk4():
        y, h = y0.copy(), 1e-3
        for k in range(10000):
            t = k * h
            k1 = spart.space_robot_ode(t, y, tau)
            k2 = spart.space_robot_ode(t + h / 2, y + h / 2 * k1, tau)
            k3 = spart.space_robot_ode(t + h / 2, y + h / 2 * k2, tau)
            k4 = spart.space_robot_ode(t + h, y + h * k3, tau)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return y

    theirs = _best_call(rk4, max(1, repeat // 3))
    return {"spacearm_s": ours, "spartpy_s": theirs}


def two_link(repeat) -> dict:
    arm = sa.FixedBaseArm()                 # its own backend: the closed form
    tree = arm.using("planar tree")         # the same robot on the 3-vector algorithms
    ref = sa.Sine.paper()
    spatial = arm.using("spatial tree")     # the 6-vector path, for reference
    # single-threaded runs of ~10 ms: CPU time, which a busy machine disturbs
    # less than the wall clock; rounds interleaved
    closed = general = six = float("inf")
    for _ in range(3):
        closed = min(closed, _best_call(lambda: sa.simulate(arm, sa.CTC(model=arm), ref, 10.0),
                                        repeat, time.process_time))
        general = min(general, _best_call(
            lambda: sa.simulate(tree, sa.CTC(model=tree), ref, 10.0), repeat, time.process_time))
        six = min(six, _best_call(lambda: sa.simulate(spatial, sa.CTC(model=spatial), ref, 10.0),
                                  repeat, time.process_time))
    a = sa.simulate(arm, sa.CTC(model=arm), ref, 10.0)
    b = sa.simulate(tree, sa.CTC(model=tree), ref, 10.0)
    return {"closed_s": closed, "tree_s": general, "spatial_s": six,
            "max_dq": float(np.max(np.abs(a.q - b.q)))}


if __name__ == "__main__":
    main()
