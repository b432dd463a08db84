"""The documentation site and its executable tutorials.

* The site (``mkdocs.yml``, ``docs/``) builds with warnings as errors
  (``mkdocs build --strict``: broken links and anchors, a tutorial's missing
  snippet file, a docstring that does not parse are all errors).
* Every tutorial is a script of ``examples/tutorials/`` that its page
  includes verbatim (``--8<--``); each is run here as a user runs it, and what
  it prints is checked against physics (momentum conservation on a free
  base, through the grasp) or recomputed from its own raw output (the
  campaign's verdicts from its per-sample metrics).
* Every ``spacearm`` command quoted in the README and the docs parses with
  the command line's parser (no stale option or choice), and every shell
  block's commands and every ``python`` block run as written, in a reader's
  directory, except the few marked ``<!-- not-run: REASON -->`` (a whole
  block) or ``<!-- not-run "COMMAND": REASON -->`` right before their block,
  each with its reason (a long run, a background process, the reader's own
  file); a command quoted on several pages runs once.

The tutorials reuse kernels other test files compile (the paper's arm with
CTC and NSMCTC, a spatial tree with CTC, the capture with CTC).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIALS = ROOT / "examples" / "tutorials"


def _run(argv: list[str], cwd: Path = ROOT, timeout: float = 600) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{argv}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    _run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
          str(tmp_path / "site")])
    site = tmp_path / "site"
    api = (site / "api" / "index.html").read_text(encoding="utf-8")
    # the API reference is generated from the docstrings
    for name in ("spacearm.Robot.from_urdf", "spacearm.simulate", "spacearm.scenarios.run",
                 "spacearm.campaign.load"):
        assert f'id="{name}"' in api, name
    # the tutorials hold their scripts (the snippets were included)
    page = (site / "tutorials" / "urdf-free-base" / "index.html").read_text(encoding="utf-8")
    assert "my_arm.urdf" in page and "momentum" in page


def test_every_tutorial_page_includes_its_script():
    pages = {p.stem: p.read_text(encoding="utf-8") for p in (DOCS / "tutorials").glob("*.md")}
    scripts = sorted(p.name for p in TUTORIALS.glob("*.py"))
    included = {m for text in pages.values()
                for m in re.findall(r'--8<-- "examples/tutorials/([^"]+)"', text)}
    assert set(scripts) <= included, set(scripts) - included
    assert set(pages) == {"urdf-free-base", "campaign", "rl-residual", "paper", "capture"}


def _numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", line)]


def test_tutorial_urdf_on_a_free_base():
    out = _run([sys.executable, str(TUTORIALS / "urdf_free_base.py")]).stdout
    assert "n_joints=3, nq=10, nv=9" in out       # 3 joints + a free base (7 + 6)
    assert "completed" in out
    line = next(x for x in out.splitlines() if x.startswith("base moved"))
    moved_mm = float(re.search(r"moved ([\d.]+) mm", line).group(1))
    lin, ang = map(float, re.search(r"([-+\d.e]+) kg m/s, ([-+\d.e]+) kg m\^2/s", line).groups())
    # nothing pushes the system: its momentum stays zero, so the base recoils
    assert moved_mm > 0.1
    assert lin < 1e-9 and ang < 1e-9
    # the total mass is the URDF's: 150 + 6 + 4 + 1 kg
    assert "total mass 161.0 kg" in out


def test_tutorial_urdf_from_the_command_line(tmp_path):
    info = _run([sys.executable, "-m", "spacearm", "robot", "info",
                 str(TUTORIALS / "my_arm.urdf"), "--base", "free"]).stdout
    for joint in ("shoulder_yaw", "elbow_pitch", "wrist_pitch"):
        assert joint in info
    import json

    for argv, out in (
            (["--scenario", str(TUTORIALS / "my_arm.toml")], tmp_path / "scenario"),
            (["--robot", str(TUTORIALS / "my_arm.urdf"), "--base", "free",
              "--setpoint-deg", "15,20,-10", "--t-final", "1"], tmp_path / "robot")):
        _run([sys.executable, "-m", "spacearm", "simulate", *argv, "--controller", "ctc",
              "--out", str(out)])
        metrics = json.loads((out / "metrics.json").read_text())
        assert "completed" in json.dumps(metrics)
        # no external force on the free base: the momentum does not drift
        assert metrics["momentum_drift_linear"] < 1e-9
        assert metrics["momentum_drift_angular"] < 1e-9
        assert 0 < metrics["base_attitude_peak"] < 0.5     # the base recoils, and turns
        assert (out / "base.png").is_file()


def test_tutorial_campaign_verdicts_follow_from_its_metrics(tmp_path):
    pytest.importorskip("pandas")
    import tomllib

    out_dir = tmp_path / "camp"
    out = _run([sys.executable, str(TUTORIALS / "campaign.py"), str(out_dir)]).stdout
    assert "8 rows" in out
    from spacearm.campaign import load

    samples, summary = load(out_dir)
    spec = tomllib.loads((TUTORIALS / "campaign.toml").read_text())
    bound_rmse = spec["success"]["rmse"]["max"]
    bound_tau = spec["success"]["peak_torque"]["max"]
    rmse = samples[[c for c in samples.columns if re.fullmatch(r"rmse_\d+", c)]].to_numpy()
    tau = samples[[c for c in samples.columns if re.fullmatch(r"peak_torque_\d+", c)]].to_numpy()
    assert rmse.shape == (8, 2) and tau.shape == (8, 2)
    ok = (samples["status"] == "completed").to_numpy() if "status" in samples else True
    expected = ok & (rmse <= bound_rmse).all(axis=1) & (tau <= bound_tau).all(axis=1)
    np.testing.assert_array_equal(samples["success"].to_numpy(), expected)
    assert summary["controllers"]["ctc"]["success_rate"] == pytest.approx(expected.mean())
    # the dispersed masses are within the file's bounds
    m = samples[[c for c in samples.columns if c.startswith("plant.mass_scale")]].to_numpy()
    assert m.shape == (8, 2) and (m >= 0.7).all() and (m <= 1.3).all()


def test_tutorial_rl_residual():
    pytest.importorskip("gymnasium")
    out = _run([sys.executable, str(TUTORIALS / "rl_residual.py")]).stdout
    lines = [x for x in out.splitlines() if "RMSE" in x]
    assert len(lines) == 2 and all("completed" in x for x in lines)
    alone, residual = (_numbers(x.split("RMSE [rad]")[1]) for x in lines)
    # the residual acts: the error of the heavier link 2 changes
    assert residual[1] < alone[1]


def test_tutorial_paper():
    out = _run([sys.executable, str(TUTORIALS / "paper.py")]).stdout
    rows = {x.split()[0]: _numbers(x.split("RMSE [rad]")[1].split(",")[0])
            for x in out.splitlines() if "RMSE" in x}
    assert set(rows) == {"ctc", "nsmctc"}
    # on the uncertain plant NSMCTC's adaptation beats CTC on both joints
    assert all(n < c for n, c in zip(rows["nsmctc"], rows["ctc"]))


def test_tutorial_capture():
    out = _run([sys.executable, str(TUTORIALS / "capture.py")]).stdout
    assert "phase reached: done; success: True" in out
    line = next(x for x in out.splitlines() if x.startswith("momentum through the impact"))
    lin, ang = _numbers(line.split(":", 1)[1])
    assert lin < 1e-10 and ang < 1e-10


def _commands(path: Path) -> list[list[str]]:
    """The ``spacearm`` commands of a page's ``sh`` blocks, comments cut."""
    text = path.read_text(encoding="utf-8")
    found = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            for part in line.split("&&"):
                part = part.split(" #")[0].strip()
                if part.startswith("spacearm "):
                    found.append(shlex.split(part)[1:])
    return found


