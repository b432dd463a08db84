"""Where the time goes, down to the hardware (issue 22, section 6).

This VM exposes no hardware counters (``perf stat`` sees none), so the figures
are counts from the code and rates measured with small loops:

1. **The machine**: CPU, clock, vector width and FMA from ``lscpu`` and
   ``/proc/cpuinfo``; the measured rate of double-precision multiply-adds
   (numba compiles without ``fastmath``: no fused multiply-add, so a mul and
   an add are two instructions) as a latency-bound chain, as independent
   scalar chains and as a vectorised loop in L1.
2. **One ABA** of ``servicer_7dof`` on its free base (nv = 13): its flops
   counted by running the compiled algorithm's own Python source
   (``spatial.aba``'s ``py_func`` and every helper's) on numbers that count
   each operation, against its measured time; the same on the fixed base.
3. **The paper arm's CTC closed loop** (controller step + RK4 step of the
   closed form, no log): the static count of the hot loop's instructions
   (straight-line code for two joints: what one step executes, outside the
   rare branches) and its measured time.
4. **The critical path of one RK4 stage** of the paper arm: the longest chain
   of dependent operations through the generated ``fb_accel_sc`` and
   ``sincos_shift``, at the latencies assumed below, against the measured
   time of a stage.

Run: ``python benchmarks/bench_floor.py`` (about a minute); the figures are
recorded in ``benchmarks/README.md`` (absolute times need a quiet machine).
"""

from __future__ import annotations

import argparse
import ast
import inspect
import math
import re
import subprocess
import textwrap
import time
import types
from collections import Counter

import numpy as np
from numba import njit
from numba.core.registry import CPUDispatcher

# assumed latencies [cycles] of double-precision scalar operations on AMD Zen 4/5
# (AMD's software optimisation guide and Agner Fog's instruction tables: vaddsd,
# vmulsd 3, vdivsd 13, vsqrtsd ~15-21); a load from L1 ~4-5
LATENCY = {"add": 3, "mul": 3, "div": 13, "load": 4}


# ------------------------------------------------------------------ the machine

def machine() -> dict:
    text = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    info = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
    info = {k.strip(): v.strip() for k, v in info.items()}
    flags = info.get("Flags", "").split()
    mhz = None
    for key in ("CPU max MHz", "CPU MHz"):
        if key in info:
            mhz = float(info[key])
            break
    if mhz is None:
        try:
            for line in open("/proc/cpuinfo"):
                if line.startswith("cpu MHz"):
                    mhz = float(line.split(":")[1])
                    break
        except OSError:
            pass
    width = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    return {"model": info.get("Model name", "?"), "family": info.get("CPU family", "?"),
            "cores": int(info.get("CPU(s)", "1")), "mhz": mhz, "doubles_per_vector": width,
            "fma": "fma" in flags, "hypervisor": info.get("Hypervisor vendor", "none")}


@njit(error_model="numpy")
def _chain(n, a, b):
    x = 0.5
    for _ in range(n):
        x = x * a + b            # one dependent mul + add per iteration
    return x


@njit(error_model="numpy")
def _chains8(n, a, b):
    x0, x1, x2, x3, x4, x5, x6, x7 = 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8
    for _ in range(n):
        x0 = x0 * a + b
        x1 = x1 * a + b
        x2 = x2 * a + b
        x3 = x3 * a + b
        x4 = x4 * a + b
        x5 = x5 * a + b
        x6 = x6 * a + b
        x7 = x7 * a + b
    return x0 + x1 + x2 + x3 + x4 + x5 + x6 + x7


@njit(error_model="numpy")
def _vector(x, reps, a, b):
    for _ in range(reps):
        for i in range(x.shape[0]):
            x[i] = x[i] * a + b
    return x[0]


def _best(fn, rounds=5):
    fn()
    b = float("inf")
    for _ in range(rounds):
        t = time.process_time()
        fn()
        b = min(b, time.process_time() - t)
    return b


