"""The closed forms of the paper's arm (the backend's Python face), for the
tests that check them against sympy, MuJoCo and the paper's properties."""

from spacearm.models import FixedBaseArm, FreeFloatingArm


def Free(arm=None, base=None):  # noqa: N802 (read as a model's name)
    """The closed forms of the free-floating arm."""
    return FreeFloatingArm(arm, base).closed_form


def Fixed(params=None):  # noqa: N802
    """The closed forms of the fixed-base arm."""
    return FixedBaseArm(params).closed_form