ALL_PAGES = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


def test_every_quoted_command_parses():
    from spacearm.cli import build_parser

    parser = build_parser()
    seen = 0
    for page in ALL_PAGES:
        for argv in _commands(page):
            if argv in (["--help"], ["--version"]):
                continue
            try:
                parser.parse_args(argv)
            except SystemExit as exc:   # argparse's error: a stale option or choice
                pytest.fail(f"{page.relative_to(ROOT)}: spacearm {shlex.join(argv)}: "
                            f"does not parse (exit {exc.code})")
            seen += 1
    assert seen >= 25


def test_no_two_quoted_commands_write_to_the_same_folder():
    """A reader who runs the pages' commands one after the other loses no
    results: two different commands never share an ``--out`` (``--resume``
    continues its own campaign's folder)."""
    writers: dict[str, set[str]] = {}
    for page in ALL_PAGES:
        for argv in _commands(page):
            if "--out" in argv and "--resume" not in argv:
                out = argv[argv.index("--out") + 1]
                writers.setdefault(out, set()).add(shlex.join(argv))
    shared = {out: cmds for out, cmds in writers.items() if len(cmds) > 1}
    assert not shared, shared


def test_the_campaign_file_of_the_docs_is_within_the_limits(tmp_path):
    """docs/campaigns.md's example campaign loads and is not refused for its
    steps or memory under the default limits."""
    from spacearm.campaign import load_campaign
    from spacearm.cli import build_parser
    from spacearm.commands import campaign as command

    text = (DOCS / "campaigns.md").read_text(encoding="utf-8")
    blocks = [b for b in re.findall(r"```toml\n(.*?)```", text, flags=re.S)
              if b.lstrip().startswith("[campaign]")]
    assert blocks
    for i, block in enumerate(blocks):
        path = tmp_path / f"example{i}.toml"
        path.write_text(block, encoding="utf-8")
        camp = load_campaign(path)
        args = build_parser().parse_args(["campaign", str(path), "--out", str(tmp_path / "o")])
        one, keys = command._costs(camp)
        chunk = command._chunk_size(args, camp, one)
        command._check_budget(args, camp, one, keys, camp.samples, chunk)   # raises if refused