def flop_rates() -> dict:
    """GFLOP/s (a mul and an add = 2 flops) of a dependent chain, of 8 independent
    chains, and of a vectorised loop over 1024 doubles (L1)."""
    n = 20_000_000
    a, b = 0.999999, 1e-7
    chain = 2 * n / _best(lambda: _chain(n, a, b)) / 1e9
    chains = 16 * n / _best(lambda: _chains8(n, a, b)) / 1e9
    x = np.full(1024, 0.5)
    reps = 40_000
    vec = 2 * 1024 * reps / _best(lambda: _vector(x, reps, a, b)) / 1e9
    return {"chain": chain, "chains8": chains, "vector": vec}


# ------------------------------------------------------------------ counting flops

class Counted:
    """A number that counts the operations done on it (``COUNTS``)."""

    __slots__ = ("v",)
    COUNTS: Counter = Counter()

    def __init__(self, v):
        self.v = float(v)

    def __float__(self):
        return self.v


def _val(x):
    return x.v if isinstance(x, Counted) else x


def _binary(kind, fn):
    def op(a, b):
        Counted.COUNTS[kind] += 1
        return Counted(fn(_val(a), _val(b)))

    def rop(a, b):
        Counted.COUNTS[kind] += 1
        return Counted(fn(_val(b), _val(a)))
    return op, rop


Counted.__add__, Counted.__radd__ = _binary("add", lambda a, b: a + b)
Counted.__sub__, Counted.__rsub__ = _binary("add", lambda a, b: a - b)
Counted.__mul__, Counted.__rmul__ = _binary("mul", lambda a, b: a * b)
Counted.__truediv__, Counted.__rtruediv__ = _binary("div", lambda a, b: a / b)
Counted.__pow__, _ = _binary("mul", lambda a, b: a ** b)   # x**2 only: one product


def _neg(a):
    Counted.COUNTS["neg"] += 1
    return Counted(-a.v)


def _abs(a):
    Counted.COUNTS["compare/abs"] += 1
    return Counted(abs(a.v))


Counted.__neg__ = _neg
Counted.__pos__ = lambda a: a
Counted.__abs__ = _abs
Counted.__hash__ = lambda a: hash(a.v)
Counted.__bool__ = lambda a: bool(a.v)
def _comparison(f):
    def cmp(a, b):
        Counted.COUNTS["compare/abs"] += 1
        return f(float(_val(a)), float(_val(b)))
    return cmp


for _name in ("lt", "le", "gt", "ge", "eq", "ne"):
    setattr(Counted, f"__{_name}__", _comparison(getattr(float, f"__{_name}__")))


class CountedMath:
    """``math`` whose sqrt, sin and cos count (each one operation, listed apart)."""

    pi = math.pi

    @staticmethod
    def sqrt(x):
        Counted.COUNTS["sqrt"] += 1
        return Counted(math.sqrt(_val(x)))

    @staticmethod
    def sin(x):
        Counted.COUNTS["sin/cos"] += 1
        return Counted(math.sin(_val(x)))

    @staticmethod
    def cos(x):
        Counted.COUNTS["sin/cos"] += 1
        return Counted(math.cos(_val(x)))

    @staticmethod
    def copysign(a, b):
        return Counted(math.copysign(_val(a), _val(b)))

    @staticmethod
    def isnan(x):
        return math.isnan(_val(x))


def interpreted(module) -> types.SimpleNamespace:
    """The module's compiled functions as their Python source, calling each other
    (not the compiled code), with :class:`CountedMath` for ``math``."""
    g = dict(vars(module))
    for name, obj in list(g.items()):
        if isinstance(obj, CPUDispatcher):
            f = obj.py_func
            g[name] = types.FunctionType(f.__code__, g, name, f.__defaults__, f.__closure__)
    g["math"] = CountedMath
    return types.SimpleNamespace(**g)


def _counted(a):
    out = np.empty(a.shape, dtype=object)
    for idx in np.ndindex(a.shape):
        out[idx] = Counted(a[idx])
    return out


