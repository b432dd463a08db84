"""Controllers, one file each; ``CONTROLLERS`` maps CLI names to classes."""

from spacearm.controllers.base import LOG_NAMES, SWITCHING, Controller
from spacearm.controllers.ctc import CTC
from spacearm.controllers.nsmctc import NSMCTC
from spacearm.controllers.pd import PD
from spacearm.controllers.smc import SMC

CONTROLLERS = {"pd": PD, "ctc": CTC, "smc": SMC, "nsmctc": NSMCTC}

__all__ = ["CONTROLLERS", "CTC", "LOG_NAMES", "NSMCTC", "PD", "SMC", "SWITCHING", "Controller"]