# -- every command and code block of the README and the docs runs as written ------------

SHELL = ("sh", "bash", "shell", "console")
MAX_NOT_RUN = 12   # the few blocks and commands that do not run here, each with its reason
_MARKER = re.compile(r'not-run(?: "([^"]+)")?:\s*(.*)', re.S)


def _blocks(path: Path) -> list[dict]:
    """The fenced blocks of a page: language, body, line, and the ``not-run``
    markers of the HTML comments right before it: ``<!-- not-run: REASON -->``
    (the whole block) or ``<!-- not-run "COMMAND PREFIX": REASON -->`` (its
    commands that start so)."""
    text = path.read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"^```(\w*)\n(.*?)^```", text, flags=re.S | re.M):
        before = text[:m.start()].rstrip()
        markers, run_in = [], None
        while before.endswith("-->"):
            start = before.rfind("<!--")
            comment = before[start + 4:-3].strip()
            note = _MARKER.fullmatch(comment)
            if note:
                markers.append((note.group(1), " ".join(note.group(2).split())))
            elif comment.startswith("run-in:"):
                run_in = comment.split(":", 1)[1].split()[0]
            before = before[:start].rstrip()
        out.append({"page": path, "line": text[:m.start()].count("\n") + 1,
                    "lang": m.group(1), "body": m.group(2), "not_run": markers,
                    "run_in": run_in})
    return out


def _spacearm_lines(body: str) -> list[str]:
    """The ``spacearm`` commands of a shell block (``&&`` chains split)."""
    return [part.strip() for ln in body.splitlines() for part in ln.split("&&")
            if part.strip().startswith("spacearm ")]


def _skipped(block: dict, line: str) -> bool:
    return any(prefix is None or line.strip().startswith(prefix)
               for prefix, _ in block["not_run"])


ALL_BLOCKS = [b for page in ALL_PAGES for b in _blocks(page)]
SHELL_BLOCKS = [b for b in ALL_BLOCKS if b["lang"] in SHELL and _spacearm_lines(b["body"])]
PYTHON_BLOCKS = [b for b in ALL_BLOCKS if b["lang"] == "python"
                 and not b["body"].lstrip().startswith("--8<--")]


def _id(block: dict) -> str:
    return f"{block['page'].relative_to(ROOT)}:{block['line']}"


