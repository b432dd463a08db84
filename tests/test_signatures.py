"""No compiled function takes more than eight parameters.

A compiled function that threads a dozen arrays and offsets is a bundle
waiting to be named (issue 18): the kernel passes NamedTuples of arrays, the
tree algorithms keep Pinocchio's ``(topo, body, gravity, q, v, ..., W, out)``
and the composite ones take what belongs together as one tuple (the state
``(q, v)``, the stage torques ``taus``, the desired motion ``(a, vr)``, the
workspace ``(W, scratch)``, a ``(row, column)`` address, an axis).  This test
walks the package's source with ``ast`` and fails on any compiled function
with more than :data:`LIMIT` parameters that :data:`ALLOWED` does not list
with its reason.

Compiled code, as ``tests/test_layouts.py`` finds it: functions decorated
with ``jit``/``njit``/``overload``/``register_jitable`` (any decorator whose
name says so), functions named ``*_py`` (compiled by ``_jit.shared``), and
functions nested in a function that compiles them (a factory that calls
``jit``/``shared``/``njit`` on its closures, or an ``overload``'s
implementation).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "spacearm"
LIMIT = 8
COMPILES = ("jit", "njit", "shared", "overload", "vectorize", "register_jitable")

# "path/inside/spacearm.py:function" -> why it takes more than LIMIT parameters.
# Empty today: add an entry only with a reason a reader accepts.
ALLOWED: dict[str, str] = {}


def _named(node) -> str:
    return ast.unparse(node).split("(")[0].split(".")[-1]


def _compiling_decorator(fn) -> bool:
    return any(name in _named(d) for d in fn.decorator_list for name in COMPILES)


def _compiles_nested(fn) -> bool:
    """The function compiles what it defines: it is compiled itself (an
    overload), or it calls jit/shared/njit on its closures."""
    if _compiling_decorator(fn):
        return True
    return any(isinstance(n, ast.Call) and _named(n.func) in COMPILES for n in ast.walk(fn))


def n_params(fn) -> int:
    a = fn.args
    return (len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (1 if a.vararg else 0)
            + (1 if a.kwarg else 0))


def compiled_functions(source: str) -> list[tuple[str, int, int]]:
    """(name, line, parameters) of every compiled function of a module."""
    found: list[tuple[str, int, int]] = []

    def visit(node, compiling_parent: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                compiled = (_compiling_decorator(child) or child.name.endswith("_py")
                            or compiling_parent)
                if compiled:
                    found.append((child.name, child.lineno, n_params(child)))
                visit(child, compiled or _compiles_nested(child))
            else:
                visit(child, compiling_parent)

    visit(ast.parse(source), False)
    return found


def too_long(root: Path = SRC) -> dict[str, tuple[int, int]]:
    """"path:function" -> (line, parameters) of the compiled functions over LIMIT."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        if path.name == "_generated.py":   # written by the sympy derivation
            continue
        for name, line, n in compiled_functions(path.read_text()):
            if n > LIMIT:
                out[f"{path.relative_to(root).as_posix()}:{name}"] = (line, n)
    return out


def test_the_scanner_finds_compiled_functions_and_counts_their_parameters():
    code = '''
from numba import njit
from numba.extending import overload, register_jitable
from spacearm._jit import jit

@jit(nrt=False, forceinline=False)
def algorithm(a, b, c, d, e, f, g, h, i):
    pass

@njit
def short(a, b):
    pass

@register_jitable
def helper(a, b, c, d, e, f, g, h, i, j):
    pass

@overload(short)
def _short(a, b):
    def impl(a, b, c, d, e, f, g, h, i):
        pass
    return impl

def factory():
    def loop(a, b, c, d, e, f, g, h, i, *rest):
        pass
    return jit(loop)

def _sense_py(a, b, c, d, e, f, g, h, i):
    pass

def python_side(a, b, c, d, e, f, g, h, i, j, k):
    pass
'''
    found = {name: n for name, _, n in compiled_functions(code)}
    assert found == {"algorithm": 9, "short": 2, "helper": 10, "_short": 2, "impl": 9,
                     "loop": 10, "_sense_py": 9}


def test_no_compiled_function_takes_more_than_eight_parameters():
    over = {k: v for k, v in too_long().items() if k not in ALLOWED}
    assert not over, f"compiled functions with more than {LIMIT} parameters: " + "; ".join(
        f"{k} (line {line}): {n}" for k, (line, n) in sorted(over.items()))


def test_the_allow_list_names_only_long_functions_with_a_reason():
    long = too_long()
    for key, reason in ALLOWED.items():
        assert key in long, f"{key}: allowed but not over {LIMIT} parameters (drop it)"
        assert len(reason.split()) >= 5, f"{key}: give the reason in a sentence"


def test_the_package_has_compiled_functions_to_check():
    # the walk reaches the tree algorithms, the kernel and the controllers
    names = {name for path in SRC.rglob("*.py") if path.name != "_generated.py"
             for name, _, _ in compiled_functions(path.read_text())}
    assert {"rnea", "crba", "aba", "rk4_step", "model_torque", "control_period",
            "coupled_rk4_step", "ctc_step"} <= names
