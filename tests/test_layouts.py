"""Every packed vector is read by name: no bare offsets in compiled code.

``spacearm.layout`` promises that no compiled function indexes a packed vector
(parameters, states, scratch, workspaces, the environments' rows) by a bare
number.  This test walks the source of every module that compiles code and
fails on any subscript whose index is an integer literal (``x[3]``, ``x[-1]``,
``out[b, 0]``) or an UPPER_CASE constant plus or minus a literal
(``cp[P_BOX + 8]``): the field, or the component of a field, must have a name
(``cp[P_W_MAX]``, ``W[i, W_V + ANG + Z]``).  A slice's lower bound 0 is
allowed (``y[0:n]`` reads as ``y[:n]``), and so is ``shape[k]``.

Compiled code: functions decorated with ``jit``/``njit``/``overload``,
functions named ``*_py`` (compiled by ``_jit.shared``), and functions nested
in a function that compiles them (calls ``jit``/``shared``/``njit``, or is an
``overload``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from spacearm.layout import Layout

SRC = Path(__file__).resolve().parents[1] / "src" / "spacearm"
COMPILES = ("jit", "njit", "shared", "overload", "vectorize")


def _int(node) -> bool:
    if isinstance(node, ast.Constant):
        return isinstance(node.value, int) and not isinstance(node.value, bool)
    return isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub) and _int(node.operand)


def _upper(node) -> bool:
    return isinstance(node, ast.Name) and node.id.isupper() and len(node.id) > 1


def bare(node) -> bool:
    """An integer literal, or UPPER_CASE +/- a literal."""
    if _int(node):
        return True
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
        return (_upper(node.left) and _int(node.right)) or (_int(node.left) and _upper(node.right))
    return False


def _named(node) -> str:
    return ast.unparse(node).split("(")[0].split(".")[-1]


def _decorated(fn) -> bool:
    return any(_named(d) in COMPILES for d in fn.decorator_list)


def _compiles_nested(fn) -> bool:
    """The function compiles what it defines: an overload, or a factory that
    calls jit/shared on its closures."""
    if _decorated(fn):
        return True
    return any(isinstance(n, ast.Call) and _named(n.func) in COMPILES for n in ast.walk(fn))


def offsets(source: str) -> list[tuple[int, str]]:
    """(line, subscript) of every bare offset in the compiled code of a module."""
    tree = ast.parse(source)
    hits: set[tuple[int, str]] = set()

    def scan(fn) -> None:
        for sub in ast.walk(fn):
            if not isinstance(sub, ast.Subscript):
                continue
            if isinstance(sub.value, ast.Attribute) and sub.value.attr == "shape":
                continue
            parts = sub.slice.elts if isinstance(sub.slice, ast.Tuple) else [sub.slice]
            for p in parts:
                if isinstance(p, ast.Slice):
                    bounds = [b for b in (p.lower, p.upper, p.step) if b is not None]
                    if isinstance(p.lower, ast.Constant) and p.lower.value == 0:
                        bounds.remove(p.lower)
                    found = any(bare(b) for b in bounds)
                else:
                    found = bare(p)
                if found:
                    hits.add((sub.lineno, ast.unparse(sub)))
                    break

    def visit(node, compiling_parent: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if _decorated(child) or child.name.endswith("_py") or compiling_parent:
                    scan(child)
                else:
                    visit(child, _compiles_nested(child))
            elif not isinstance(child, ast.ClassDef):
                visit(child, compiling_parent)

    visit(tree, False)
    return sorted(hits)


def compiled_modules() -> list[Path]:
    out = []
    for path in sorted(SRC.rglob("*.py")):
        text = path.read_text()
        if path.name == "_generated.py":   # written by the sympy derivation
            continue
        if "from spacearm._jit import" in text or "import numba" in text or "from numba" in text:
            out.append(path)
    return out


def test_the_scanner_finds_bare_offsets_and_passes_named_ones():
    code = '''
from spacearm._jit import jit

@jit
def f(cp, x, W, out):
    a = cp[P_BOX + 8]
    b = x[3]
    c = out[b, 0]
    d = W[i, W_IA + 4]
    e = x[-1]
    f = x[2:5]
    ok1 = cp[P_W_MAX] + W[i, W_V + ANG + Z] + x[0:n] + x.shape[0] + x[i + 1]

def factory():
    def loop(v):
        return v[7]
    return jit(loop)

def python_helper(names):
    return names[-1]
'''
    found = [text for _, text in offsets(code)]
    assert found == ["cp[P_BOX + 8]", "x[3]", "out[b, 0]", "W[i, W_IA + 4]", "x[-1]",
                     "x[2:5]", "v[7]"]


def test_the_compiled_modules_are_found():
    names = {p.relative_to(SRC).as_posix() for p in compiled_modules()}
    assert {"simulation/kernel.py", "models/spatial.py", "models/planar.py",
            "models/backends/closed_form.py", "models/backends/tree.py", "controllers/nsmctc.py",
            "envs/capture.py", "envs/_batch.py"} <= names


@pytest.mark.parametrize("path", compiled_modules(), ids=lambda p: p.relative_to(SRC).as_posix())
def test_no_bare_offsets_in_compiled_code(path):
    hits = offsets(path.read_text())
    assert not hits, f"{path.relative_to(SRC)}: bare offsets " + "; ".join(
        f"line {line}: {text}" for line, text in hits)


def test_a_layout_packs_and_reads_back_by_name():
    L = Layout("demo", head=(("a", 1), ("b", 3)), joint=("kp", "kd"), arrays=(("w", 2),))
    v = L.pack(2, a=1.0, b=(2.0, 3.0, 4.0), kp=(5.0, 6.0), kd=7.0, w=(8, 9, 10, 11))
    assert v.tolist() == [1, 2, 3, 4, 5, 6, 7, 7, 8, 9, 10, 11]
    head, A, B, KP, KD, W = L.constants()
    assert (head, A, B, KP, KD, W) == (4, 0, 1, 0, 1, 2)
    assert L.get(v, "kd", 2).tolist() == [7, 7]
    assert v[head + KP * 2 + 1] == 6.0
