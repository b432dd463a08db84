"""The hostile-input corpus of ``spacearm campaign`` (the contract of
``test_hostile_cli.py``): exit code 2, exactly one line on stderr naming the
culprit (the option, or the file and the key), no traceback, and nothing
under the test's directory changed: no output directory, no staging
directory.  Every case fails before any simulation."""

from __future__ import annotations

import os
from pathlib import Path

import hostile
import pytest
from hostile import cli

GOOD = """
[campaign]
name = "good"
scenario = "paper-1khz"
controllers = ["ctc"]
samples = 2
seed = 1

[vary]
"scenario.t_final" = { dist = "fixed", value = 0.05 }
"plant.mass_scale" = { dist = "uniform", low = 0.8, high = 1.2 }

[success]
rmse = { max = 0.1 }
"""


def check(tmp_path: Path, argv: list[str], culprits: list[str], capsys) -> str:
    return hostile.check(tmp_path, argv, culprits, capsys,
                         prefix="spacearm campaign: error: ")


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


@pytest.fixture
def good(tmp_path):
    p = tmp_path / "good.toml"
    p.write_text(GOOD)
    return p


def _edit(old: str, new: str):
    def make(path: Path):
        assert old in GOOD, old
        path.write_text(GOOD.replace(old, new))
    return make


def _vary(line: str):
    return _edit("[success]", line + "\n\n[success]")


def _text(text: str):
    return lambda path: path.write_text(text)