def _states(robot, rng):
    q = rng.uniform(-1.0, 1.0, robot.nq)
    if robot.base == "free":
        u = rng.normal(size=4)
        q[3:7] = u / np.linalg.norm(u)
    return q, rng.uniform(-1.0, 1.0, robot.nv), rng.uniform(-1.0, 1.0, robot.nv)


def aba_counts(base: str) -> tuple[Counter, int]:
    from spacearm.models import spatial
    from spacearm.models.robot import Robot

    robot = Robot.packaged("servicer_7dof", base=base)
    sp = interpreted(spatial)
    topo, body = robot.tree.topo, robot.tree.body
    q, v, tau = _states(robot, np.random.default_rng(1))
    args = (topo, _counted(body), _counted(np.zeros(3)), _counted(q), _counted(v),
            _counted(tau), _counted(spatial.make_workspace(topo.shape[0])),
            _counted(np.zeros(robot.nv)))
    Counted.COUNTS.clear()
    sp.aba(*args)
    counts = Counter(Counted.COUNTS)
    # the same numbers as the compiled ABA (the replica is the algorithm, not a copy)
    W = spatial.make_workspace(topo.shape[0])
    out = np.zeros(robot.nv)
    spatial.aba(topo, body, np.zeros(3), q, v, tau, W, out)
    assert np.allclose(out, [float(x) for x in args[-1]], rtol=0, atol=1e-12 * np.abs(out).max())
    return counts, robot.nv


def _tree_bodies(base: str):
    from spacearm.models.robot import Robot

    return Robot.packaged("servicer_7dof", base=base).tree.topo


def aba_time(base: str, n: int = 20_000) -> float:
    """Seconds per compiled ABA call (64 states in turn, as bench_robot.py)."""
    from spacearm.models import spatial
    from spacearm.models.robot import Robot

    robot = Robot.packaged("servicer_7dof", base=base)
    rng = np.random.default_rng(2)
    S = [_states(robot, rng) for _ in range(64)]
    Q = np.array([s[0] for s in S])
    V = np.array([s[1] for s in S])
    topo, body = robot.tree.topo, robot.tree.body
    W = spatial.make_workspace(topo.shape[0])
    out = np.zeros(robot.nv)
    loop = _aba_states(spatial.aba)
    return _best(lambda: loop(topo, body, np.zeros(3), Q, V, W, out, n)) / n


def _aba_states(aba):
    @njit(error_model="numpy")
    def loop(topo, body, g, Q, V, W, out, n):
        for k in range(n):
            aba(topo, body, g, Q[k % 64], V[k % 64], V[(k + 1) % 64], W, out)
    return loop


# ------------------------------------------------------------------ the paper arm's loop

def paper_loop():
    """The CTC closed loop of the paper arm without the simulator's log and checks:
    controller step (model on the closed form) then one RK4 step, n times."""
    from spacearm.controllers.base import ControllerArrays
    from spacearm.controllers.ctc import ctc_step
    from spacearm.models.backends import closed_form as cf
    from spacearm.scenarios import load_scenario

    @njit(error_model="numpy", forceinline=True)    # as the kernels (_jit.shared)
    def loop(c, p, mw, x, dist, R, n, dt):
        model = cf.ClosedFixedModel(cf.NO_TOPOLOGY, p, mw)
        plant = cf.ClosedFixedPlant(cf.NO_TOPOLOGY, p, p)
        tau = np.zeros(2)
        for k in range(n):
            ctc_step(c, model, k * dt, x, R[k % R.shape[0]], tau)
            cf.fixed_step(plant, x, k * dt, dt, tau, dist)
        return x[0]

    from spacearm.scenarios import run

    sc = load_scenario("paper-1khz")
    ctrl = sc.controller("ctc")
    m = ctrl.model
    r = run(sc, ctrl, trajectory="sine", t_final=1.0)
    R = np.ascontiguousarray(np.hstack([r.q_ref, r.qd_ref, r.qdd_ref]))
    c = ControllerArrays(ctrl.params_vector(), ctrl.initial_state(), np.zeros(ctrl.work_size()),
                         np.zeros(len(ctrl.log_names())))
    args = (c, m.two_link.vector, np.zeros(m.model_work_size()),
            np.concatenate([r.q[0], r.qd[0]]), sc.disturbance.vector(2), R)
    n = 200_000
    per_step = _best(lambda: loop(*args[:3], args[3].copy(), *args[4:], n, 1e-3)) / n
    asm = loop.inspect_asm(loop.signatures[0])
    paper_loop.asm = asm
    return per_step, hot_loop_instructions(asm)


