"""Sampling: a sample's values depend only on (seed, sample index, key).

Each varied key has its own stream: the uniforms of sample ``i`` for key ``k``
are the state of ``numpy.random.SeedSequence([seed, crc32(k), i])`` (a hash,
no generator state carried from one sample to the next), mapped to (0, 1)
and through the distribution's inverse CDF (``scipy.special.ndtri``).  So
the values do not depend on the chunk size, the order in which chunks run,
the number of workers or the backend, and adding a key to a campaign leaves
the values of the others unchanged.  The sensor's noise seed of each sample
comes from the same hash (stream ``crc32("sensor.seed")``), the same for
every controller of the sample (common random numbers: controllers are
compared on the same noise).
"""

from __future__ import annotations

import copy
import zlib
from typing import TYPE_CHECKING

import numpy as np
from scipy import special

if TYPE_CHECKING:   # the campaign's types (spec imports this module: no runtime import)
    from spacearm.campaign.spec import Campaign, Param

SEED_STREAM = zlib.crc32(b"sensor.seed")
MAX_SENSOR_SEED = 2 ** 31 - 2   # the capture schema's bound (it uses seed + 1 after capture)


def set_key(doc: dict, key: str, value) -> None:
    """Set a dotted key in a raw scenario document (tables created as needed)."""
    parts = key.split(".")
    node = doc
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value


def uniforms(seed: int, stream: int, index: int, size: int) -> np.ndarray:
    """``size`` uniforms in (0, 1) of (seed, stream, index): 53-bit midpoints."""
    bits = np.random.SeedSequence([seed, stream, index]).generate_state(size, np.uint64)
    return ((bits >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0 ** -53


def draw(p: Param, seed: int, index: int):
    """The value of ``p`` for sample ``index`` (a float, an int or a list of them)."""
    a = p.args
    if p.dist == "fixed":
        return a["value"]
    if p.dist == "choice":
        u = uniforms(seed, p.stream, index, 1)[0]
        k = min(int(np.searchsorted(a["cdf"], u, side="right")), len(a["cdf"]) - 1)
        v = a["values"][k]
    else:
        u = uniforms(seed, p.stream, index, p.size)
        if p.dist == "uniform":
            v = a["low"] + u * (a["high"] - a["low"])
        elif p.dist == "normal":
            std = a["std"]
            with np.errstate(divide="ignore", invalid="ignore"):
                ca = special.ndtr((a["low"] - a["mean"]) / std)
                cb = special.ndtr((a["high"] - a["mean"]) / std)
                z = special.ndtri(ca + u * (cb - ca))
            v = np.where(std > 0, np.clip(a["mean"] + std * z, a["low"], a["high"]), a["mean"])
        elif p.dist == "lognormal":
            v = np.exp(a["mu"] + a["sigma"] * special.ndtri(u))
        else:
            raise AssertionError(p.dist)
    if p.integer:
        vals = [int(round(float(x))) for x in v]
    else:
        vals = [float(x) for x in v]
    return vals if p.per_joint else vals[0]


def sensor_seed(seed: int, index: int) -> int:
    bits = np.random.SeedSequence([seed, SEED_STREAM, index]).generate_state(1, np.uint64)
    return int(bits[0] % np.uint64(MAX_SENSOR_SEED + 1))


def values(camp: Campaign, index: int) -> dict:
    """Every key's value for sample ``index`` (fixed ones included)."""
    return {p.key: draw(p, camp.seed, index) for p in camp.params}


def row(camp: Campaign, vals: dict) -> dict[str, float | int]:
    """The varied values as columns (per joint: ``key_1`` ...); a whole-number
    key's values stay ``int``."""
    out = {}
    for p in camp.varied:
        v = vals[p.key]
        for col, x in zip(p.columns, v if p.per_joint else [v]):
            out[col] = int(x) if p.integer else float(x)
    return out


def document(camp: Campaign, index: int, vals: dict | None = None) -> dict:
    """The scenario document of sample ``index``: the campaign's scenario with
    the sample's values (and its sensor seed) set."""
    vals = values(camp, index) if vals is None else vals
    doc = copy.deepcopy(camp.scenario_raw)
    for key, v in vals.items():
        set_key(doc, key, copy.deepcopy(v))
    seed_key = "pose_sensor.seed" if camp.kind == "capture-3d" else "sensor.seed"
    set_key(doc, seed_key, sensor_seed(camp.seed, index))
    return doc


def build(camp: Campaign, index: int, vals: dict | None = None):
    """The validated scenario object of sample ``index`` (``Scenario`` or
    ``CaptureScenario``); a value the schema refuses is a ScenarioError naming
    the scenario's key."""
    doc = document(camp, index, vals)
    if camp.kind == "capture-3d":
        from spacearm.mission.capture3d import build_capture_3d

        return build_capture_3d(doc, camp.scenario_source)
    if camp.kind == "capture":
        from spacearm.mission.scenario import build_capture

        return build_capture(doc, camp.scenario_source)
    from spacearm.scenarios import build_scenario

    return build_scenario(doc, camp.scenario_source)


__all__ = ["build", "document", "draw", "row", "sensor_seed", "uniforms", "values"]