FILE_CASES = [
    # keys that cannot vary
    ("not-in-scenario", _vary('"plant.colour" = { dist = "uniform", low = 0, high = 1 }'),
     "[vary] 'plant.colour'"),
    ("section-not-in-scenario", _vary('"warp.speed" = { dist = "uniform", low = 0, high = 1 }'),
     "[vary] 'warp.speed'"),
    ("a-table", _vary('"plant" = { dist = "uniform", low = 0, high = 1 }'), "[vary] 'plant'"),
    ("string-key", _vary('"plant.model" = { dist = "choice", values = [0, 1] }'),
     "[vary] 'plant.model'"),
    ("reference-selector", _vary('"scenario.trajectory" = { dist = "choice", values = [1] }'),
     "[vary] 'scenario.trajectory'"),
    ("shared-dt", _vary('"scenario.dt" = { dist = "uniform", low = 1e-4, high = 1e-3 }'),
     "[vary] 'scenario.dt'"),
    ("shared-reference", _vary('"trajectory.sine.period" = { dist = "uniform", low = 5, '
                               'high = 10 }'), "[vary] 'trajectory.sine.period'"),
    ("owned-seed", _vary('"sensor.seed" = { dist = "choice", values = [1, 2] }'),
     "[vary] 'sensor.seed'"),
    ("bool-key", _vary('"controllers.nsmctc.adapt_gains" = { dist = "choice", values = [0] }'),
     "true or false"),
    ("switching-choice", _vary('"controllers.smc.switching" = { dist = "choice", '
                               'values = [0] }'), "[vary] 'controllers.smc.switching'"),
    # distributions
    ("unknown-dist", _vary('"plant.inertia_scale" = { dist = "cauchy", low = 0, high = 1 }'),
     "[vary] 'plant.inertia_scale' dist"),
    ("missing-param", _edit("low = 0.8, high = 1.2", "low = 0.8"), "high is missing"),
    ("unknown-param", _edit("low = 0.8, high = 1.2", "low = 0.8, high = 1.2, mode = 1"),
     "'mode'"),
    ("wrong-length", _edit("low = 0.8, high = 1.2", "low = [0.8, 0.8, 0.8], high = 1.2"),
     "[vary] 'plant.mass_scale' low"),
    ("low-above-high", _edit("low = 0.8, high = 1.2", "low = 1.2, high = 0.8"), "low <= high"),
    ("out-of-range", _edit("low = 0.8, high = 1.2", "low = -1.0, high = 1.2"),
     "[vary] 'plant.mass_scale'"),
    # mass_scale > 0: a normal of std 0.2 about 1 reaches 0 within 8 std
    ("unbounded-normal", _edit('dist = "uniform", low = 0.8, high = 1.2',
                               'dist = "normal", mean = 1.0, std = 0.2'), "truncate"),
    ("lognormal-bounded", _edit('dist = "uniform", low = 0.8, high = 1.2',
                                'dist = "lognormal", mu = 0.0, sigma = 0.1'), "lognormal"),
    ("int-key-uniform", _vary('"sensor.delay" = { dist = "uniform", low = 0, high = 3 }'),
     "[vary] 'sensor.delay'"),
    ("int-key-fraction", _vary('"sensor.delay" = { dist = "choice", values = [0, 1.5] }'),
     "[vary] 'sensor.delay' values[1]"),
    ("string-value", _edit("low = 0.8", 'low = "small"'), "[vary] 'plant.mass_scale' low"),
    ("nan-value", _edit("low = 0.8", "low = nan"), "[vary] 'plant.mass_scale' low"),
    ("huge-int", _edit("low = 0.8", "low = 1" + "0" * 400), "[vary] 'plant.mass_scale' low"),
    ("not-a-table", _edit('{ dist = "uniform", low = 0.8, high = 1.2 }', "3"),
     "[vary] 'plant.mass_scale'"),
    ("empty-choice", _vary('"sensor.delay" = { dist = "choice", values = [] }'), "values"),
    ("bad-weights", _vary('"sensor.delay" = { dist = "choice", values = [0, 1], '
                          'weights = [0, 0] }'), "weights"),
    ("fixed-refused-by-schema", _edit("value = 0.05", "value = -1.0"), "t_final"),
    # [campaign]
    ("no-campaign-table", _text("[vary]\n"), "[campaign]"),
    ("unknown-section", _edit("[success]", "[warp]\nx = 1\n[success]"), "[warp]"),
    ("unknown-key", _edit("seed = 1", "seed = 1\ncolour = 2"), "[campaign] 'colour'"),
    ("no-scenario", _edit('scenario = "paper-1khz"', ""), "[campaign] 'scenario'"),
    ("missing-scenario-file", _edit('"paper-1khz"', '"nowhere.toml"'), "nowhere.toml"),
    ("bad-scenario-file", lambda p: (p.write_text(GOOD.replace('"paper-1khz"', '"bad.toml"')),
                                     (p.parent / "bad.toml").write_text("[scenario]\ndt = -1\n")),
     "[scenario] dt"),
    ("unknown-controller", _edit('["ctc"]', '["ctc", "lqr"]'), "[campaign] 'controllers'"),
    ("repeated-controller", _edit('["ctc"]', '["ctc", "ctc"]'), "[campaign] 'controllers'"),
    ("zero-samples", _edit("samples = 2", "samples = 0"), "[campaign] 'samples'"),
    ("samples-float", _edit("samples = 2", "samples = 2.5"), "[campaign] 'samples'"),
    ("negative-seed", _edit("seed = 1", "seed = -1"), "[campaign] 'seed'"),
    # [success]
    ("unknown-metric", _edit("rmse = { max = 0.1 }", "speed = { max = 1 }"),
     "[success] 'speed'"),
    ("bound-not-table", _edit("rmse = { max = 0.1 }", "rmse = 0.1"), "[success] 'rmse'"),
    ("bound-bad-key", _edit("rmse = { max = 0.1 }", "rmse = { below = 0.1 }"),
     "[success] 'rmse'"),
    ("bound-length", _edit("rmse = { max = 0.1 }", "rmse = { max = [0.1, 0.1, 0.1] }"),
     "[success] 'rmse' max"),
    # files
    ("syntax", _text("[campaign\n"), "not valid TOML"),
    ("binary", lambda p: p.write_bytes(b"\x00\xff\xfe"), "UTF-8"),
    ("deep", _text("[campaign]\nx = " + "[" * 5000 + "]" * 5000 + "\n"), "nested too deeply"),
    ("too-large", lambda p: open(p, "wb").truncate(17 * 1024 ** 2), "larger than"),
]


@pytest.mark.parametrize("case, make, culprit", FILE_CASES, ids=[c for c, _, _ in FILE_CASES])
def test_bad_campaign_file(tmp_path, capsys, case, make, culprit):
    path = tmp_path / "c.toml"
    make(path)
    check(tmp_path, ["campaign", str(path), "--out", "out"], [str(path), culprit], capsys)


