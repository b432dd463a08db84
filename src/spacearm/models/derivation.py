"""Symbolic derivation of the equations of motion (sympy).

This module is the single source of the dynamics.  ``scripts/derive_dynamics.py``
runs :func:`generate_source` and writes ``spacearm/models/_generated.py``; the
test-suite re-runs the derivation and checks that the committed file is what
the derivation gives, and separately compares the result with sympy's own
``LagrangesMethod`` (an independent route to the same equations).

Model
-----
Planar chain, z-axis out of the plane, gravity ``g`` along ``-y`` (fixed base
only).  Link ``i`` has mass ``m_i``, length ``l_i``, its centre of mass at
``(lc_i, lcy_i)`` in the link frame (x along the link, y perpendicular), and
inertia ``I_i`` about its centre of mass.  ``q1`` is measured from the base
x-axis, ``q2`` relative to link 1.

Free-floating: the base (mass ``m0``, inertia ``I0``) has its centre of mass at
``(x0, y0)`` and attitude ``th0``; joint 1 sits at ``(bx, by)`` in the base
frame.  No gravity.  Generalized coordinates ``(x0, y0, th0, q1, q2)``.

For a chain with kinetic energy ``T = 1/2 qd^T M(q) qd`` and potential ``V(q)``
the Euler-Lagrange equations (paper eq. 1) read ``M qdd + C qd + G = Q`` with
``C_ij = sum_k c_ijk qd_k`` (Christoffel symbols of the first kind) and
``G = dV/dq``: this is the form of paper eq. (2)-(3) and the one for which
``M' - 2C`` is skew-symmetric (Property 1).
"""

from __future__ import annotations

import re

import sympy as sp

# Layout of the plant parameter vector shared by every compiled function.
PARAM_NAMES = (
    "m1", "m2", "l1", "l2", "lc1", "lc2", "lcy1", "lcy2", "I1", "I2", "g",
    "m0", "I0", "bx", "by",
)


def _params():
    return sp.symbols(" ".join(PARAM_NAMES), real=True)


def _rot(a):
    return sp.Matrix([[sp.cos(a), -sp.sin(a)], [sp.sin(a), sp.cos(a)]])


def _bodies(coords, origin, phi0, P):
    """(mass, inertia, com position (2,), absolute angle) of each body."""
    m1, m2, l1, l2, lc1, lc2, lcy1, lcy2, I1, I2, g, m0, I0, bx, by = P
    q1, q2 = coords[-2:]
    a1 = phi0 + q1
    a2 = a1 + q2
    p_j1 = origin
    p_c1 = p_j1 + _rot(a1) * sp.Matrix([lc1, lcy1])
    p_j2 = p_j1 + _rot(a1) * sp.Matrix([l1, 0])
    p_c2 = p_j2 + _rot(a2) * sp.Matrix([lc2, lcy2])
    p_ee = p_j2 + _rot(a2) * sp.Matrix([l2, 0])
    return [(m1, I1, p_c1, a1), (m2, I2, p_c2, a2)], p_ee, (p_j2, a2)


def _mass_matrix(coords, bodies):
    n = len(coords)
    M = sp.zeros(n, n)
    for m, inertia, p, a in bodies:
        Jv = p.jacobian(coords)
        Jw = sp.Matrix([[sp.diff(a, c) for c in coords]])
        M += m * Jv.T * Jv + inertia * Jw.T * Jw
    return M.applyfunc(lambda e: sp.simplify(sp.trigsimp(sp.expand(e))))


def _christoffel(M, coords, speeds):
    n = len(coords)
    C = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = sum(
                sp.Rational(1, 2)
                * (sp.diff(M[i, j], coords[k]) + sp.diff(M[i, k], coords[j])
                   - sp.diff(M[j, k], coords[i]))
                * speeds[k]
                for k in range(n)
            )
    return C.applyfunc(sp.simplify)


def fixed_base():
    """Symbolic fixed-base model: dict of M, C, G, energy, ee, J and symbols."""
    P = _params()
    q1, q2, qd1, qd2 = sp.symbols("q1 q2 qd1 qd2", real=True)
    q = sp.Matrix([q1, q2])
    qd = sp.Matrix([qd1, qd2])
    bodies, p_ee, _ = _bodies((q1, q2), sp.Matrix([0, 0]), 0, P)
    M = _mass_matrix(q, bodies)
    C = _christoffel(M, q, qd)
    g = P[PARAM_NAMES.index("g")]
    V = sum(m * g * p[1] for m, _, p, _ in bodies)
    G = sp.Matrix([sp.simplify(sp.diff(V, c)) for c in q])
    T = sp.simplify((qd.T * M * qd)[0] / 2)
    return dict(P=P, q=q, qd=qd, M=M, C=C, G=G, T=T, V=V, ee=p_ee,
                J=p_ee.jacobian(q), bodies=bodies)


