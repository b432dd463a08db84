"""Property-based tests (hypothesis) of the scenario schema and of the TOML the
package writes.

* Every TOML the package writes loads back to the same values, whatever the
  strings hold (control characters, quotes, unicode) and whatever the header.
* Random valid tracking documents, drawn from the schema's own fields, load
  and run, or fail with a ScenarioError (a consistency check between keys).
* Random mutations of the packaged scenarios (a value replaced by anything
  TOML can hold, huge integers and deep nesting included; unknown keys and
  sections) either load or fail with one line naming the file and the
  section of the key; never with another exception.
"""

from __future__ import annotations

import math
import os
import tomllib

import numpy as np
import pytest
from hostile import cli, one_line, raw, stages
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from spacearm.mission import CAPTURE_SCHEMA, build_capture
from spacearm.scenarios import TRACKING_SCHEMA, ScenarioError, build_scenario, run
from spacearm.scenarios.schema import Field, dump_toml
from spacearm.validation import SpacearmError

# SPACEARM_FUZZ_EXAMPLES=600 for a longer hunt (600 examples each: none fails)
MAX_EXAMPLES = int(os.environ.get("SPACEARM_FUZZ_EXAMPLES", "60"))
SETTINGS = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow],
                    max_examples=MAX_EXAMPLES)

# -- the writer ----------------------------------------------------------------------

keys = st.text(min_size=1, max_size=12)
scalars = st.one_of(st.booleans(), st.integers(-2 ** 63, 2 ** 63 - 1),
                    st.floats(allow_nan=False), st.text(max_size=30))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3), max_leaves=8)
tables = st.recursive(st.dictionaries(keys, values, max_size=4),
                      lambda inner: st.dictionaries(keys, st.one_of(values, inner), max_size=3),
                      max_leaves=6)
documents = st.dictionaries(keys, tables, max_size=4)


@SETTINGS
@given(documents, st.text(max_size=80))
def test_every_written_toml_loads_back_to_the_same_values(doc, header):
    assert tomllib.loads(dump_toml(doc, header)) == doc


@SETTINGS
@given(st.text(max_size=60), st.text(max_size=60))
def test_a_scenario_with_any_name_and_description_round_trips(name, description):
    doc = raw("paper")
    doc["scenario"].update(name=name, description=description)
    sc = build_scenario(doc, "written.toml")
    again = tomllib.loads(sc.to_toml(f"as run: {name}"))
    assert again == tomllib.loads(dump_toml(sc.doc))
    assert again["scenario"]["name"] == name and again["scenario"]["description"] == description


# -- random valid documents -----------------------------------------------------------

def _number(f: Field) -> st.SearchStrategy[float]:
    lo = f.lo if math.isfinite(f.lo) else -1e3
    hi = f.hi if math.isfinite(f.hi) else 1e3
    hi = min(hi, max(lo, 0.0) + 1e3)  # physical values, not only the extremes
    return st.floats(lo, hi, exclude_min=f.lo_open, allow_nan=False, allow_infinity=False)


def value_of(f: Field):
    if f.kind == "float":
        return _number(f)
    if f.kind == "int":
        lo = int(f.lo) if math.isfinite(f.lo) else -100
        return st.integers(lo, min(int(f.hi) if math.isfinite(f.hi) else lo + 100, lo + 100))
    if f.kind == "bool":
        return st.booleans()
    if f.kind == "str":
        return st.sampled_from(f.choices) if f.choices else st.text(max_size=20)
    if f.kind in ("pair", "joints"):   # the two-link arm: two joints
        return st.lists(_number(f), min_size=2, max_size=2)
    if f.kind == "floats":
        n = f.size if f.size is not None else (2 * f.per_joint if f.per_joint else 3)
        return st.lists(_number(f), min_size=n, max_size=n)
    if f.kind == "points":
        return st.lists(st.lists(_number(f), min_size=2, max_size=2), min_size=1, max_size=4)
    raise AssertionError(f.kind)


def section_of(fields: dict) -> st.SearchStrategy[dict]:
    parts = {}
    for key, f in fields.items():
        parts[key] = section_of(f) if isinstance(f, dict) else value_of(f)
    return st.fixed_dictionaries({}, optional=parts)


# the times are drawn from a short list: the run must stay short
TIMING = st.sampled_from([(1e-3, 1e-3), (5e-4, 1e-3), (1e-3, 2e-3), (2.5e-4, 5e-4)])


@st.composite
def tracking_documents(draw):
    # the two-link arm ([robot] tables: tests/test_robot_scenario.py)
    schema = {k: v for k, v in TRACKING_SCHEMA.items() if k not in ("scenario", "robot")}
    doc = draw(st.fixed_dictionaries({}, optional={k: section_of(v) for k, v in
                                                   schema.items()}))
    dt, ts = draw(TIMING)
    doc["scenario"] = {"dt": dt, "sample_time": ts, "t_final": draw(st.sampled_from(
        [0.01, 0.05, 0.2])), "trajectory": draw(st.sampled_from(["sine", "poly", "setpoint"]))}
    doc.setdefault("plant", {})["model"] = "fixed"  # kernels the suite compiles anyway
    return doc