def test_missing_campaign_file(tmp_path, capsys):
    check(tmp_path, ["campaign", "missing.toml", "--out", "out"], ["missing.toml"], capsys)
    check(tmp_path, ["campaign", "not-a-campaign", "--out", "out"],
          ["'not-a-campaign' is neither", "robustness"], capsys)


OPTION_CASES = [
    (["--samples", "0"], "--samples"), (["--samples", "1e3"], "--samples"),
    (["--samples", "x"], "--samples"), (["--seed", "-1"], "--seed"),
    (["--chunk", "0"], "--chunk"), (["--workers", "0"], "--workers"),
    (["--backend", "mpi"], "--backend"),
    (["--workers", "2"], "--workers"), (["--scheduler", "tcp://x:1"], "--scheduler"),
    (["--dashboard"], "--dashboard"),
    (["--backend", "dask", "--scheduler", "nowhere"], "--scheduler"),
    (["--backend", "dask", "--scheduler", "tcp://a:1", "--workers", "2"], "--workers"),
    (["--max-steps", "0"], "--max-steps"), (["--max-memory", "lots"], "--max-memory"),
    (["--max-steps", "10"], "--max-steps"),            # above the limit: refused
    (["--max-memory", "1K"], "--max-memory"),
    (["--chunk", "2", "--max-memory", "10K"], "--chunk"),
    (["--resume"], "--resume"),                         # no such directory
]


@pytest.mark.parametrize("extra, culprit", OPTION_CASES,
                         ids=[" ".join(e)[:30] for e, _ in OPTION_CASES])
def test_bad_option(tmp_path, capsys, good, extra, culprit):
    check(tmp_path, ["campaign", str(good), "--out", "out"] + extra, [culprit], capsys)


def test_an_existing_directory_is_never_touched(tmp_path, capsys, good):
    for make in (lambda p: p.mkdir(), lambda p: p.write_text("data"),
                 lambda p: (p.mkdir(), (p / "keep.txt").write_text("the user's"))):
        out = tmp_path / "out"
        if out.is_dir():
            import shutil

            shutil.rmtree(out)
        elif out.exists():
            out.unlink()
        make(out)
        check(tmp_path, ["campaign", str(good), "--out", "out"], ["out"], capsys)


def test_resume_needs_a_campaign_there(tmp_path, capsys, good):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "x.txt").write_text("the user's")
    check(tmp_path, ["campaign", str(good), "--out", "out", "--resume"],
          ["--resume", "out"], capsys)


def test_bad_out_path(tmp_path, capsys, good):
    (tmp_path / "a_file").write_text("x")
    for out in ("", "a_file/sub", "x" * 300, "nul\x00byte"):
        check(tmp_path, ["campaign", str(good), "--out", out], ["--out"], capsys)


def test_the_good_file_runs(tmp_path, good):
    """The corpus' base case works (so that each case fails for its own reason)."""
    assert cli(["campaign", str(good), "--out", "out"]) == 0
    assert os.path.isfile("out/samples.parquet")


def test_a_normal_far_from_the_keys_bounds_is_truncated_there(tmp_path, good):
    """A normal on a bounded key with no low/high is accepted when the bounds lie
    beyond 8 standard deviations (mass_scale > 0, mean 1, std 0.1: 10 std), truncated
    at the key's bounds, and summary.json says so."""
    import json

    from spacearm.campaign import load_campaign

    path = tmp_path / "far.toml"
    path.write_text(good.read_text().replace('dist = "uniform", low = 0.8, high = 1.2',
                                             'dist = "normal", mean = 1.0, std = 0.1'))
    camp = load_campaign(path)
    (p,) = [p for p in camp.params if p.key == "plant.mass_scale"]
    assert p.args["truncated_at_key_bounds"][0] == 0.0 and 0.0 < p.args["low"][0] < 1e-300
    assert cli(["campaign", str(path), "--out", "far"]) == 0
    summary = json.loads(Path("far/summary.json").read_text())
    assert "plant.mass_scale" in summary["truncated_at_key_bounds"]
