"""spacearm._jit.Linked: compiled functions called through a slot, not linked in.

The tree backends' plant step and model torque are compiled once and called
by every kernel through a process-wide symbol (issue 24, compile time); a
call before the slot is filled must raise, not crash, and a call with other
types must fail to compile, naming the function.
"""

import numpy as np
import pytest
from numba import njit, types
from numba.core.errors import TypingError

from spacearm._jit import Linked, jit, linked_call

F1 = types.Array(types.float64, 1, "C")


@jit(nrt=False)
def _fill(a, x):
    for i in range(a.shape[0]):
        a[i] = x * (i + 1)


def test_a_linked_call_runs_the_function():
    linked = Linked(_fill, (F1, types.float64), "test.fill_runs")
    call = linked_call(linked)

    @njit
    def caller(a):
        call(a, 2.5)
        return a.sum()

    a = np.zeros(4)
    assert caller(a) == 2.5 * (1 + 2 + 3 + 4)
    np.testing.assert_array_equal(a, [2.5, 5.0, 7.5, 10.0])


def test_an_empty_slot_raises_instead_of_crashing():
    linked = Linked(_fill, (F1, types.float64), "test.fill_empty")
    call = linked_call(linked)

    @njit
    def caller(a):
        call(a, 1.0)

    caller(np.zeros(2))            # typing filled the slot
    linked._default()              # as in a process that loaded `caller` from the cache
    linked._filled = False         # without preparing the slot
    with pytest.raises(RuntimeError, match="unresolved symbol"):
        caller(np.zeros(2))
    linked.ready()
    a = np.zeros(2)
    caller(a)
    np.testing.assert_array_equal(a, [1.0, 2.0])


def test_other_types_fail_to_compile_naming_the_function():
    linked = Linked(_fill, (F1, types.float64), "test.fill_types")
    call = linked_call(linked)

    @njit
    def caller(a):
        call(a[::2], 1.0)          # a strided view: not the compiled signature

    with pytest.raises(TypingError, match="spacearm.linked.test.fill_types"):
        caller(np.zeros(4))


# ---------------------------------------------------- compiled in a forked copy

SEEN = r"""
from numba.core import event as ev

compiled = []

class Seen(ev.Listener):
    def on_start(self, e):
        compiled.append(e.data["dispatcher"].py_func.__name__)
    def on_end(self, e):
        pass
"""   # the compile events a script sees (its own, not its copies')

FRESH = r"""
import json, os, sys
from numba import njit, types
from numba.core import event as ev
from spacearm._jit import Linked, jit, linked_call
from spacearm.output import fork_child

F1 = types.Array(types.float64, 1, "C")

@jit(nrt=False)
def scale(a, x):
    for i in range(a.shape[0]):
        a[i] = a[i] * x + 1.0

linked = Linked(scale, (F1, types.float64), "test.forked_scale")
call = linked_call(linked)
""" + SEEN + r"""
with ev.install_listener("numba:compile", Seen()):
    loaded = linked.load()                 # from the disk cache only
    started = (not loaded) and linked.start(fork_child)
    pending = linked.pending

    @jit(nrt=False)
    def caller(a):                         # typed while the copy compiles `scale`
        call(a, 3.0)
        return a[0] + a[1] + a[2] + a[3]

    from spacearm._jit import load_cached
    if not load_cached(caller, (F1,)):
        caller.compile((F1,))
    linked.ready()                         # waits for the copy, loads its work
import numpy as np
a = np.arange(4.0)
print(json.dumps({"loaded": loaded, "started": started, "pending": pending,
                  "compiled": compiled, "sum": caller(a), "a": a.tolist(),
                  "pending_after": linked.pending}))
"""


def _fresh(cache, code=FRESH):
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache / "numba")}
    script = cache / "fresh_linked.py"   # a file: numba caches no function of `-c`
    script.write_text(code)
    out = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                         text=True, timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="fork: Linux")
