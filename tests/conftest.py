"""Shared fixtures: seeded random numbers and random (but physical) parameters."""

from __future__ import annotations

import os

import numpy as np
import pytest

# The one-line compile notice (spacearm.simulation.compiling) would add a line
# to the stderr that many tests read exactly; test_compile_notice.py turns it
# back on for its own processes.  Set before spacearm is imported, inherited
# by the commands the tests start.
os.environ["SPACEARM_COMPILE_NOTICE"] = "0"

from spacearm.models import ArmParams, BaseParams


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh, fixed-seed generator per test (tests do not share a stream)."""
    return np.random.default_rng(20240601)


def _random_arm(rng: np.random.Generator, g: float | None = None,
                offsets: bool = True) -> ArmParams:
    l = rng.uniform(0.3, 1.5, 2)
    return ArmParams(
        m=tuple(rng.uniform(0.5, 5.0, 2)),
        l=tuple(l),
        lc=tuple(rng.uniform(0.1, 1.0, 2) * l),
        I=tuple(rng.uniform(0.01, 0.5, 2)),
        g=float(rng.uniform(1.0, 10.0)) if g is None else g,
        lc_perp=tuple(rng.uniform(-0.2, 0.2, 2)) if offsets else (0.0, 0.0),
    )


def _random_base(rng: np.random.Generator) -> BaseParams:
    return BaseParams(m=float(rng.uniform(5.0, 200.0)), I=float(rng.uniform(1.0, 50.0)),
                      mount=tuple(rng.uniform(-0.6, 0.6, 2)))


@pytest.fixture
def random_arm():
    """Factory ``random_arm(rng, g=None, offsets=True) -> ArmParams``: masses
    0.5-5 kg, lengths 0.3-1.5 m, centre of mass inside the link (and up to
    0.2 m off its axis when ``offsets``), inertias 0.01-0.5 kg m^2, g random
    in 1-10 m/s^2 unless given."""
    return _random_arm


@pytest.fixture
def random_base():
    """Factory ``random_base(rng) -> BaseParams`` (5-200 kg, 1-50 kg m^2,
    mount point within 0.6 m of the base centre of mass)."""
    return _random_base
