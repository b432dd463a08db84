"""Scenario files: packaged ones load, edited copies load, bad ones fail clearly."""

from __future__ import annotations

import math
import tomllib

import pytest

from spacearm.cli import main
from spacearm.controllers import CTC, NSMCTC
from spacearm.scenarios import SCENARIOS, ScenarioError, load_scenario, run
from spacearm.scenarios.schema import dump_toml

TRACKING = [n for n in SCENARIOS if n.startswith(("paper", "free"))]


@pytest.mark.parametrize("name", TRACKING)
def test_packaged_scenarios_load(name):
    sc = load_scenario(name)
    assert sc.t_final > 0 and sc.sample_time > 0
    assert isinstance(sc.controller("nsmctc"), NSMCTC)


def test_paper_uncertain_differs_from_the_controllers_model():
    sc = load_scenario("paper-uncertain")
    assert sc.plant.two_link.arm.m == pytest.approx((1.0, 1.3))
    assert sc.model.two_link.arm.m == pytest.approx((1.0, 1.0))
    assert sc.disturbance.amplitude == (0.002, 0.2)
    nominal = load_scenario("paper")
    assert nominal.plant.two_link.arm.m == nominal.model.two_link.arm.m


def test_paper_parameters_are_the_papers():
    c = load_scenario("paper").controller("nsmctc")
    assert c.lam1 == (100.0, 100.0) and c.lam2 == (0.05, 0.05)
    assert c.A == (12.5, 15.0) and c.alpha == (0.05, 0.05)
    assert c.k1 == (100.0, 100.0) and c.k2 == (100.0, 100.0)
    assert (c.eta_kp, c.eta_kd, c.eta_lam1, c.eta_lam2) == (0.7, 0.7, 0.7, 0.7)
    ctc = load_scenario("paper").controller("ctc")
    assert isinstance(ctc, CTC) and ctc.kp == (12.5, 12.5) and ctc.kd == (12.5, 12.5)


def test_free_floating_scenario_models():
    sc = load_scenario("free-floating")
    assert sc.plant.base == "planar" and sc.model.base == "planar"
    assert sc.plant.backend.name == "two-link closed form, planar floating base"


def _copy(tmp_path, edit, name="paper"):
    raw = tomllib.loads(SCENARIOS[name].read_text())
    edit(raw)
    path = tmp_path / "edited.toml"
    path.write_text(dump_toml(raw))
    return path


def test_an_edited_copy_loads_and_runs(tmp_path):
    def edit(raw):
        raw["scenario"]["t_final"] = 1.0
        raw["controllers"]["ctc"]["kp"] = [50.0, 60.0]
        raw["plant"]["controller_model"] = "fixed"
    sc = load_scenario(_copy(tmp_path, edit))
    assert sc.controller("ctc").kp == (50.0, 60.0)
    r = run(sc, "ctc")
    assert r.success and r.t[-1] == pytest.approx(1.0)


def test_free_floating_with_fixed_base_model(tmp_path):
    def edit(raw):
        raw["plant"]["controller_model"] = "fixed"
    sc = load_scenario(_copy(tmp_path, edit, "free-floating"))
    assert sc.plant.base == "planar" and sc.model.base == "fixed"
    assert sc.model.two_link.arm.g == 0.0   # no gravity in orbit


@pytest.mark.parametrize("edit, key", [
    (lambda r: r["scenario"].update(t_finl=3.0), "t_finl"),
    (lambda r: r.update(extra={"a": 1}), "[extra]"),
    (lambda r: r["scenario"].update(t_final="long"), "t_final"),
    (lambda r: r["scenario"].update(t_final=math.inf), "t_final"),
    (lambda r: r["scenario"].update(t_final=-1.0), "t_final"),
    (lambda r: r["arm"].update(m=[1.0, -1.0]), "m[1]"),
    (lambda r: r["arm"].update(m=[1.0, 2.0, 3.0]), "m"),
    (lambda r: r["controllers"]["smc"].update(switching="wobble"), "switching"),
    (lambda r: r["controllers"]["ctc"].update(kp=[-1.0, 1.0]), "kp"),
    (lambda r: r["controllers"]["nsmctc"].update(lam2=[0.0, 0.05]), "lam2"),
    (lambda r: r["controllers"]["nsmctc"].update(w0=[0.0] * 3), "w0"),
    (lambda r: r.update(sensor={"delay": 1.5}), "delay"),
    (lambda r: r["scenario"].update(sample_time=0.00014), "sample_time"),
    (lambda r: r["plant"].update(model="floating"), "model"),
])
def test_bad_scenario_names_file_and_key(tmp_path, edit, key):
    path = _copy(tmp_path, edit)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and "\n" not in msg


def test_bad_scenario_through_the_cli(tmp_path, capsys):
    path = _copy(tmp_path, lambda r: r["scenario"].update(t_final=math.nan))
    out = tmp_path / "out"
    code = main(["simulate", "--scenario", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "t_final" in err and str(path) in err
    assert not out.exists() or not any(out.iterdir())


def test_not_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario\nname = ")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="neither a packaged scenario"):
        load_scenario("no-such-scenario")