def hot_loop_instructions(asm: str) -> dict:
    """Instructions of the hot loop of a function's assembly: the longest span from a
    label to a backward jump to it, without its basic blocks that call out (the
    cold fallbacks: glibc's sin and cos beyond sincos's range, errors).  Both sides
    of a well-predicted branch are counted (sincos with and without reduction), so
    this bounds from above what one iteration executes."""
    lines = [ln.strip() for ln in asm.splitlines()]
    labels = {ln[:-1]: i for i, ln in enumerate(lines) if re.match(r"^\.?L\w+:$", ln)}
    span = (0, 0)
    for i, ln in enumerate(lines):
        m = re.match(r"^j\w+\s+(\.?L\w+)$", ln)
        if m and m.group(1) in labels and labels[m.group(1)] < i:
            if i - labels[m.group(1)] > span[1] - span[0]:
                span = (labels[m.group(1)], i)
    blocks, cur = [], []
    for ln in lines[span[0]:span[1] + 1]:
        if re.match(r"^\.?L\w+:$", ln):
            blocks.append(cur)
            cur = []
        elif ln and not ln.startswith((".", "#")):
            cur.append(ln)
    blocks.append(cur)
    hot = [b for b in blocks if not any(ln.startswith("call") for ln in b)]
    kinds = Counter()
    for ln in (ln for b in hot for ln in b):
        op = ln.split()[0]
        if re.match(r"v?(add|sub)[sp]d", op):
            kinds["fp add/sub"] += 1
        elif re.match(r"v?mul[sp]d", op):
            kinds["fp mul"] += 1
        elif re.match(r"v?div[sp]d", op):
            kinds["fp div"] += 1
        elif re.match(r"vfn?m(add|sub)", op):
            kinds["fp fma"] += 1
        elif op.startswith("j"):
            kinds["branch"] += 1
        elif re.match(r"v?mov", op):
            kinds["move/load/store"] += 1
        else:
            kinds["other"] += 1
    return {"instructions": sum(len(b) for b in hot), "cold blocks left out":
            len(blocks) - len(hot), **kinds}


_STATIC_ABA = """
import re, sys, numpy as np
from collections import Counter
from spacearm.models import spatial as sp
from spacearm.models.robot import Robot
robot = Robot.packaged("servicer_7dof", base=sys.argv[1])
topo = robot.tree.topo
q = np.zeros(robot.nq)
if robot.base == "free":
    q[6] = 1.0
sp.aba(topo, robot.tree.body, np.zeros(3), q, np.zeros(robot.nv), np.zeros(robot.nv),
       sp.make_workspace(topo.shape[0]), np.zeros(robot.nv))
ops = Counter()
for ln in sp.aba.inspect_asm(sp.aba.signatures[0]).splitlines():
    m = re.match(r"\\s*v?(add|sub|mul|div|sqrt)(s|p)d\\s", ln)
    if m:
        ops[m.group(1)] += 1 if m.group(2) == "s" else (
            8 if "zmm" in ln else 4 if "ymm" in ln else 2)
        ops["instructions"] += 1
print(dict(ops))
"""