def test_a_slot_compiled_in_a_forked_copy_is_loaded_then_hits_the_cache(tmp_path):
    first = _fresh(tmp_path)
    # a cold cache: the copy compiled `scale`, this process only the caller
    assert (first["loaded"], first["started"], first["pending"]) == (False, True, True)
    assert "scale" not in first["compiled"] and "caller" in first["compiled"]
    assert not first["pending_after"]
    np.testing.assert_array_equal(first["a"], [1.0, 4.0, 7.0, 10.0])   # a * 3 + 1
    assert first["sum"] == 22.0
    # a new process: both from the cache, no copy, nothing compiled
    second = _fresh(tmp_path)
    assert (second["loaded"], second["started"]) == (True, False)
    assert second["compiled"] == []
    assert second["a"] == first["a"]


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="fork: Linux")
def test_an_interrupted_wait_ends_the_copy():
    """Ctrl-C while waiting for the copy (which ignores SIGINT, as every
    forked copy does): the copy is ended and reaped, and the interrupt goes on."""
    import os
    import signal
    import threading
    import time

    from spacearm import _jit
    from spacearm.output import fork_child

    linked = Linked(_fill, (F1, types.float64), "test.fill_interrupted")
    child = fork_child(lambda: time.sleep(60))   # a compile that takes long
    _jit._AWAY[(linked.fn, linked.argtypes)] = child
    assert linked.pending
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            linked.ready()
    finally:
        timer.cancel()
    assert child.poll() == -signal.SIGKILL
    assert not linked.pending and not linked._filled


def test_numbas_inlining_is_tuned_and_computes_the_same(tmp_path):
    """spacearm._numba_tune (one memo per inlined copy, shared source
    locations): applied on the numba versions it was checked against; a
    function built of inlined helpers gives the same bits as with numba's
    own copies (SPACEARM_NUMBA_TUNE=0, a new process)."""
    import json
    import os
    import subprocess
    import sys

    import numba

    from spacearm import _numba_tune

    assert _numba_tune.applied() == numba.__version__.startswith(_numba_tune.CHECKED)
    code = r"""
import json, math, numpy as np
from spacearm import _numba_tune
from spacearm._fastmath import tanh_array
x = np.linspace(-25.0, 25.0, 2001); out = np.empty_like(x)
tanh_array(x, out)
print(json.dumps({"applied": _numba_tune.applied(), "bits": out.view(np.int64).tolist()}))
"""
    res = {}
    for flag in ("1", "0"):
        env = {**os.environ, "SPACEARM_NUMBA_TUNE": flag, "NUMBA_DISABLE_JIT": "0",
               "NUMBA_CACHE_DIR": str(tmp_path / f"numba-{flag}")}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=300, check=True)
        res[flag] = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["0"]["applied"] is False
    assert res["1"]["applied"] == _numba_tune.applied()
    assert res["1"]["bits"] == res["0"]["bits"]
    import math
    got = np.array(res["1"]["bits"], dtype=np.int64).view(np.float64)
    ref = np.tanh(np.linspace(-25.0, 25.0, 2001))
    assert np.max(np.abs(got - ref)) <= 4 * np.spacing(1.0)
    assert math.copysign(1.0, got[0]) == -1.0



