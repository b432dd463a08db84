"""Results in a notebook: SimResult.to_dataframe / plot, spacearm.campaign.load,
integer keys in samples.parquet, units and clipped scatters in campaign reports.

Numbers come from outside the code under test: the CLI's timeseries.csv read
with pandas, the free-floating base's centre of mass (momentum conservation),
pandas' and pyarrow's own readers of samples.parquet, SciPy's binomtest.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hostile import cli, one_line
from scipy import stats as sps

import spacearm as sa
from spacearm.campaign import load
from spacearm.campaign import report as creport
from spacearm.campaign import stats as cstats
from spacearm.campaign.units import label, unit
from spacearm.commands.simulate import csv_header
from spacearm.validation import SpacearmError


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


# -- SimResult.to_dataframe / plot ---------------------------------------------------------

def test_dataframe_holds_the_cli_time_series(tmp_path):
    """The CLI's timeseries.csv, read by pandas, equals the DataFrame of the same
    scenario run from Python (to the CSV's 10 digits)."""
    from spacearm.scenarios import load_scenario, run

    assert cli(["simulate", "--controller", "ctc", "--t-final", "0.05", "--out", "o"]) == 0
    csv = pd.read_csv("o/timeseries.csv")
    r = run(load_scenario("paper"), "ctc", t_final=0.05)
    df = r.to_dataframe()
    assert df.index.name == "t" and len(df) == len(csv)
    assert list(csv.columns) == list(csv_header(2))
    np.testing.assert_allclose(df.index.to_numpy(), csv["t"], rtol=1e-9, atol=1e-12)
    for col in csv.columns[1:]:
        np.testing.assert_allclose(df[col].to_numpy(), csv[col], rtol=1e-8, atol=1e-12,
                                   err_msg=col)
    assert df.attrs["units"]["q1"] == "rad" and df.attrs["units"]["tau2"] == "N m"
    assert df.attrs["status"] == "completed" and df.attrs["success"] is True
    # a DataFrame round-trips through CSV as pandas writes it
    df.to_csv(tmp_path / "df.csv")
    back = pd.read_csv(tmp_path / "df.csv", index_col="t")
    np.testing.assert_allclose(back.to_numpy(), df.to_numpy(), rtol=1e-15)


def test_free_base_columns_keep_the_centre_of_mass():
    """On the planar free-floating arm the base columns (x0, y0, th0) and the
    joints give a centre of mass that stays where it started (no external
    force, zero momentum): the columns are the base's pose."""
    plant = sa.FreeFloatingArm()
    ctrl = sa.CTC(model=plant, sample_time=1e-3)
    r = sa.simulate(plant, ctrl, sa.Sine.paper(), 1.0, 1e-3, log_every=50)
    df = r.to_dataframe()
    for col in ("x0", "y0", "th0", "xd0", "yd0", "thd0"):
        assert col in df.columns
    assert df.attrs["units"]["x0"] == "m" and df.attrs["units"]["thd0"] == "rad/s"
    coms = [plant.center_of_mass(np.r_[row.x0, row.y0, row.th0, row.q1, row.q2])
            for row in df.itertuples()]
    assert abs(df["th0"]).max() > 1e-3                 # the base did move
    np.testing.assert_allclose(np.ptp(np.array(coms)[:, :2], axis=0), 0.0, atol=1e-9)


def test_plot_returns_a_figure_with_units_per_joint_type(tmp_path):
    urdf = """<robot name="rp">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.25 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="turn" type="revolute"><parent link="base"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.4" effort="50" velocity="1"/></joint>
</robot>"""
    robot = sa.Robot.from_urdf_string(urdf)
    r = sa.simulate(robot, sa.CTC(model=robot, sample_time=1e-3), sa.SetPoint(q=(0.2, 0.1)),
                    0.2, 1e-3, start="rest")
    fig = r.plot(label="CTC")
    assert len(fig.axes) == 6
    labels = [a.get_ylabel() for a in fig.axes]
    assert labels == ["q1 [deg]", "e1 [deg]", "τ1 [N m]", "q2 [m]", "e2 [m]", "F2 [N]"]
    # the drawn line is the logged position, in those units
    line = fig.axes[3].get_lines()[1]
    np.testing.assert_allclose(line.get_ydata(), r.q[:, 1])
    np.testing.assert_allclose(fig.axes[0].get_lines()[1].get_ydata(), np.degrees(r.q[:, 0]))
    fig.savefig(tmp_path / "run.png")
    df = r.to_dataframe()
    assert df.attrs["units"]["q2"] == "m" and df.attrs["units"]["qd2"] == "m/s"
    assert df.attrs["units"]["tau2"] == "N" and df.attrs["units"]["q1"] == "rad"


# -- campaigns ----------------------------------------------------------------------------

CAMPAIGN = """
[campaign]
name = "nb"
scenario = "paper-1khz"
controllers = ["ctc"]
samples = 6
seed = 5

[vary]
"scenario.t_final"      = { dist = "fixed", value = 0.3 }
"sensor.delay"          = { dist = "choice", values = [0, 1, 3] }
"disturbance.amplitude" = { dist = "uniform", low = -1.0, high = 1.0 }

[success]
rmse = { max = 0.05 }
"""


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    (root / "nb.toml").write_text(CAMPAIGN)
    assert cli(["campaign", str(root / "nb.toml"), "--out", str(root / "out")]) == 0
    return root / "out"


def test_load_gives_the_samples_and_the_summary(finished):
    samples, summary = load(finished)
    direct = pd.read_parquet(finished / "samples.parquet")
    pd.testing.assert_frame_equal(samples, direct)
    assert summary == json.loads((finished / "summary.json").read_text())
    assert len(samples) == 6 and set(samples["controller"]) == {"ctc"}
    # integer keys stay integers: the parquet schema and the DataFrame
    assert str(pq.read_schema(finished / "samples.parquet").field("sensor.delay").type) == \
        "int64"
    assert samples["sensor.delay"].dtype == np.int64
    assert set(samples["sensor.delay"]) <= {0, 1, 3}
    assert samples["disturbance.amplitude_1"].dtype == np.float64
    # the summary agrees with pandas' own count and SciPy's Wilson interval
    k = int(samples["success"].sum())
    ctc = summary["controllers"]["ctc"]
    assert ctc["successes"] == k and ctc["runs"] == 6
    ci = sps.binomtest(k, 6).proportion_ci(method="wilson")
    assert ctc["wilson_95"] == pytest.approx([ci.low, ci.high], abs=1e-12)


def test_load_refuses_a_directory_without_results(tmp_path):
    (tmp_path / "half" / "chunks").mkdir(parents=True)
    with pytest.raises(SpacearmError, match="samples.parquet is missing.*--resume"):
        load(tmp_path / "half")
    with pytest.raises(SpacearmError, match="not a directory"):
        load(tmp_path / "nowhere")


def test_report_gives_units_in_every_table(finished):
    html = (finished / "report.html").read_text()
    tables = html.split("<table")[1:]
    assert len(tables) >= 3
    for t in tables:
        head = t.split("</tr>")[0]
        assert "[" in head or "unit" in head, head
    for u in ("rad", "N m", "control samples"):
        assert f"<td class=\"l\">{u}</td>" in html, u
    assert unit("sensor.delay") == "control samples" and unit("rmse_2") == "rad"
    assert unit("disturbance.amplitude_1") == "N m" and unit("debris.spin_deg_s") == "deg/s"
    assert label("peak_torque_1") == "peak_torque_1 [N m]"


def test_scatter_clips_diverged_runs(tmp_path, monkeypatch):
    """A diverged run with a 1e7 N m torque does not stretch the axis: the range is
    that of the other runs, the diverged point drawn on the top edge."""
    rng = np.random.default_rng(1)
    n = 40
    y = rng.uniform(10.0, 20.0, n)
    y[3] = 1e7
    status = np.array(["completed"] * n, dtype=object)
    status[3] = "diverged"
    data = {"controller": np.array(["ctc"] * n, dtype=object), "success": status != "diverged",
            "status": status, "peak_torque_1": y, "sensor.noise_q": rng.uniform(0, 1e-3, n)}
    figs = []
    monkeypatch.setattr(creport, "save", lambda fig, path: figs.append(fig) or path)
    creport._scatter_figure(data, ["ctc"], [("peak_torque_1", "sensor.noise_q", 0.1)],
                            tmp_path / "s.png")
    ax = figs[0].axes[0]
    lo, hi = ax.get_ylim()
    assert ax.get_yscale() == "linear" and hi < 30.0 and lo > 5.0
    tri = [c for c in ax.collections if len(c.get_offsets()) == 1]
    assert tri and lo < tri[0].get_offsets()[0][1] <= hi
    assert "1 diverged" in ax.get_title() and "[N m]" in ax.get_ylabel()
    assert "[rad]" in ax.get_xlabel()
    assert creport.clip_range(np.array([1.0, np.nan, 5.0]), np.array([False, False, True])) \
        == (1.0, 1.0)


def test_campaign_errors_are_prefixed_by_the_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(CAMPAIGN.replace("samples = 6", "samples = 0"))
    assert cli(["campaign", str(bad), "--out", "x"]) == 2
    line = one_line(capsys.readouterr().err)
    assert "CAMPAIGN:" not in line
    assert line.startswith(f"spacearm campaign: error: {bad}: [campaign] 'samples'"), line


# -- Wilson -------------------------------------------------------------------------------

@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (3, 7), (8, 10), (0, 10), (10, 10),
                                  (499, 1000), (1, 100_000)])
def test_wilson_is_scipys(k, n):
    ci = sps.binomtest(k, n).proportion_ci(method="wilson")
    assert cstats.wilson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-14)
    assert all(math.isnan(v) for v in cstats.wilson(0, 0))
