"""The packaged capture-3d-dispersions campaign on the campaign machinery
(kind capture-3d), kept small: its [vary] table as packaged, one sample, two
controllers (the joint laws share the flight to the lock).  Checked from
outside the runner: the success rates and their Wilson intervals recomputed
with SciPy's binomtest from the rows of samples.parquet, the Spearman
ranking with SciPy's spearmanr (undefined below three samples), the rows'
sampled values inside the packaged ranges, and the momentum of every held
run conserved (internal torques only)."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from scipy import stats

from spacearm.campaign import CAMPAIGNS, load_campaign

pq = pytest.importorskip("pyarrow.parquet")


def test_the_packaged_campaign_loads_with_its_keys():
    camp = load_campaign("capture-3d-dispersions", samples=3)
    assert camp.kind == "capture-3d" and camp.samples == 3
    keys = {p.key for p in camp.params}
    assert {"scenario.inertia_scale", "target.inertia", "target.rate_deg_s",
            "pose_sensor.noise_pos", "pose_sensor.noise_att_deg", "pose_sensor.latency",
            "scenario.fixture_error", "contact.stiffness"} <= keys
    assert set(camp.controllers) == {"damping", "ctc", "smc", "nsmctc", "impedance"}
    assert "time_to_rigidise" in camp.metrics and "momentum_drift_angular" in camp.metrics


def test_a_small_campaign_reports_wilson_intervals_and_spearman(tmp_path):
    doc = tomllib.loads(CAMPAIGNS["capture-3d-dispersions"].read_text())
    vary = CAMPAIGNS["capture-3d-dispersions"].read_text().split("[vary]")[1].split("[success]")[0]
    path = tmp_path / "small.toml"
    path.write_text('[campaign]\nname = "small-3d"\nscenario = "capture-3d"\n'
                    'controllers = ["ctc", "nsmctc"]\nsamples = 1\nseed = 3\n\n[vary]'
                    + vary + "[success]\ntime_to_rigidise = { max = 7.0 }\n")
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "spacearm", "campaign", str(path), "--out",
                          str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    rows = pq.read_table(out / "samples.parquet").to_pandas()
    summary = json.loads((out / "summary.json").read_text())
    assert len(rows) == 2 and (out / "report.html").stat().st_size > 1000
    for name in ("ctc", "nsmctc"):
        r = rows[rows.controller == name]
        k, n = int(r.success.sum()), len(r)
        c = summary["controllers"][name]
        assert (c["successes"], c["runs"]) == (k, n)
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
        assert c["wilson_95"] == pytest.approx([ci.low, ci.high], abs=1e-12)
        held = r[r.success]
        assert np.all(held.momentum_drift_linear < 1e-9)
        assert np.all(held.momentum_drift_angular < 1e-9)
        # the Spearman ranking of a varied key against a metric, recomputed
        x, y = r["scenario.inertia_scale"].to_numpy(), r["base_attitude_excursion_deg"].to_numpy()
        rho = summary["parameters"]["scenario.inertia_scale"][name]["base_attitude_excursion_deg"]
        ok = np.isfinite(y)
        if ok.sum() >= 3 and np.ptp(x[ok]) > 0 and np.ptp(y[ok]) > 0:
            assert rho == pytest.approx(stats.spearmanr(x[ok], y[ok]).statistic, abs=1e-12)
        else:   # one sample: the rank correlation is undefined, reported as such
            assert rho is None
    # the drawn values inside the packaged ranges
    scale = doc["vary"]["scenario.inertia_scale"]
    assert rows["scenario.inertia_scale"].between(scale["low"], scale["high"]).all()
    lat = doc["vary"]["pose_sensor.latency"]
    assert rows["pose_sensor.latency"].between(lat["low"], lat["high"]).all()