CHOSEN = r"""
import json
from numba import types
from numba.core import event as ev
from spacearm._jit import chosen_call, compile_away, compiling_away, jit, load_cached
from spacearm.output import fork_child

F1 = types.Array(types.float64, 1, "C")

@jit(nrt=False)
def step(a, x):
    for i in range(a.shape[0]):
        a[i] = a[i] * x - 2.0

call = chosen_call(lambda a, x: step, 2, 0)
""" + SEEN + r"""
@jit(nrt=False)
def caller(a):
    call(a, 0.5)

with ev.install_listener("numba:compile", Seen()):
    cached = load_cached(step, (F1, types.float64))
    away = (not cached) and compile_away(step, (F1, types.float64), fork_child)
    pending = compiling_away(step, (F1, types.float64))
    if not load_cached(caller, (F1,)):
        caller.compile((F1,))         # typed without waiting; the copy's work linked in
import numpy as np
a = np.arange(3.0)
caller(a)
print(json.dumps({"cached": cached, "away": away, "pending": pending, "compiled": compiled,
                  "after": compiling_away(step, (F1, types.float64)), "a": a.tolist()}))
"""


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="fork: Linux")
def test_a_chosen_call_of_a_function_compiled_away_waits_only_when_lowered(tmp_path):
    """kernel.compiled_kernel compiles the controller's step in a forked copy:
    the kernel's typing of the call does not wait, its lowering loads the
    copy's work from the cache (this process never compiles it); a new
    process loads both."""
    first = _fresh(tmp_path, CHOSEN)
    assert (first["cached"], first["away"], first["pending"], first["after"]) == (
        False, True, True, False)
    assert "step" not in first["compiled"] and "caller" in first["compiled"]
    np.testing.assert_array_equal(first["a"], [-2.0, -1.5, -1.0])   # a * 0.5 - 2
    second = _fresh(tmp_path, CHOSEN)
    assert (second["cached"], second["away"], second["compiled"]) == (True, False, [])
    assert second["a"] == first["a"]


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="fork: Linux")
def test_running_elsewhere_counts_a_busy_process():
    """The count compile_jobs decides by: a process spinning beside this one
    is counted (it is runnable at every sample)."""
    import subprocess
    import sys

    from spacearm.simulation import kernel

    quiet = kernel.running_elsewhere()
    spin = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        import time
        time.sleep(0.3)
        busy = kernel.running_elsewhere()
    finally:
        spin.kill()
        spin.wait()
    assert busy >= 1 and busy >= quiet


def test_compile_jobs_uses_a_second_process_only_on_a_free_core(monkeypatch):
    import os

    from spacearm.simulation import kernel

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.delenv("SPACEARM_COMPILE_JOBS", raising=False)
    monkeypatch.setattr(kernel, "running_elsewhere", lambda: 0)
    assert kernel.compile_jobs() == 2
    monkeypatch.setattr(kernel, "running_elsewhere", lambda: 1)      # another job on a core
    assert kernel.compile_jobs() == 1
    monkeypatch.setenv("SPACEARM_COMPILE_JOBS", "2")                 # asked for: given
    assert kernel.compile_jobs() == 2
    monkeypatch.setenv("SPACEARM_COMPILE_JOBS", "1")
    monkeypatch.setattr(kernel, "running_elsewhere", lambda: 0)
    assert kernel.compile_jobs() == 1
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    monkeypatch.setenv("SPACEARM_COMPILE_JOBS", "2")
    assert kernel.compile_jobs() == 1


# ------------------------------------------- several compiled in turn in one copy

TURNS = r"""
import json, time
from numba import types
from numba.core import event as ev
from spacearm import _jit
from spacearm.output import fork_child

F1 = types.Array(types.float64, 1, "C")

@_jit.jit(nrt=False)
def first(a):
    for i in range(a.shape[0]):
        a[i] = a[i] * 2.0

@_jit.jit(nrt=False)
def second(a):
    for i in range(a.shape[0]):
        a[i] = a[i] + 5.0

""" + SEEN + r"""
with ev.install_listener("numba:compile", Seen()):
    started = _jit.compile_away_in_turn([(first, (F1,)), (second, (F1,))], fork_child)
    again = _jit.compile_away_in_turn([(first, (F1,))], fork_child)   # compiling already
    time.sleep(0.5)                      # the copy claims `first` (a waiting one is taken back)
    _jit.join_away(first, (F1,))         # waits for `first` only, then loads it
    first.compile((F1,))
    time.sleep(3.0)                      # the copy goes on to `second`, then ends
    _jit.join_away(second, (F1,))
    second.compile((F1,))
import numpy as np
a = np.arange(3.0)
first(a)
second(a)
print(json.dumps({"started": started, "again": again, "compiled": compiled,
                  "a": a.tolist(), "left": _jit.any_away()}))
"""


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="fork: Linux")
def test_a_copy_compiles_several_in_turn_and_each_is_awaited_alone(tmp_path):
    """kernel._prefetch: one forked copy compiles the kernels a scenario's
    other laws need, in turn; this process waits for the one it needs and
    loads it from the cache (never compiling either)."""
    out = _fresh(tmp_path, TURNS)
    assert (out["started"], out["again"], out["left"]) == (True, False, False)
    assert out["compiled"] == []
    assert out["a"] == [5.0, 7.0, 9.0]   # a * 2 + 5


