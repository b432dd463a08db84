"""The ``spacearm simulate`` command: help, outputs, exit codes, one-line errors.

Runs the CLI in-process through ``spacearm.cli.main`` (argparse errors raise
SystemExit, caught here) and once in a subprocess (``python -m spacearm``).
Short runs (``--t-final 1``) keep it fast.  No wall-clock assertions.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from spacearm.cli import COMMANDS, main
from spacearm.commands.simulate import FILES, csv_header

SAMPLE_TIME = 1e-4  # the paper scenario's control period [s]


def cli(argv: list[str]) -> int:
    """``spacearm ARGV`` in-process; the exit code (argparse exits too)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


def listing(path: Path) -> list[str]:
    return sorted(p.name for p in path.iterdir()) if path.exists() else []


@pytest.fixture
def out_dir(tmp_path: Path) -> Path:
    """An existing output directory holding one unrelated file."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("not ours\n")
    return out


# -- help ----------------------------------------------------------------------------

def test_top_level_help_lists_every_command(capsys):
    assert cli(["--help"]) == 0
    text = capsys.readouterr().out
    for name in COMMANDS:
        assert name in text
    assert "simulate one controller" in text


def test_simulate_help_documents_each_option(capsys):
    assert cli(["simulate", "--help"]) == 0
    text = capsys.readouterr().out
    for option in ("--controller", "--trajectory", "--t-final", "--scenario", "--switching",
                   "--out"):
        assert option in text
    for choice in ("pd", "ctc", "smc", "nsmctc", "sine", "poly", "setpoint", "sign", "sat",
                   "tanh"):
        assert choice in text
    for name in FILES:
        assert name in text
    assert "out-simulate" in text  # the default --out
    assert "Exit status" in text


# -- a good run ----------------------------------------------------------------------

def test_good_run_writes_the_five_files(out_dir, capsys):
    t_final = 1.0
    code = cli(["simulate", "--controller", "ctc", "--t-final", str(t_final),
                "--out", str(out_dir)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.err == ""
    assert listing(out_dir) == sorted([*FILES, "keep.txt"])  # nothing else, no stage left
    assert "RMSE" in captured.out and str(out_dir) in captured.out

    metrics = json.loads((out_dir / "metrics.json").read_text())
    assert metrics["scenario"] == "paper"
    assert metrics["controller"] == "ctc"
    assert metrics["trajectory"] == "sine"
    assert metrics["success"] is True and metrics["message"] == "completed"
    assert len(metrics["rmse"]) == 2
    assert all(math.isfinite(v) and 0 <= v < 0.1 for v in metrics["rmse"])
    assert metrics["t_final"] == pytest.approx(t_final)

    with open(out_dir / "timeseries.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == csv_header(2)
    data = rows[1:]
    assert len(data) == round(t_final / SAMPLE_TIME) + 1
    assert all(len(r) == len(csv_header(2)) for r in data)
    col = {name: i for i, name in enumerate(csv_header(2))}
    assert float(data[0][col["t"]]) == 0.0
    assert float(data[-1][col["t"]]) == pytest.approx(t_final)
    for r in data[:: max(1, len(data) // 50)]:
        vals = [float(v) for v in r]
        assert all(math.isfinite(v) for v in vals)
        # e = q - q_ref, in radians
        for j in (1, 2):
            assert vals[col[f"e{j}"]] == pytest.approx(
                vals[col[f"q{j}"]] - vals[col[f"q{j}_ref"]], abs=1e-9)
    # the sine reference swings to 55 and 85 deg: radians, not degrees
    peak = max(float(r[col["q2_ref"]]) for r in data)
    assert peak < math.radians(90)

    for name in ("tracking.png", "error.png", "torque.png"):
        head = (out_dir / name).read_bytes()[:8]
        assert head == b"\x89PNG\r\n\x1a\n"


def test_switching_override_for_smc(tmp_path, capsys):
    out = tmp_path / "smc"
    assert cli(["simulate", "--controller", "smc", "--switching", "tanh", "--trajectory",
                "setpoint", "--t-final", "0.5", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["switching"] == "tanh"
    assert metrics["trajectory"] == "setpoint"
    assert metrics["controller"] == "smc"


def test_diverged_run_still_writes_outputs_and_exits_1(tmp_path, capsys):
    # no feedback on a heavy arm: it falls under gravity and leaves its safe region
    sc = tmp_path / "falls.toml"
    sc.write_text("[scenario]\n[controllers.pd]\nkp = [0.0, 0.0]\nkd = [0.0, 0.0]\n"
                  "[limits]\nlower_deg = [-30.0, -30.0]\n")
    out = tmp_path / "out"
    code = cli(["simulate", "--scenario", str(sc), "--controller", "pd", "--t-final", "3",
                "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert len(err.strip().splitlines()) == 1
    assert "safe region" in err and "Traceback" not in err
    assert listing(out) == sorted(FILES)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] is False
    assert "joint" in metrics["message"]


# -- bad input: exit 2, one line, nothing written ---------------------------------------

BAD_SCENARIOS = {
    "unknown_key": ("[scenario]\nfoo = 1.0\n", "foo"),
    "non_finite": ("[scenario]\nt_final = inf\n", "t_final"),
    "string_for_number": ('[scenario]\nt_final = "ten"\n', "t_final"),
    "bad_gain": ("[scenario]\n[controllers.ctc]\nkp = [-1.0, 12.5]\n", "kp"),
    "unknown_section": ("[scenario]\n[spaceship]\nm = 1.0\n", "spaceship"),
    "not_toml": ("[scenario\n", "TOML"),
}


def _bad_case(name: str, tmp_path: Path) -> tuple[list[str], str]:
    if name in BAD_SCENARIOS:
        text, needle = BAD_SCENARIOS[name]
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        return ["--scenario", str(path)], needle
    return {
        "negative_t_final": (["--t-final", "-1"], "--t-final"),
        "zero_t_final": (["--t-final", "0"], "--t-final"),
        "text_t_final": (["--t-final", "abc"], "--t-final"),
        "nan_t_final": (["--t-final", "nan"], "--t-final"),
        "tiny_t_final": (["--t-final", "1e-6"], "--t-final"),
        "unknown_controller": (["--controller", "xyz"], "--controller"),
        "unknown_trajectory": (["--trajectory", "circle"], "--trajectory"),
        "unknown_switching": (["--switching", "relay"], "--switching"),
        "switching_without_smc": (["--controller", "ctc", "--switching", "sign"],
                                  "--switching"),
        "missing_scenario_file": (["--scenario", str(tmp_path / "nonexistent.toml")],
                                  "nonexistent.toml"),
        "unknown_scenario_name": (["--scenario", "no-such-scenario"], "--scenario"),
    }[name]


BAD_CASES = sorted([*BAD_SCENARIOS, "negative_t_final", "zero_t_final", "text_t_final",
                    "nan_t_final", "tiny_t_final", "unknown_controller", "unknown_trajectory",
                    "unknown_switching", "switching_without_smc", "missing_scenario_file",
                    "unknown_scenario_name"])


@pytest.mark.parametrize("case", BAD_CASES)
def test_bad_input_exits_2_with_one_line(case, tmp_path, out_dir, capsys):
    args, needle = _bad_case(case, tmp_path)
    before = listing(out_dir)
    code = cli(["simulate", *args, "--t-final", "1", "--out", str(out_dir)]
               if "--t-final" not in args else ["simulate", *args, "--out", str(out_dir)])
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert lines[0].startswith("spacearm")
    assert "error" in lines[0]
    assert needle in lines[0]
    assert captured.out == ""
    assert listing(out_dir) == before  # nothing written, no staging folder left


def test_bad_input_does_not_create_the_out_dir(tmp_path, capsys):
    out = tmp_path / "never"
    assert cli(["simulate", "--t-final", "1", "--scenario", str(tmp_path / "x.toml"),
                "--out", str(out)]) == 2
    assert not out.exists()


def test_out_is_a_file(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert cli(["simulate", "--t-final", "1", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--out" in err
    assert target.read_text() == "x"


# -- a real process ------------------------------------------------------------------

def test_subprocess_bad_value_is_one_line(tmp_path):
    sc = tmp_path / "bad.toml"
    sc.write_text("[scenario]\nt_final = inf\n")
    out = tmp_path / "out"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, "-m", "spacearm", "simulate", "--scenario", str(sc), "--out",
         str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "t_final" in lines[0] and "Traceback" not in proc.stderr
    assert not out.exists()


# -- the plotting helpers the command uses ------------------------------------------------

def test_plot_helpers_draw_and_save(tmp_path):
    from spacearm import plots
    from spacearm.scenarios import load_scenario, run

    sc = load_scenario("paper")
    runs = [run(sc, name, t_final=0.2) for name in ("ctc", "nsmctc")]
    labels = ["CTC", "NSMCTC"]
    figs = {
        "tracking": plots.plot_tracking(runs, labels),
        "tracking_j2": plots.plot_tracking(runs, labels, joint=2),
        "velocity": plots.plot_velocity(runs, labels, deg=False),
        "error": plots.plot_error(runs, labels, tlim=(0.0, 0.1)),
        "error_rate": plots.plot_error_rate(runs, labels),
        "torque": plots.plot_torque(runs[0]),
        "internals": plots.plot_internals(runs, ["kp1", "lam2_2", "tau_nn1"], labels),
        "lyapunov": plots.plot_lyapunov(runs, labels),
    }
    assert len(figs["tracking"].axes) == 2 and len(figs["tracking_j2"].axes) == 1
    assert figs["tracking"].axes[0].get_title().endswith("joint 1")
    assert "deg" in figs["tracking"].axes[0].get_ylabel()
    assert "rad/s" in figs["velocity"].axes[0].get_ylabel()
    # one colour per controller, the same in every figure; dashed reference
    lines = figs["tracking"].axes[0].get_lines()
    assert lines[0].get_linestyle() == "--"
    assert [ln.get_color() for ln in lines[1:]] == [plots.COLORS["ctc"], plots.COLORS["nsmctc"]]
    for name, fig in figs.items():
        path = plots.save(fig, tmp_path / name)
        assert path.suffix == ".png" and path.stat().st_size > 0
    with pytest.raises(ValueError, match="labels"):
        plots.plot_error(runs, ["only one"])
    with pytest.raises(ValueError, match="joint"):
        plots.plot_error(runs, labels, joint=3)
    with pytest.raises(ValueError, match="not logged"):
        plots.plot_internals(runs[0], ["nope"])
