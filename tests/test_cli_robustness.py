"""Hostile input to the commands: one-line errors naming file and key, no
tracebacks, nothing half-written.

Each test stands for one finding of a code review (numbered as there):
binary scenario files, absurd physical values, a run that fails in its first
sample, bad ``tune --out`` paths, RMSEs of failed runs, an empty ``--out``,
planning errors naming their keys, files without a ``[scenario]`` table, an
initial state outside the joint limits.  Runs are short (``--t-final`` of a
fraction of a second, a few Levenberg-Marquardt evaluations).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from spacearm.cli import main
from spacearm.controllers import CTC
from spacearm.experiments.tuning import tune_nsmctc
from spacearm.mission import PlanningError, build_capture, load_capture
from spacearm.models import ArmParams, FixedBaseArm
from spacearm.scenarios import SCENARIOS, ScenarioError, load_scenario, run
from spacearm.scenarios.schema import dump_toml
from spacearm.simulation import JointLimits, simulate, simulate_batch
from spacearm.trajectories import SetPoint
from spacearm.validation import SpacearmError


def cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


def edited(tmp_path: Path, edit, name: str = "paper", file: str = "edited.toml") -> Path:
    """A copy of a packaged scenario with ``edit(raw)`` applied."""
    raw = tomllib.loads(SCENARIOS[name].read_text())
    edit(raw)
    path = tmp_path / file
    path.write_text(dump_toml(raw))
    return path


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# -- 1. a file that is not UTF-8 -------------------------------------------------------

@pytest.fixture
def binary(tmp_path) -> Path:
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\x00\x01\xff")
    return path


@pytest.mark.parametrize("argv", [
    ["simulate", "--scenario", "{f}"],
    ["reproduce", "--scenario", "{f}"],
    ["reproduce", "--uncertain", "{f}"],
    ["tune", "{f}"],
    ["mission", "{f}"],
])
def test_binary_scenario_file_is_one_line_error(binary, tmp_path, argv, capsys):
    out = tmp_path / "out"
    argv = [a.format(f=binary) for a in argv] + ["--out", str(out / "x.toml")
                                                if argv[0] == "tune" else str(out)]
    assert cli(argv) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(binary) in line and "not a UTF-8 TOML file" in line
    assert not out.exists()


def test_binary_file_through_the_loaders(binary):
    with pytest.raises(ScenarioError, match="not a UTF-8 TOML file"):
        load_scenario(binary)
    with pytest.raises(ScenarioError, match="not a UTF-8 TOML file"):
        load_capture(binary)


# -- 2. absurd but finite physical values; a run failing in its first sample -----------

@pytest.mark.parametrize("section, key, value, name", [
    ("arm", "lc", [-5.0, 1e300], "lc[1]"),
    ("arm", "g", 1e308, "g"),
    ("arm", "m", [1e7, 1.0], "m[0]"),
    ("arm", "l", [1.0, 1e4], "l[1]"),
    ("arm", "I", [1e10, 0.0], "I[0]"),
    ("base", "m", 1e9, "m"),
    ("base", "I", 1e12, "I"),
    ("base", "mount", [1e5, 0.0], "mount[0]"),
    ("disturbance", "amplitude", [1e7, 0.0], "amplitude[0]"),
    ("disturbance", "omega", [1.0, 1e9], "omega[1]"),
    ("disturbance", "bias", [0.0, -1e7], "bias[1]"),
])
def test_absurd_physical_value_fails_at_load(tmp_path, section, key, value, name):
    path = edited(tmp_path, lambda raw: raw.setdefault(section, {}).update({key: value}))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg and f"[{section}] {name}" in msg and "\n" not in msg


@pytest.mark.parametrize("section, key, value, name", [
    ("arm", "lc", [0.5, 1e300], "lc[1]"),
    ("base", "m", 1e300, "m"),
])
def test_absurd_physical_value_fails_at_load_capture(tmp_path, section, key, value, name):
    path = edited(tmp_path, lambda raw: raw[section].update({key: value}), "capture")
    with pytest.raises(ScenarioError) as err:
        load_capture(path)
    assert str(path) in str(err.value) and f"[{section}] {name}" in str(err.value)


def test_absurd_values_through_simulate_and_reproduce(tmp_path, capsys):
    path = edited(tmp_path, lambda raw: raw["arm"].update(lc=[-5.0, 1e300]))
    out = tmp_path / "X"
    assert cli(["simulate", "--scenario", str(path), "--controller", "ctc", "--t-final", "0.1",
                "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(path) in line and "[arm] lc[1]" in line
    assert not out.exists()
    assert cli(["reproduce", "--uncertain", str(path), "--no-cost",
                "--out", str(tmp_path / "R")]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(path) in line and "[arm] lc[1]" in line
    assert not (tmp_path / "R").exists()


def first_period_failure(tmp_path: Path) -> Path:
    """In range everywhere, but CTC's stiff push leaves the state bound in its
    first control period."""
    def edit(raw):
        raw["scenario"]["initial_q_deg"] = [90.0, 90.0]
        raw["controllers"]["ctc"]["kp"] = [1e7, 1e7]
        raw["limits"] = {"bound": 100.0}
    return edited(tmp_path, edit, "paper-1khz", file="first-period.toml")


def test_absurd_gain_is_refused_at_load(tmp_path, capsys):
    path = edited(tmp_path, lambda raw: raw["controllers"]["ctc"].update(kp=[1e308, 1e308]),
                  file="huge-gain.toml")
    out = tmp_path / "X"
    code = cli(["simulate", "--scenario", str(path), "--out", str(out)])
    line = one_error_line(capsys.readouterr().err)
    assert code == 2 and str(path) in line and "kp" in line
    assert not out.exists() or not any(out.iterdir())


def test_run_failing_in_its_first_period_exits_1_with_one_line(tmp_path, capsys):
    path = first_period_failure(tmp_path)
    result = run(load_scenario(path), "ctc", t_final=0.1)
    assert not result.success and result.t.size == 1  # only the initial sample
    out = tmp_path / "X"
    code = cli(["simulate", "--scenario", str(path), "--controller", "ctc", "--t-final", "0.1",
                "--out", str(out)])
    # the gains were made to diverge: the sample-time check warns first, in one line,
    # and the failure's line says it predicted it
    warning, line = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert warning.startswith("spacearm simulate: warning: ") and "CTC" in warning
    assert "diverged" in line and "0.0010 s" in line
    assert "the sample-time check predicted it" in line


# -- 3. tune --out: a file as directory, a directory as file ---------------------------

def _tune_must_not_run(monkeypatch):
    import spacearm.experiments.tuning as tuning

    def no_tuning(*args, **kwargs):
        raise AssertionError("tuned despite an unusable --out")

    monkeypatch.setattr(tuning, "tune_nsmctc", no_tuning)


def test_tune_out_under_a_file(tmp_path, monkeypatch, capsys):
    _tune_must_not_run(monkeypatch)
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert cli(["tune", "paper", "--out", str(afile / "x.toml")]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--out" in line and str(afile) in line and "not a directory" in line
    assert afile.read_text() == "x"


def test_tune_out_is_a_directory(tmp_path, monkeypatch, capsys):
    _tune_must_not_run(monkeypatch)
    target = tmp_path / "somedir.toml"
    target.mkdir()
    assert cli(["tune", "paper", "--out", str(target)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--out" in line and str(target) in line and "directory" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["somedir.toml"]
    assert not any(target.iterdir())


def test_tune_write_failure_leaves_no_temporary_file(tmp_path, monkeypatch, capsys):
    import os

    from spacearm.output import write_file

    target = tmp_path / "t.toml"

    def replace_fails(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", replace_fails)
    with pytest.raises(SpacearmError, match="cannot write"):
        write_file(target, "x = 1\n")
    assert list(tmp_path.iterdir()) == []


# -- 4. the RMSE of a failed run is not a number ---------------------------------------

def test_tune_refuses_when_the_untuned_controller_fails(tmp_path):
    # the sine reference reaches 85 deg on joint 2: a bound of 0.2 on |state| stops it
    def edit(raw):
        raw["scenario"]["t_final"] = 3.0
        raw["scenario"]["name"] = "bounded"
        raw["limits"] = {"bound": 0.2}
    sc = load_scenario(edited(tmp_path, edit, "paper-uncertain", "bounded.toml"))
    assert not run(sc, "nsmctc", t_final=3.0).success
    with pytest.raises(SpacearmError) as err:
        tune_nsmctc(sc, t_final=3.0, max_nfev=2)
    msg = str(err.value)
    assert "bounded.toml" in msg and "untuned" in msg and "\n" not in msg


def held_out_fails(tmp_path: Path) -> Path:
    """Training (sine, small) inside the safe region; the held-out poly
    reference (to 85 deg on joint 2) leaves it."""
    def edit(raw):
        raw["scenario"]["t_final"] = 6.0
        raw["trajectory"]["sine"].update(offset_deg=[20.0, 20.0], amplitude_deg=[20.0, 20.0])
        raw["limits"] = {"lower_deg": [-90.0, -90.0], "upper_deg": [60.0, 60.0]}
        # a 1 kHz loop keeps the tuning cheap (the packaged scenario runs at 0.1 ms)
        raw["scenario"].update(dt=1e-3, sample_time=1e-3)
        raw["controllers"]["nsmctc"]["slope_max"] = 200.0
    return edited(tmp_path, edit, "paper-uncertain", "held-out.toml")


def test_failed_runs_are_marked_in_the_tune_result(tmp_path):
    sc = load_scenario(held_out_fails(tmp_path))
    res = tune_nsmctc(sc, t_final=6.0, max_nfev=2)
    assert res.rmse_train_before is not None and res.rmse_train_after is not None
    assert all(v < 1.0 for v in res.rmse_train_after)
    assert res.rmse_test_before is None and res.rmse_test_after is None
    assert set(res.failures) == {"test_before", "test_after"}
    assert "safe region" in res.failures["test_after"]


def test_tune_command_exits_1_and_writes_nothing_when_the_tuned_controller_fails(
        tmp_path, capsys):
    path = held_out_fails(tmp_path)
    out = tmp_path / "tuned.toml"
    assert cli(["tune", str(path), "--max-nfev", "2", "--out", str(out)]) == 1
    captured = capsys.readouterr()
    line = one_error_line(captured.err)
    assert "tuned NSMCTC fails on poly" in line and "not written" in line
    held_out = next(ln for ln in captured.out.splitlines() if ln.startswith("RMSE on held-out"))
    assert held_out.count("run failed") == 2 and "10" not in held_out
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["held-out.toml"]


# -- 5. an empty --out -----------------------------------------------------------------

@pytest.mark.parametrize("command", [["simulate", "--t-final", "0.01"], ["mission"],
                                     ["reproduce", "--no-cost"]])
def test_empty_out_is_refused(tmp_path, monkeypatch, command, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli(command + ["--out", ""]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--out: expected a directory path" in line
    assert list(tmp_path.iterdir()) == []


def test_check_out_dir_refuses_an_empty_path(tmp_path, monkeypatch):
    from spacearm.output import check_out_dir, staged_output

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpacearmError, match="--out: expected a directory path"):
        check_out_dir("")
    with pytest.raises(SpacearmError, match="--out: expected a directory path"):
        with staged_output(""):
            pass
    assert list(tmp_path.iterdir()) == []


# -- 6. planning errors name file and key ----------------------------------------------

def raw_capture() -> dict:
    return tomllib.loads(SCENARIOS["capture"].read_text())


def test_unreachable_target_names_file_and_key():
    raw = raw_capture()
    raw["debris"]["centre"] = [20.0, 0.7]
    with pytest.raises(PlanningError) as err:
        build_capture(raw, "far.toml").plan()
    msg = str(err.value)
    assert msg.startswith("far.toml: [debris] centre: unreachable target")


def test_singular_approach_names_file_and_keys():
    raw = raw_capture()
    raw["debris"]["centre"] = [2.66, 0.67]
    raw["approach"]["reach_margin"] = 0.0
    with pytest.raises(PlanningError) as err:
        build_capture(raw, "edge.toml").plan()
    msg = str(err.value)
    assert msg.startswith("edge.toml: ") and "[approach] min_sigma" in msg
    assert "[debris] centre" in msg and "singular configuration" in msg


def test_torque_limit_of_the_plan_names_file_and_key():
    raw = raw_capture()
    raw["actuator"]["tau_max"] = [0.1, 0.1]
    with pytest.raises(PlanningError) as err:
        build_capture(raw, "weak.toml").plan()
    msg = str(err.value)
    assert msg.startswith("weak.toml: ") and "[actuator] tau_max" in msg
    assert "beyond its limit tau_max" in msg


def test_cli_unplannable_approach_names_file_and_key(tmp_path, capsys):
    path = edited(tmp_path, lambda raw: raw["debris"].update(centre=[20.0, 0.7]), "capture")
    out = tmp_path / "out"
    assert cli(["mission", str(path), "--controller", "ctc", "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(path) in line and "[debris] centre" in line and "unreachable target" in line
    assert not out.exists() or not any(out.iterdir())


def test_torque_limit_failure_of_a_run_names_file_and_key():
    from spacearm.mission import fly

    raw = raw_capture()
    raw["actuator"]["tau_max"] = [3.0, 20.0]  # enough to approach, not to stop the debris
    flown = fly(build_capture(raw, "weak.toml"), "ctc", sweep=False)
    assert not flown.success
    assert flown.message.startswith("weak.toml: [actuator] tau_max")
    assert "torque command exceeded its limit 3 N m" in flown.message


# -- 7. a file without a [scenario] table ----------------------------------------------

@pytest.mark.parametrize("text", ["", "# only a comment\n", "[arm]\ng = 9.8\n"])
def test_file_without_scenario_table_is_refused(tmp_path, text, capsys):
    path = tmp_path / "blank.toml"
    path.write_text(text)
    for load in (load_scenario, load_capture):
        with pytest.raises(ScenarioError) as err:
            load(path)
        assert str(err.value) == f"{path}: expected a [scenario] table"
    out = tmp_path / "out"
    assert cli(["simulate", "--scenario", str(path), "--out", str(out)]) == 2
    assert "expected a [scenario] table" in one_error_line(capsys.readouterr().err)
    assert cli(["mission", str(path), "--out", str(out)]) == 2
    assert "expected a [scenario] table" in one_error_line(capsys.readouterr().err)
    assert not out.exists()


def test_build_functions_require_the_scenario_table():
    from spacearm.scenarios import build_scenario

    with pytest.raises(ScenarioError, match=r"^mem: expected a \[scenario\] table$"):
        build_scenario({}, "mem")
    with pytest.raises(ScenarioError, match=r"^mem: expected a \[scenario\] table$"):
        build_capture({"debris": {"centre": [2.2, 0.7]}}, "mem")


# -- 8. an initial state outside the joint limits --------------------------------------

@pytest.fixture
def arm_and_ctc():
    arm = FixedBaseArm(ArmParams(m=(1.0, 1.0), l=(1.0, 1.0), lc=(0.5, 0.5), I=(0.1, 0.1)))
    return arm, CTC(model=arm, sample_time=1e-3)


def test_initial_state_outside_the_limits_is_refused(arm_and_ctc):
    arm, ctc = arm_and_ctc
    limits = JointLimits(lower=(-1.0, -1.0), upper=(1.0, 1.0))
    ref = SetPoint(q=(0.0, 0.0))
    with pytest.raises(SpacearmError) as err:
        simulate(arm, ctc, ref, 0.1, x0=[0.0, 1.5, 0.0, 0.0], limits=limits)
    assert str(err.value).startswith("x0: joint 2 starts outside its safe region [-1, 1] rad")
    with pytest.raises(SpacearmError, match=r"x0 \(run 1\): joint 1 starts outside"):
        simulate_batch([arm, arm], ctc, ref, 0.1, x0=[[0.0, 0.0, 0.0, 0.0],
                                                     [-2.0, 0.0, 0.0, 0.0]], limits=limits)
    # on a limit is inside (the kernel fails strictly beyond it)
    r = simulate(arm, ctc, SetPoint(q=(1.0, 0.0)), 0.01, x0=[1.0, 0.0, 0.0, 0.0],
                 limits=limits)
    assert r.t.size > 0


def test_reference_starting_outside_the_limits_is_refused(arm_and_ctc):
    arm, ctc = arm_and_ctc
    with pytest.raises(SpacearmError, match="x0: joint 1 starts outside .* on the reference"):
        simulate(arm, ctc, SetPoint(q=(2.0, 0.0)), 0.1, start="reference",
                 limits=JointLimits(lower=(-1.0, -1.0), upper=(1.0, 1.0)))
    with pytest.raises(SpacearmError, match="x0: joint 2 starts outside .* at rest at q = 0"):
        simulate(arm, ctc, SetPoint(q=(0.5, 0.5)), 0.1,
                 limits=JointLimits(lower=(-1.0, 0.1), upper=(1.0, 1.0)))


def test_scenario_initial_q_outside_the_limits_names_file_and_key(tmp_path):
    def edit(raw):
        raw["scenario"]["initial_q_deg"] = [0.0, 100.0]
        raw["limits"] = {"lower_deg": [-90.0, -90.0], "upper_deg": [90.0, 90.0]}
    path = edited(tmp_path, edit)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(path) in str(err.value) and "[scenario] initial_q_deg[1]" in str(err.value)


# -- 9. the shared schema sections -----------------------------------------------------

def test_tracking_and_capture_share_their_hardware_sections():
    from spacearm.mission import CAPTURE_SCHEMA
    from spacearm.scenarios import TRACKING_SCHEMA
    from spacearm.scenarios import sections as S

    assert TRACKING_SCHEMA["base"] is S.BASE and CAPTURE_SCHEMA["base"] is S.BASE
    assert CAPTURE_SCHEMA["plant"] is S.PLANT
    for sect in ("sensor", "actuator", "limits", "plant", "arm"):
        shared = getattr(S, sect.upper())
        for key in shared:
            t, c = TRACKING_SCHEMA[sect][key], CAPTURE_SCHEMA[sect][key]
            assert t.kind == c.kind, (sect, key)
    # the ranges are the same in both kinds of file
    for key in ("m", "l", "lc", "I"):
        t, c = TRACKING_SCHEMA["arm"][key], CAPTURE_SCHEMA["arm"][key]
        assert (t.lo, t.hi, t.lo_open) == (c.lo, c.hi, c.lo_open)


def test_one_line_helper_is_shared():
    import spacearm.commands.mission as mission_cmd
    import spacearm.commands.simulate as simulate_cmd
    from spacearm.cli import one_line

    assert one_line(ValueError("a\n  b\tc")) == "a b c"
    assert not hasattr(mission_cmd, "_one_line") and not hasattr(simulate_cmd, "_one_line")


def test_error_messages_are_one_line_through_main(capsys, monkeypatch):
    import spacearm.commands.simulate as simulate_cmd

    def fails(args):
        raise SpacearmError("first\nsecond")

    monkeypatch.setattr(simulate_cmd, "run", fails)
    assert cli(["simulate"]) == 2
    assert one_error_line(capsys.readouterr().err) == "spacearm simulate: error: first second"