def test_a_function_the_copy_has_not_started_is_taken_back():
    """The state machine of compile_away_in_turn with a copy that never gets
    to work: this process takes back what is still waiting, and the copy
    would skip it (its claim fails)."""
    from spacearm import _jit

    class Idle:   # a forked copy that has not started its first compile
        def poll(self):
            return None

    @_jit.jit(nrt=False)
    def one(a):
        a[0] = 1.0

    @_jit.jit(nrt=False)
    def two(a):
        a[0] = 2.0

    assert _jit.compile_away_in_turn([(one, (F1,)), (two, (F1,))], lambda work: Idle())
    turn = _jit._AWAY[(two, (F1,))]
    assert _jit.compiling_away(one, (F1,)) is False     # waiting: taken back
    assert (one, (F1,)) not in _jit._AWAY
    _jit.join_away(two, (F1,))                          # waiting: taken back, no wait
    assert not _jit.any_away()
    assert not turn._claim(_jit._Turn.COMPILING)        # the copy skips it
    assert bytes(turn.shared[0][:]) == bytes([_jit._Turn.TAKEN] * 2)


def test_an_ended_copy_compiling_in_turn_is_forgotten():
    """A copy that has ended (every kernel compiled, or it failed) leaves no
    entry behind: the process no longer waits for or asks about it."""
    from spacearm import _jit

    class Ended:
        def poll(self):
            return 0

    @_jit.jit(nrt=False)
    def three(a):
        a[0] = 3.0

    assert _jit.compile_away_in_turn([(three, (F1,))], lambda work: Ended())
    assert (three, (F1,)) in _jit._AWAY
    assert not _jit.any_away()
    assert (three, (F1,)) not in _jit._AWAY


PREFETCH = r"""
import json, os, re, sys
from numba.core import event as ev
from spacearm import _jit
from spacearm.scenarios import SCENARIOS, load_scenario, run

text = open(SCENARIOS["paper"]).read()
for law in ("smc", "nsmctc"):   # a scenario comparing PD and CTC only
    text = re.sub(r"\n\[controllers\." + law + r"\].*?(?=\n\[)", "", text, flags=re.S)
path = os.path.join(sys.argv[1], "two-laws.toml")
open(path, "w").write(text)
sc = load_scenario(path)
compiled = []

class Seen(ev.Listener):
    def on_start(self, e):
        compiled.append(e.data["dispatcher"].py_func.__qualname__)
    def on_end(self, e):
        pass

a = run(sc, "pd", t_final=0.05)
away = sorted(k[0].py_func.__qualname__ for k in _jit._AWAY)
with ev.install_listener("numba:compile", Seen()):
    b = run(sc, "ctc", t_final=0.05)
print(json.dumps({"away": away, "compiled": compiled, "tau": b.tau[-1].tolist(),
                  "declared": list(sc.declared_codes())}))
"""


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="fork: Linux")
def test_a_scenarios_other_law_is_compiled_ahead_and_computes_the_same(tmp_path):
    """scenarios.run on a cold cache with a core free: the kernel of the
    scenario's other declared law compiles in a forked copy while this
    process compiles and runs the first; the second run loads it (compiles
    nothing), and computes what a process without the prefetch computes."""
    import json
    import os
    import subprocess
    import sys

    def fresh(tag, **env):
        d = tmp_path / tag
        d.mkdir()
        script = d / "prefetch.py"
        script.write_text(PREFETCH)
        full = {**os.environ, "NUMBA_CACHE_DIR": str(d / "numba"),
                "SPACEARM_COMPILE_JOBS": "2", **env}
        out = subprocess.run([sys.executable, str(script), str(d)], env=full,
                             capture_output=True, text=True, timeout=600, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    on = fresh("on")
    assert len(on["declared"]) == 2
    assert on["away"] == ["_make_kernel.<locals>.make.<locals>.kernel_batch_0_1_0"]
    assert not any("kernel_batch" in name for name in on["compiled"])
    off = fresh("off", SPACEARM_PREFETCH="0")
    assert off["away"] == []
    assert any("kernel_batch" in name for name in off["compiled"])
    assert on["tau"] == off["tau"]