def aba_static(base: str) -> dict:
    """FP arithmetic in the compiled ABA's machine code (a fresh compile in a child
    with an empty numba cache: cached code cannot be inspected): per operation, the
    lanes of each instruction summed (a packed ymm op counts 4)."""
    import ast as _ast
    import os
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run([sys.executable, "-c", _STATIC_ABA, base], capture_output=True,
                             text=True, env={**os.environ, "NUMBA_CACHE_DIR": d}, check=True)
    return _ast.literal_eval(out.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------ critical path

def critical_path(fn, ready: dict, src: str | None = None) -> dict:
    """The earliest time [cycles] each assigned name of a straight-line function is
    ready, given its inputs' times (``ready``) and :data:`LATENCY`: Python's
    evaluation order (left to right), ``x**2`` one product, a negation free, a
    subscript of ``p`` a load."""
    src = textwrap.dedent(src if src is not None else inspect.getsource(fn))
    tree = ast.parse(src).body[0]
    t = dict(ready)

    def at(e):
        if isinstance(e, ast.Constant):
            return 0
        if isinstance(e, ast.Name):
            return t.get(e.id, 0)
        if isinstance(e, ast.Subscript):
            return LATENCY["load"]
        if isinstance(e, ast.UnaryOp):
            return at(e.operand)
        if isinstance(e, ast.BinOp):
            a, b = at(e.left), at(e.right)
            if isinstance(e.op, ast.Pow):
                return a + LATENCY["mul"]
            kind = {ast.Add: "add", ast.Sub: "add", ast.Mult: "mul", ast.Div: "div"}[type(e.op)]
            return max(a, b) + LATENCY[kind]
        if isinstance(e, ast.Tuple):
            return max(at(x) for x in e.elts)
        if isinstance(e, ast.Call):
            return max([at(x) for x in e.args] + [0])
        raise ValueError(f"critical_path: {ast.dump(e)}")

    outs = {}
    for st in tree.body:
        if isinstance(st, ast.Assign):
            v = at(st.value)
            for tgt in st.targets:
                for name in (tgt.elts if isinstance(tgt, ast.Tuple) else [tgt]):
                    if isinstance(name, ast.Name):
                        t[name.id] = v
        elif isinstance(st, ast.Return):
            vals = st.value.elts if isinstance(st.value, ast.Tuple) else [st.value]
            outs = {f"out{i}": at(x) for i, x in enumerate(vals)}
    return {**t, **outs}


def stage_path() -> dict:
    """Cycles of one RK4 stage's dependent chain of the paper arm (default backend):
    from the previous stage's acceleration to this one's, through the rate
    (w + h a) and through the angle (sincos_shift of h (w + h a))."""
    from spacearm import _fastmath
    from spacearm.models import _generated as gen

    acc = gen.fb_accel_sc.py_func
    lat = LATENCY
    # the rate: qd = w + h a (a mul, an add); the angle's offset d = h (w + h a)
    qd = lat["mul"] + lat["add"]
    d = qd + lat["mul"]
    # sincos_shift: its straight-line part after the branch, then s cd + c sd
    src = inspect.getsource(_fastmath.sincos_shift.py_func)
    body = textwrap.dedent(src.split("return sincos(x + d)\n")[1])
    shift = critical_path_src("def f(d, s, c):\n" + textwrap.indent(body, "    "),
                              {"d": d, "s": 0, "c": 0})
    angle = shift["out0"]
    via_rate = critical_path(acc, {"s1": 0, "c1": 0, "s2": 0, "c2": 0, "qd1": qd, "qd2": qd})
    via_angle = critical_path(acc, {"s1": angle, "c1": angle, "s2": angle, "c2": angle,
                                    "qd1": 0, "qd2": 0})
    both = critical_path(acc, {"s1": angle, "c1": angle, "s2": angle, "c2": angle,
                               "qd1": qd, "qd2": qd})
    return {"rate_path": max(via_rate["out0"], via_rate["out1"]),
            "angle_path": max(via_angle["out0"], via_angle["out1"]),
            "stage": max(both["out0"], both["out1"]), "shift": angle}


def critical_path_src(src: str, ready: dict) -> dict:
    """:func:`critical_path` of a function given as source text."""
    return critical_path(None, ready, src)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.parse_args()
    mc = machine()
    ghz = (mc["mhz"] or 0) / 1e3
    print(f"machine: {mc['model']} (family {mc['family']}), {mc['cores']} cores, "
          f"{mc['mhz']} MHz, {mc['doubles_per_vector']} doubles per vector, FMA {mc['fma']}, "
          f"hypervisor {mc['hypervisor']}")
    fr = flop_rates()
    print(f"measured double-precision rate (mul + add, no FMA: numba compiles without "
          f"fastmath): dependent chain {fr['chain']:.2f} GFLOP/s, 8 independent chains "
          f"{fr['chains8']:.2f}, vectorised {fr['vector']:.2f} GFLOP/s")
    if ghz:
        print(f"  at {ghz:.2f} GHz: the chain is {2 / fr['chain'] * ghz:.1f} cycles per mul+add "
              f"(latency), the 8 chains {fr['chains8'] / ghz:.2f} flops/cycle, the vector loop "
              f"{fr['vector'] / ghz:.2f} flops/cycle; the nominal peak with FMA is "
              f"{2 * 2 * mc['doubles_per_vector']} flops/cycle "
              f"({2 * 2 * mc['doubles_per_vector'] * ghz:.0f} GFLOP/s per core), without FMA "
              f"{2 * mc['doubles_per_vector']} (two FP pipes busy)")
    for base in ("free", "fixed"):
        counts, nv = aba_counts(base)
        flops = counts["add"] + counts["mul"] + counts["div"] + counts["sqrt"]
        t = aba_time(base)
        print(f"ABA, servicer_7dof {base} base (nv {nv}): {counts['mul']} mul, {counts['add']} "
              f"add/sub, {counts['div']} div, {counts['sqrt']} sqrt = {flops} flops "
              f"(+ {counts['sin/cos']} sin/cos, {counts['neg']} negations, "
              f"{counts['compare/abs']} compares); {t * 1e6:.3f} us per call = "
              f"{flops / t / 1e9:.2f} GFLOP/s")
        st = aba_static(base)
        lanes = ", ".join(f"{k} {v}" for k, v in st.items() if k != "instructions")
        print(f"  the compiled ABA's code holds {st['instructions']} FP arithmetic "
              f"instructions, {sum(v for k, v in st.items() if k != 'instructions')} "
              f"lane-operations ({lanes}): each runs "
              f"0-{len(_tree_bodies(base))} times per call (the passes loop over the bodies; "
              f"a body takes the branch of its joint type): the dynamic count is "
              f"{flops / sum(v for k, v in st.items() if k != 'instructions'):.1f}x the static")
        print(f"  floor at the measured rates: {flops / fr['vector'] / 1e3:.3f} us vectorised, "
              f"{flops / fr['chains8'] / 1e3:.3f} us scalar (independent work), "
              f"{flops / fr['chain'] / 1e3:.3f} us as one dependent chain")
    per_step, ins = paper_loop()
    print(f"paper arm, CTC closed loop (controller + RK4, no log): {per_step * 1e9:.1f} ns per "
          f"step; hot loop {ins['instructions']} instructions: "
          + ", ".join(f"{k} {v}" for k, v in ins.items() if k != "instructions"))
    # the clock the cores run at is not exposed (a VM; the TSC says 2.6 GHz): the
    # measured mul+add chain, at the assumed latencies, calibrates a cycle
    ns_cycle = 2.0 / fr["chain"] / (LATENCY["mul"] + LATENCY["add"])
    print(f"  one cycle ~ {ns_cycle:.3f} ns ({1 / ns_cycle:.2f} GHz: the measured mul+add "
          f"chain at {LATENCY['mul']} + {LATENCY['add']} cycles); a step "
          f"~{per_step * 1e9 / ns_cycle:.0f} cycles, at most "
          f"{ins['instructions'] / (per_step * 1e9 / ns_cycle):.1f} instructions per cycle")
    sp = stage_path()
    print(f"one RK4 stage's critical path (latencies {LATENCY}): through the rate "
          f"{sp['rate_path']} cycles, through the angle {sp['angle_path']} "
          f"(sincos_shift {sp['shift']}), the stage {sp['stage']} cycles = "
          f"{sp['stage'] * ns_cycle:.1f} ns; four stages {4 * sp['stage'] * ns_cycle:.1f} ns "
          f"of the step's {per_step * 1e9:.1f} ns")


if __name__ == "__main__":
    main()