@SETTINGS
@given(tracking_documents(), st.sampled_from(["pd", "ctc", "smc", "nsmctc"]))
def test_random_valid_documents_load_and_run_or_fail_cleanly(doc, controller):
    try:
        sc = build_scenario(doc, "random.toml")
        sc.check_start()
    except ScenarioError as exc:  # a check between keys (lengths, limits, overflow)
        msg = str(exc)
        assert msg.startswith("random.toml: [") and "\n" not in msg, msg
        return
    result = run(sc, controller)
    from spacearm.simulation import status

    if result.success:   # the whole run, every logged value finite
        assert result.status == status.STATUS_OK
        assert result.t.size >= 1 and result.t[-1] == pytest.approx(sc.t_final,
                                                                   abs=sc.sample_time)
        assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.tau))
    else:   # a failure names itself and stops before the end
        assert result.status != status.STATUS_OK
        assert result.message and status.name(result.status) != status.name(status.STATUS_OK)
        assert result.t.size == 0 or result.t[-1] < sc.t_final


@st.composite
def capture_documents(draw):
    schema = {k: v for k, v in CAPTURE_SCHEMA.items() if k != "scenario"}
    doc = draw(st.fixed_dictionaries({}, optional={k: section_of(v) for k, v in
                                                   schema.items()}))
    doc["scenario"] = {"kind": "capture"}
    doc.setdefault("debris", {}).setdefault("centre", draw(st.lists(
        st.floats(-3.0, 3.0), min_size=2, max_size=2)))
    return doc


@settings(SETTINGS, max_examples=max(MAX_EXAMPLES // 3, 10))  # planning takes ~0.1 s
@given(capture_documents())
def test_random_capture_documents_load_and_plan_or_fail_cleanly(doc):
    """Random capture documents load and their approach is planned, or the
    loader or the planner refuses in one line naming the file and a key."""
    try:
        build_capture(doc, "random.toml").plan()
    except SpacearmError as exc:  # ScenarioError or PlanningError
        msg = str(exc)
        assert msg.startswith("random.toml: [") and "\n" not in msg, msg


# -- random mutations of the packaged scenarios -----------------------------------------

hostile_scalars = st.one_of(
    st.booleans(), st.integers(-10 ** 400, 10 ** 400), st.floats(), st.text(max_size=40),
    st.just(""), st.just("\x00\n\x1b[31m"), st.just(10 ** 4000), st.just(-(10 ** 4000)),
)
hostile_values = st.recursive(
    hostile_scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=6)
deep = st.integers(50, 3000).map(lambda n: _nest(n))


def _nest(n: int):
    v: object = 1.0
    for _ in range(n):
        v = [v]
    return v


def _paths(schema: dict) -> list[tuple[str, ...]]:
    out = []
    for section, fields in schema.items():
        for key, f in fields.items():
            if isinstance(f, dict):
                out += [(section, key, k) for k in f]
            else:
                out.append((section, key))
    return out


@st.composite
def mutations(draw, schema, base):
    doc = raw(base)
    kind = draw(st.sampled_from(["value", "value", "value", "unknown-key", "unknown-section",
                                 "section-not-table"]))
    if kind == "value":
        path = draw(st.sampled_from(_paths(schema)))
        value = draw(st.one_of(hostile_values, deep))
    elif kind == "unknown-key":
        section = draw(st.sampled_from(sorted(schema)))
        path = (section, draw(st.text(min_size=1, max_size=20)))
        value = draw(hostile_values)
    else:
        path = (draw(st.text(min_size=1, max_size=20)),)
        value = draw(hostile_values) if kind == "section-not-table" else {"x": 1}
    target = doc
    for p in path[:-1]:
        target = target.setdefault(p, {})
        if not isinstance(target, dict):
            assume(False)
    target[path[-1]] = value
    return path, doc


def _check_mutation(build, path, doc):
    try:
        build(doc, "fuzz.toml")
    except ScenarioError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith("fuzz.toml: "), msg
        if path[0] in TRACKING_SCHEMA or path[0] in CAPTURE_SCHEMA:
            assert f"[{path[0]}" in msg, (path, msg)
        else:
            assert "unknown section" in msg or "[scenario]" in msg, msg


@SETTINGS
@given(mutations(TRACKING_SCHEMA, "paper"))
def test_mutated_tracking_scenario_loads_or_names_file_and_key(mutation):
    _check_mutation(build_scenario, *mutation)


@SETTINGS
@given(mutations(CAPTURE_SCHEMA, "capture"))
def test_mutated_capture_scenario_loads_or_names_file_and_key(mutation):
    _check_mutation(build_capture, *mutation)


@settings(deadline=None, max_examples=12, suppress_health_check=list(HealthCheck))
@given(mutations(TRACKING_SCHEMA, "paper"))
def test_mutated_scenario_through_the_cli(tmp_path_factory, capsys, mutation):
    """The same mutations as a file given to the command: exit 0, 1 or 2, and
    on 2 one line naming the file; nothing written on 2."""
    path, doc = mutation
    tmp = tmp_path_factory.mktemp("fuzz")
    try:
        text = dump_toml(doc)
    except (ValueError, RecursionError):  # the writer refuses 4000-digit integers
        assume(False)
    scenario = tmp / "fuzz.toml"
    scenario.write_text(text)
    out = tmp / "out"
    capsys.readouterr()
    code = cli(["simulate", "--scenario", str(scenario), "--t-final", "0.01",
                "--out", str(out)])
    err = capsys.readouterr().err
    assert code in (0, 1, 2) and "Traceback" not in err, err
    if code == 2:
        assert str(scenario) in one_line(err)
        assert not out.exists()
    assert stages(tmp) == []