def free_floating():
    """Symbolic free-floating model (base unactuated, no gravity)."""
    P = _params()
    x0, y0, th0, q1, q2 = sp.symbols("x0 y0 th0 q1 q2", real=True)
    speeds = sp.symbols("xd0 yd0 thd0 qd1 qd2", real=True)
    x = sp.Matrix([x0, y0, th0, q1, q2])
    xd = sp.Matrix(speeds)
    m0, I0, bx, by = P[11:]
    mount = sp.Matrix([x0, y0]) + _rot(th0) * sp.Matrix([bx, by])
    links, p_ee, (p_j2, a2) = _bodies((q1, q2), mount, th0, P)
    bodies = [(m0, I0, sp.Matrix([x0, y0]), th0)] + links
    mtot = sum(b[0] for b in bodies)
    com = sum((b[0] * b[2] for b in bodies), sp.zeros(2, 1)) / mtot
    # A point fixed in link 2 at (px, py) in the link-2 frame, measured from
    # joint 2 (used for the capture impact: the debris centre of mass).
    px, py = sp.symbols("px py", real=True)
    p_pt = p_j2 + _rot(a2) * sp.Matrix([px, py])
    M = _mass_matrix(x, bodies)
    C = _christoffel(M, x, xd)
    # Partial derivatives of M with respect to the joints, used to build the
    # generalized inertia matrix and its Christoffel symbols numerically.
    dM1 = M.diff(q1).applyfunc(sp.simplify)
    dM2 = M.diff(q2).applyfunc(sp.simplify)
    T = (xd.T * M * xd)[0] / 2
    return dict(P=P, x=x, xd=xd, M=M, C=C, dM1=dM1, dM2=dM2, T=T, ee=p_ee,
                J=p_ee.jacobian(x), bodies=bodies, com=com.applyfunc(sp.simplify),
                point=p_pt, point_J=p_pt.jacobian(x))


# ---------------------------------------------------------------------------
# Code generation
# ---------------------------------------------------------------------------
_HEADER = '''"""Equations of motion generated by ``scripts/derive_dynamics.py``.

DO NOT EDIT: change ``spacearm/models/derivation.py`` and run
``python scripts/derive_dynamics.py``.  ``tests/test_derivation.py`` checks
that this file is what the derivation produces.

Every function takes the plant parameter vector ``p`` (layout
``PARAM_NAMES``) and writes its result into ``out`` (no allocation).
"""
# ruff: noqa
from math import cos, sin

from spacearm._fastmath import cos as fast_cos, sin as fast_sin
from spacearm._jit import jit

PARAM_NAMES = {names!r}
'''


def _trig_of_coordinates(exprs):
    """Rewrite sin/cos of sums of coordinates as products of sin/cos of each
    coordinate, so that a call evaluates one sin and one cos per coordinate."""
    return [sp.expand_trig(e) for e in exprs]


def _code(e) -> str:
    return sp.pycode(e, fully_qualified_modules=False)


def _body(header: list[str], exprs, targets, P) -> list[str]:
    """Lines of a generated function: ``header``, the parameters it reads from
    ``p``, the common subexpressions of ``exprs``, then ``target = expr``."""
    exprs = _trig_of_coordinates(exprs)
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"))
    used = set().union(*(e.free_symbols for e in exprs)) if exprs else set()
    lines = list(header)
    for s in P:
        if s in used or any(s in r[1].free_symbols for r in repl):
            lines.append(f"    {s} = p[{PARAM_NAMES.index(str(s))}]")
    lines += [f"    {sym} = {_code(e)}" for sym, e in repl]
    lines += [f"    {t} = {_code(e)}" for t, e in zip(targets, reduced)]
    return lines


def _emit(name, args, outputs, P):
    """Emit one numba function writing ``outputs`` (list of (index, expr))."""
    lines = _body(["@jit(nrt=False)", f"def {name}(p, {', '.join(args)}, out):"],
                  [e for _, e in outputs], [f"out[{i}]" for i, _ in outputs], P)
    return "\n".join(lines) + "\n"


def _emit_multi(name, args, groups, P):
    """One function filling several outputs with common subexpressions
    shared (one evaluation of each sin and cos per call)."""
    names = [g for g, _ in groups]
    lines = _body(["@jit(nrt=False)", f"def {name}(p, {', '.join(args)}, {', '.join(names)}):"],
                  [e for _, outs in groups for _, e in outs],
                  [f"{g}[{i}]" for g, outs in groups for i, _ in outs], P)
    return "\n".join(lines) + "\n"


def _emit_accel(name, M, C, G, qd, P, fast=False):
    """Scalar forward dynamics ``qdd = M^-1 (tau - C qd - G)`` of a 2-DOF
    model, returned as a tuple (no arrays: the simulator's innermost call).

    ``fast``: one division, ``1 / det``, which depends on q2 only and so runs
    beside the right-hand side instead of after it (two multiplications end
    the stage's critical path, not two divisions)."""
    tau1, tau2 = sp.symbols("tau1 tau2", real=True)
    r = sp.Matrix([tau1, tau2]) - C * qd - G
    lines = _body(["@jit(nrt=False)", f"def {name}(p, q1, q2, qd1, qd2, tau1, tau2):"],
                  [M[0, 0], M[0, 1], M[1, 1], r[0], r[1]], ["m00", "m01", "m11", "r0", "r1"], P)
    lines.append("    det = m00 * m11 - m01 * m01")
    if fast:
        lines.append("    inv = 1.0 / det")
        lines.append("    return (m11 * r0 - m01 * r1) * inv, (m00 * r1 - m01 * r0) * inv")
    else:
        lines.append("    return (m11 * r0 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det")
    return "\n".join(lines) + "\n"