def test_the_blocks_that_do_not_run_say_why_and_are_few():
    markers = [(b, prefix, why) for b in ALL_BLOCKS for prefix, why in b["not_run"]]
    # few: counted once per command (a command quoted on three pages is marked on each)
    distinct = {prefix or _id(b) for b, prefix, _ in markers}
    assert 0 < len(distinct) <= MAX_NOT_RUN, sorted(distinct)
    for b, prefix, why in markers:
        assert len(why) >= 20, f"{_id(b)}: not-run needs a reason"
        for name in re.findall(r"tests/test_\w+\.py", why):   # "runs in tests/test_x.py"
            assert (ROOT / name).is_file(), f"{_id(b)}: not-run names a missing {name}"
        assert b["lang"] in (*SHELL, "python"), _id(b)
        if prefix is not None:   # no stale marker: it names a command of its block
            assert any(ln.strip().startswith(prefix) for ln in _spacearm_lines(b["body"])), \
                f"{_id(b)}: not-run {prefix!r} names no command of the block"
    assert len(SHELL_BLOCKS) >= 10 and len(PYTHON_BLOCKS) >= 6


@pytest.fixture(scope="module")
def reader(tmp_path_factory):
    """A reader's working directory: the repository's examples beside it, the
    installed ``spacearm`` and ``python`` first on the PATH; every command
    writes into it.  ``ran`` holds the commands already run (the pages quote
    some of them more than once: each runs once)."""
    home = tmp_path_factory.mktemp("reader")
    (home / "examples").symlink_to(ROOT / "examples")
    path = [str(Path(sys.executable).parent), os.environ["PATH"]]
    if not shutil.which("spacearm", path=path[0]):   # not installed (PYTHONPATH=src): a shim
        shim = home / ".bin"
        shim.mkdir()
        (shim / "spacearm").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m spacearm "$@"\n')
        (shim / "spacearm").chmod(0o755)
        (shim / "python").symlink_to(sys.executable)
        path.insert(0, str(shim))
    env = dict(os.environ, MPLBACKEND="Agg", PATH=os.pathsep.join(path))
    return SimpleNamespace(home=home, env=env, ran=set())


@pytest.mark.parametrize("block", SHELL_BLOCKS, ids=_id)
def test_every_shell_block_runs_as_written(block, reader):
    """Each ``spacearm`` command of a page's shell blocks runs as written (with
    the other lines of its block, such as the ``cp`` that makes its file), in
    the reader's directory, and exits 0."""
    if any(prefix is None for prefix, _ in block["not_run"]):
        pytest.skip(block["not_run"][0][1])
    lines = []
    for line in block["body"].splitlines():
        command = line.split(" #")[0].strip()
        if not command or command.startswith("#") or _skipped(block, command):
            continue
        if command.startswith("spacearm "):
            if command in reader.ran:
                continue
            reader.ran.add(command)
        lines.append(command)
    if not any(ln.startswith("spacearm ") for ln in lines):
        pytest.skip("every command of the block ran already")
    script = "set -e\n" + "\n".join(lines) + "\n"
    proc = subprocess.run(["bash", "-c", script], cwd=reader.home, env=reader.env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (f"{_id(block)}:\n{script}exit {proc.returncode}\n"
                                  f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")


@pytest.mark.parametrize("block", PYTHON_BLOCKS, ids=_id)
def test_every_python_block_runs_as_written(block, reader):
    """The README's and every docs page's ``python`` blocks (beside the
    tutorials' scripts, which their pages include) run as written, from the
    reader's directory (``<!-- run-in: example-robot-data -->``: from that
    package's robots directory, where the block's paths start)."""
    if block["not_run"]:
        pytest.skip(block["not_run"][0][1])
    cwd = reader.home
    if block["run_in"] is not None:   # <!-- run-in: example-robot-data -->: its robots
        assert block["run_in"] == "example-robot-data", _id(block)
        from support.corpus import corpus_dir

        cwd = corpus_dir()
        if cwd is None:
            pytest.skip("example-robot-data (a test extra) is not installed")
    script = reader.home / f"block_{block['page'].stem}_{block['line']}.py"
    script.write_text(block["body"], encoding="utf-8")
    proc = subprocess.run([sys.executable, str(script)], cwd=cwd, env=reader.env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (f"{_id(block)}:\n{block['body']}\n"
                                  f"{proc.stderr[-2000:]}")
