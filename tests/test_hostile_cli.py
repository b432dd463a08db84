"""The hostile-input corpus: every command, fed what an unlucky or hostile user
would feed it.

Each case asserts exit code 2, exactly one line on stderr that names the
culprit (the option, or the file and the key, or the path), no traceback and
no raw warning, and that nothing under the test's directory changed: no new
output directory, no staging directory, no file replaced or removed (the
whole tree is snapshot before and after).  Every case fails before any
simulation, so the corpus runs in seconds.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hostile import check, cli, raw, stages, write_edited

from spacearm.scenarios.schema import dump_toml

COMMANDS = ("simulate", "reproduce", "tune", "mission")


def base_argv(command: str, out: str = "out") -> list[str]:
    """A command line that would work, writing into ``out``."""
    return {
        "simulate": ["simulate", "--t-final", "0.05", "--out", out],
        "reproduce": ["reproduce", "--no-cost", "--out", out],
        "tune": ["tune", "paper", "--max-nfev", "1", "--out", f"{out}.toml"],
        "mission": ["mission", "--controller", "ctc", "--out", out],
    }[command]


def with_scenario(command: str, path: str, option: str | None = None) -> list[str]:
    """``base_argv`` with the scenario replaced by ``path``."""
    argv = base_argv(command)
    if command == "tune":
        argv[1] = path
    elif command == "mission":
        argv.insert(1, path)
    else:
        argv += [option or "--scenario", path]
    return argv


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


# -- options: out of range, not a number, wrong choice -------------------------------

OPTION_CASES = [
    ("simulate", ["--t-final", v], "--t-final") for v in
    ("0", "-1", "nan", "inf", "1e400", "3601", "abc", "", "0x10")
] + [
    (cmd, [opt, v], opt) for cmd in ("simulate", "reproduce", "tune", "mission")
    for opt, v in (("--max-steps", "0"), ("--max-steps", "1.5"), ("--max-steps", "1e13"),
                   ("--max-steps", "many"), ("--max-memory", "0"), ("--max-memory", "2T"),
                   ("--max-memory", "lots"), ("--max-memory", "-1G"))
] + [
    ("simulate", ["--controller", "lqr"], "--controller"),
    ("simulate", ["--trajectory", "spiral"], "--trajectory"),
    ("simulate", ["--switching", "sign"], "--switching"),       # applies to smc only
    ("simulate", ["--switching", "cube", "--controller", "smc"], "--switching"),
    ("tune", ["--max-nfev", "0"], "--max-nfev"),
    ("tune", ["--max-nfev", "10001"], "--max-nfev"),
    ("tune", ["--max-nfev", "1e3"], "--max-nfev"),
    ("tune", ["--max-nfev", "1" + "0" * 5000], "--max-nfev"),
    ("tune", ["--train", "poly", "--test", "poly"], "--test"),
    ("tune", ["--controller", "ctc"], "--controller"),
    ("mission", ["--controller", "lqr"], "--controller"),
    ("mission", ["--controller", "ctc,lqr"], "--controller"),
    ("mission", ["--controller", "x" * 10000], "--controller"),
    ("reproduce", ["--scenario"], "--scenario"),
    ("simulate", ["--bogus"], "--bogus"),
]


@pytest.mark.parametrize("command, extra, culprit", OPTION_CASES,
                         ids=[f"{c}{' '.join(e)[:30]}" for c, e, _ in OPTION_CASES])
def test_bad_option(tmp_path, capsys, command, extra, culprit):
    check(tmp_path, base_argv(command) + extra, [culprit], capsys)


def test_no_command_is_one_line_of_usage(tmp_path, capsys):
    check(tmp_path, [], ["usage: spacearm"], capsys)


def test_version(capsys):
    from spacearm import __version__

    assert cli(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"spacearm {__version__}"


# -- output paths --------------------------------------------------------------------

def _dir_at(name):
    def make(out: Path):
        (out / name / "keep").mkdir(parents=True)
        (out / name / "keep" / "data.txt").write_text("the user's data")
    return make


def _link_at(name):
    def make(out: Path):
        out.mkdir()
        (out.parent / "target.txt").write_text("the user's data")
        (out / name).symlink_to(out.parent / "target.txt")
    return make


def _fifo_at(name):
    def make(out: Path):
        out.mkdir()
        os.mkfifo(out / name)
    return make


OUT_CASES = [
    ("simulate", _dir_at("metrics.json"), "out/metrics.json"),
    ("simulate", _dir_at("timeseries.csv"), "out/timeseries.csv"),
    ("simulate", _dir_at("torque.png"), "out/torque.png"),
    ("simulate", _link_at("tracking.png"), "out/tracking.png"),
    ("simulate", _fifo_at("error.png"), "out/error.png"),
    ("reproduce", _dir_at("metrics.json"), "out/metrics.json"),
    ("reproduce", _dir_at("report.html"), "out/report.html"),
    ("reproduce", _link_at("report.html"), "out/report.html"),
    ("mission", _dir_at("metrics.json"), "out/metrics.json"),
    ("mission", _dir_at("capture.gif"), "out/capture.gif"),
    ("mission", _link_at("scenario.toml"), "out/scenario.toml"),
    ("mission", _fifo_at("report.html"), "out/report.html"),
]


@pytest.mark.parametrize("command, make, culprit", OUT_CASES,
                         ids=[f"{c}-{p}" for c, _, p in OUT_CASES])
def test_something_else_at_an_output_path(tmp_path, capsys, command, make, culprit):
    make(tmp_path / "out")
    line = check(tmp_path, base_argv(command), ["--out", culprit], capsys)
    assert "regular files" in line


def _file(path: Path):
    path.write_text("a file")


OUT_PATH_CASES = [
    (cmd, out, setup, culprit) for cmd in ("simulate", "reproduce", "mission")
    for out, setup, culprit in (
        ("", None, "--out"),
        ("   ", None, "--out"),
        ("a_file", _file, "a_file"),
        ("a_file/sub", lambda p: _file(p.parent), "a_file"),
        ("x" * 300, None, "--out"),
        ("ok/" + "y" * 300 + "/z", None, "--out"),
        ("nul\x00byte", None, "--out"),
    )
]


@pytest.mark.parametrize("command, out, setup, culprit", OUT_PATH_CASES,
                         ids=[f"{c}-{o[:12]!r}" for c, o, _, _ in OUT_PATH_CASES])
def test_bad_out_path(tmp_path, capsys, command, out, setup, culprit):
    if setup:
        setup(tmp_path / out)
    check(tmp_path, base_argv(command, out), [culprit], capsys)


TUNE_OUT_CASES = [
    ("result.txt", None, ".toml"),
    ("missing/dir/t.toml", None, "missing/dir"),
    ("adir.toml", lambda p: p.mkdir(), "adir.toml"),
    ("link.toml", lambda p: p.symlink_to(p.parent / "elsewhere.toml"), "link.toml"),
    ("f/t.toml", lambda p: _file(p.parent), "f"),
    ("z" * 300 + ".toml", None, "--out"),
    ("", None, "--out"),
]


@pytest.mark.parametrize("out, setup, culprit", TUNE_OUT_CASES,
                         ids=[o[:16] for o, _, _ in TUNE_OUT_CASES])
def test_bad_tune_out(tmp_path, capsys, out, setup, culprit):
    if setup:
        setup(tmp_path / out)
    argv = ["tune", "paper", "--max-nfev", "1", "--out", out]
    check(tmp_path, argv, ["--out", culprit], capsys)


# -- scenario files: unreadable, not TOML, nested, huge --------------------------------

def _text(text):
    def make(path: Path):
        path.write_text(text)
    return make


def _bytes(data):
    def make(path: Path):
        path.write_bytes(data)
    return make


def _big(path: Path):
    with open(path, "wb") as fh:  # sparse: 17 MiB of NULs
        fh.truncate(17 * 1024 ** 2)


FILE_CASES = [
    ("missing", None, "no such scenario file"),
    ("directory", lambda p: p.mkdir(), "is a directory"),
    ("binary", _bytes(b"\x00\x01\xff\xfe"), "not a UTF-8 TOML file"),
    ("latin1", _bytes("[scenario]\nname = 'caf\xe9'\n".encode("latin-1")), "UTF-8"),
    ("syntax", _text("[scenario\nt_final = 1\n"), "not valid TOML"),
    ("deep-array", _text("[scenario]\nx = " + "[" * 5000 + "]" * 5000 + "\n"),
     "nested too deeply"),
    ("deep-table", _text("[scenario]\nx = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n"),
     "nested too deeply"),
    ("huge-int-text", _text("[scenario]\nt_final = 1" + "0" * 5000 + "\n"), "not valid TOML"),
    ("too-large", _big, "larger than"),
    ("empty", _text(""), "[scenario]"),
    ("no-scenario-table", _text("[arm]\nm = 1.0\n"), "[scenario]"),
]

SCENARIO_OPTIONS = [("simulate", None), ("reproduce", "--scenario"),
                    ("reproduce", "--uncertain"), ("tune", None), ("mission", None)]


@pytest.mark.parametrize("command, option", SCENARIO_OPTIONS,
                         ids=[f"{c}{o or ''}" for c, o in SCENARIO_OPTIONS])
@pytest.mark.parametrize("case, make, culprit", FILE_CASES, ids=[c for c, _, _ in FILE_CASES])
def test_bad_scenario_file(tmp_path, capsys, command, option, case, make, culprit):
    path = tmp_path / "hostile.toml"
    if make:
        make(path)
    check(tmp_path, with_scenario(command, str(path), option), [str(path), culprit], capsys)


@pytest.mark.parametrize("command", ["simulate", "mission"])
@pytest.mark.parametrize("name", ["a" * 300 + ".toml", "nul\x00.toml", "not-a-scenario"])
def test_bad_scenario_name(tmp_path, capsys, command, name):
    option = "SCENARIO" if command == "mission" else "--scenario"
    check(tmp_path, with_scenario(command, name), [option], capsys)


# -- scenario keys: types, ranges, consistency, overflow -------------------------------

def _set(section, **values):
    def edit(doc):
        doc.setdefault(section, {}).update(values)
    return edit


def _set_sub(section, sub, **values):
    def edit(doc):
        doc.setdefault(section, {}).setdefault(sub, {}).update(values)
    return edit


TRACKING_KEY_CASES = [
    ("unknown-section", _set("warp", speed=9), "unknown section [warp]"),
    ("unknown-key", _set("arm", mass=1.0), "[arm] unknown key 'mass'"),
    ("wrong-type", _set("scenario", t_final="long"), "[scenario] t_final"),
    ("nan", _set("scenario", t_final=float("nan")), "[scenario] t_final"),
    ("inf", _set("arm", g=float("inf")), "[arm] g"),
    ("huge-int", _set("scenario", t_final=10 ** 400), "[scenario] t_final"),
    ("huge-int-pair", _set("arm", m=[1, 10 ** 400]), "[arm] m[1]"),
    ("negative-mass", _set("arm", m=[-1.0, 1.0]), "[arm] m[0]"),
    ("bool-as-number", _set("arm", g=True), "[arm] g"),
    ("pair-of-three", _set("arm", l=[1.0, 1.0, 1.0]), "[arm] l"),
    ("nested-list", _set("arm", l=[[[[1.0]]], 1.0]), "[arm] l[0]"),
    ("long-string", _set("scenario", trajectory="x" * 100000), "[scenario] trajectory"),
    ("bad-choice", _set("plant", model="floating"), "[plant] model"),
    ("table-for-value", _set("scenario", dt={"a": 1}), "[scenario] dt"),
    ("section-not-table", lambda d: d.update(metrics=3), "[metrics]"),
    ("t-final-over", _set("scenario", t_final=1e5), "[scenario] t_final"),
    ("log-every-zero", _set("scenario", log_every=0), "[scenario] log_every"),
    ("sample-time-over-t-final", _set("scenario", t_final=0.2, sample_time=0.5),
     "[scenario] t_final"),
    ("dt-over-sample-time", _set("scenario", dt=0.01, sample_time=0.001),
     "[scenario] sample_time"),
    ("not-a-multiple", _set("scenario", dt=0.0003, sample_time=0.001),
     "[scenario] sample_time"),
    ("initial-outside-limits", lambda d: (d["scenario"].update(initial_q_deg=[90.0, 0.0]),
                                          d.setdefault("limits", {}).update(
                                              lower_deg=[-10.0, -10.0],
                                              upper_deg=[10.0, 10.0])),
     "[scenario] initial_q_deg[0]"),
    ("sine-period-overflow", _set_sub("trajectory", "sine", period=1e-300),
     "[trajectory.sine]"),
    ("poly-overflow", _set_sub("trajectory", "poly", times=[0.0, 1e-300, 10.0]),
     "[trajectory.poly]"),
    ("poly-lengths", _set_sub("trajectory", "poly", times=[0.0, 5.0]), "[trajectory.poly]"),
    ("controller-key", _set_sub("controllers", "ctc", gain=1.0), "[controllers.ctc]"),
    ("controller-value", _set_sub("controllers", "smc", switching="cube"),
     "[controllers.smc] switching"),
    # simulate runs --t-final 0.05 s: 5e8 steps; the others the scenario's 200 s
    ("too-many-steps", _set("scenario", dt=1e-10, sample_time=1e-9, t_final=200.0),
     "dt, sample_time"),
    # simulate: 5e7 steps in 0.05 s (it streams its logs, so its memory stays under
    # the limit wherever its steps do); the others: too many steps
    ("too-much-work", _set("scenario", dt=1e-9, sample_time=1e-9, t_final=300.0),
     "--max-"),
    ("kind-capture", _set("scenario", kind="capture"), "kind"),
]


TRACKING_OPTIONS = [c for c in SCENARIO_OPTIONS if c[0] != "mission"]


@pytest.mark.parametrize("command, option", TRACKING_OPTIONS,
                         ids=[f"{c}{o or ''}" for c, o in TRACKING_OPTIONS])
@pytest.mark.parametrize("case, edit, culprit", TRACKING_KEY_CASES,
                         ids=[c for c, _, _ in TRACKING_KEY_CASES])
def test_bad_tracking_key(tmp_path, capsys, command, option, case, edit, culprit):
    path = write_edited(tmp_path / "edited.toml", edit)
    check(tmp_path, with_scenario(command, str(path), option), [str(path), culprit], capsys)


CAPTURE_KEY_CASES = [
    ("unknown-key", _set("debris", colour="grey"), "[debris] unknown key 'colour'"),
    ("huge-int", _set("debris", mass=10 ** 400), "[debris] mass"),
    ("frames", _set("animation", frames=100000), "[animation] frames"),
    ("gif-memory", _set("animation", frames=1000, px_per_m=1000.0), "[animation] frames"),
    ("gif-too-wide", lambda d: (d["animation"].update(px_per_m=1000.0),
                                d["debris"].update(velocity=[5.0, 0.0])), "px_per_m"),
    ("dt-over-sample-time", _set("scenario", dt=0.01, sample_time=0.001),
     "[scenario] sample_time"),
    ("capture-time", _set("approach", t_capture=0.0015), "[approach] t_capture"),
    ("too-many-steps", _set("scenario", dt=1e-7, sample_time=1e-6),
     "[approach] t_capture"),
    ("unreachable", _set("debris", centre=[20.0, 0.7]), "[debris] centre"),
    ("limits-crossed", _set("limits", lower_deg=[10.0, -170.0], upper_deg=[0.0, 170.0]),
     "[limits] lower_deg[0]"),
    ("kind-tracking", _set("scenario", kind="tracking"), "kind"),
]


@pytest.mark.parametrize("case, edit, culprit", CAPTURE_KEY_CASES,
                         ids=[c for c, _, _ in CAPTURE_KEY_CASES])
def test_bad_capture_key(tmp_path, capsys, case, edit, culprit):
    path = write_edited(tmp_path / "edited.toml", edit, "capture")
    check(tmp_path, with_scenario("mission", str(path)), [str(path), culprit], capsys)


def test_limits_are_raised_only_by_the_option(tmp_path, capsys):
    """The case refused by default passes the budget check with --max-steps (it
    is then refused by the memory limit, which names its own option: the run
    is streamed, but the chattering spectrum's bins at a cut-off of 1 MHz are
    not)."""
    def edit(doc):
        _set("scenario", dt=1e-7, sample_time=1e-7, t_final=200.0)(doc)
        _set("metrics", hf_cutoff=1e6)(doc)

    path = write_edited(tmp_path / "s.toml", edit)
    argv = ["simulate", "--scenario", str(path), "--out", "out"]
    line = check(tmp_path, argv, ["--max-steps"], capsys)
    assert "RK4 steps" in line
    line = check(tmp_path, argv + ["--max-steps", "1e10"], ["--max-memory"], capsys)
    assert "logged samples" in line


def test_tracking_file_name_in_a_mission_names_the_kind(tmp_path, capsys):
    path = tmp_path / "track.toml"
    path.write_text(dump_toml(raw("paper")))
    check(tmp_path, ["mission", str(path)], [str(path), "kind"], capsys)


# -- robot: URDF files ------------------------------------------------------------------

INERTIAL = ('<inertial><mass value="{m}"/><inertia ixx="1" iyy="1" izz="1" ixy="0" '
            'ixz="0" iyz="0"/></inertial>')
BOMB = ('<?xml version="1.0"?><!DOCTYPE l [<!ENTITY a "aaaaaaaaaa">'
        + "".join(f'<!ENTITY {c} "{("&" + p + ";") * 10}">'
                  for p, c in zip("abcdefg", "bcdefgh"))
        + ']><robot name="&h;"><link name="a"/></robot>')

URDF_CASES = [
    ("missing", None, "cannot read"),
    ("directory", lambda p: p.mkdir(), "cannot read"),
    ("binary", _bytes(b"\x00\xff\xfe"), "cannot read"),
    ("not-xml", _text("robot: yes\n"), "not a valid URDF"),
    ("entity-bomb", _text(BOMB), "not a valid URDF"),
    ("deep", _text("<robot name='r'>" + "<a>" * 50000 + "</a>" * 50000 + "</robot>"),
     "no links"),
    ("too-large", _big, "larger than"),
    ("nan-mass", _text(f'<robot name="r"><link name="a">{INERTIAL.format(m="nan")}'
                       '</link></robot>'), "mass"),
    ("huge-mass", _text(f'<robot name="r"><link name="a">{INERTIAL.format(m="1e999")}'
                        '</link></robot>'), "mass"),
    ("huge-int-mass", _text('<robot name="r"><link name="a">'
                            + INERTIAL.format(m="1" + "0" * 5000) + '</link></robot>'),
     "mass"),
    ("no-links", _text('<robot name="r"></robot>'), "no links"),
    ("twice", _text('<robot name="r"><link name="a"/><link name="a"/></robot>'),
     "defined twice"),
]


@pytest.mark.parametrize("case, make, culprit", URDF_CASES, ids=[c for c, _, _ in URDF_CASES])
def test_bad_urdf(tmp_path, capsys, case, make, culprit):
    path = tmp_path / "hostile.urdf"
    if make:
        make(path)
    check(tmp_path, ["robot", "info", str(path)], [str(path), culprit], capsys)


@pytest.mark.parametrize("argv, culprit", [
    (["robot", "info", "a" * 300 + ".urdf"], "FILE"),
    (["robot", "info", "nul\x00.urdf"], "FILE"),
    (["robot", "info", "paper_2link", "--base", "floating"], "--base"),
    (["robot"], "ACTION"),
    (["robot", "describe", "paper_2link"], "describe"),
])
def test_bad_robot_argument(tmp_path, capsys, argv, culprit):
    check(tmp_path, argv, [culprit], capsys)


def test_a_run_diverging_towards_1e308_still_writes_its_figures(tmp_path, capsys):
    """Exit 1, one line naming the failure, every file written up to it; the
    plots leave out what no axis can hold."""
    def edit(doc):
        doc.setdefault("limits", {})["bound"] = 1e300
        doc["scenario"].update(sample_time=0.05, dt=0.05)
        doc["controllers"]["ctc"].update(kp=[1e5, 1e5], kd=[1e3, 1e3])
    path = write_edited(tmp_path / "diverges.toml", edit)
    assert cli(["simulate", "--scenario", str(path), "--out", "out"]) == 1
    # Kd Ts = 50 > 2: the sample-time check's warning line, then the failure's
    warning, line = capsys.readouterr().err.strip().splitlines()
    assert "warning" in warning and "CTC" in warning and "kd" in warning
    assert "diverged" in line and "predicted it" in line
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == sorted(["metrics.json", "timeseries.csv", "tracking.png", "error.png",
                            "torque.png"])
    last = (tmp_path / "out" / "timeseries.csv").read_text().splitlines()[-1]
    assert max(abs(float(v)) for v in last.split(",")) > 1e100
    assert stages(tmp_path) == []