def _fast(block: str, name: str) -> str:
    """The same generated function, named ``name``, with sin and cos from
    :mod:`spacearm._fastmath` (no libm call; within its MAX_ULP_SINCOS_ANY ulps
    of glibc's) instead of glibc's: the closed form's default backend."""
    block = re.sub(r"\bsin\(", "fast_sin(", re.sub(r"\bcos\(", "fast_cos(", block))
    return re.sub(r"^def \w+\(", f"def {name}(", block, count=1, flags=re.M)


def _of_sincos(block: str, name: str) -> str:
    """The same generated function of the two angles' sines and cosines
    ``s1, c1, s2, c2`` instead of the angles (the RK4 stages get them from the
    step's start by :func:`spacearm._fastmath.sincos_shift`), named ``name``."""
    for k in (1, 2):
        block = block.replace(f"sin(q{k})", f"s{k}").replace(f"cos(q{k})", f"c{k}")
    block = block.replace("(p, q1, q2,", "(p, s1, c1, s2, c2,", 1)
    if re.search(r"\bq[12]\b", block):
        raise ValueError(f"{name}: the angles enter other than by their sin and cos")
    return re.sub(r"^def \w+\(", f"def {name}(", block, count=1, flags=re.M)


def _mat_outputs(A):
    return [(f"{i}, {j}", A[i, j]) for i in range(A.shape[0]) for j in range(A.shape[1])]


def _vec_outputs(v):
    return [(f"{i}", v[i]) for i in range(len(v))]


def generate_source() -> str:
    """Return the text of ``_generated.py``."""
    fb = fixed_base()
    ff = free_floating()
    P = fb["P"]
    blocks = [_HEADER.format(names=PARAM_NAMES)]
    qa = ["q1", "q2"]
    qda = ["qd1", "qd2"]
    terms = _emit_multi("fb_terms", qa + qda, [("M", _mat_outputs(fb["M"])),
                        ("C", _mat_outputs(fb["C"])), ("G", _vec_outputs(fb["G"]))], P)
    blocks.append(terms)
    blocks.append(_emit_accel("fb_accel", fb["M"], fb["C"], fb["G"], fb["qd"], P))
    # the hot pair again without libm (the fixed-base closed form's default;
    # the two above are its glibc backend, spacearm.models.backends.closed_form)
    blocks.append(_fast(terms, "fb_terms_fast"))
    blocks.append(_of_sincos(_emit_accel("fb_accel", fb["M"], fb["C"], fb["G"], fb["qd"], P,
                                         fast=True), "fb_accel_sc"))
    blocks.append(_emit("fb_mass", qa, _mat_outputs(fb["M"]), P))
    blocks.append(_emit("fb_coriolis", qa + qda, _mat_outputs(fb["C"]), P))
    blocks.append(_emit("fb_gravity", qa, _vec_outputs(fb["G"]), P))
    blocks.append(_emit("fb_energy", qa + qda, [("0", fb["T"]), ("1", fb["V"])], P))
    blocks.append(_emit("fb_end_effector", qa, _vec_outputs(fb["ee"]), P))
    blocks.append(_emit("fb_jacobian", qa, _mat_outputs(fb["J"]), P))
    xa = ["x0", "y0", "th0", "q1", "q2"]
    xda = ["xd0", "yd0", "thd0", "qd1", "qd2"]
    blocks.append(_emit_multi("ff_terms", xa + xda, [("M", _mat_outputs(ff["M"])),
                                                     ("C", _mat_outputs(ff["C"]))], P))
    blocks.append(_emit("ff_mass", xa, _mat_outputs(ff["M"]), P))
    blocks.append(_emit("ff_coriolis", xa + xda, _mat_outputs(ff["C"]), P))
    blocks.append(_emit("ff_mass_dq1", xa, _mat_outputs(ff["dM1"]), P))
    blocks.append(_emit("ff_mass_dq2", xa, _mat_outputs(ff["dM2"]), P))
    blocks.append(_emit("ff_end_effector", xa, _vec_outputs(ff["ee"]), P))
    blocks.append(_emit("ff_jacobian", xa, _mat_outputs(ff["J"]), P))
    blocks.append(_emit("ff_com", xa, _vec_outputs(ff["com"]), P))
    blocks.append(_emit("ff_link2_point", xa + ["px", "py"], _vec_outputs(ff["point"]), P))
    blocks.append(_emit("ff_link2_point_jacobian", xa + ["px", "py"],
                        _mat_outputs(ff["point_J"]), P))
    return "\n\n".join(blocks)
