"""Controllers, one file each, registered by name (``registry.CONTROLLERS``).

Adding one: a new file with the dataclass and its compiled step function
(see ``base.py`` for the contract), and one ``register`` line here.
"""

from spacearm.controllers.base import LOG_NAMES, SWITCHING, Controller, log_names
from spacearm.controllers.ctc import CTC
from spacearm.controllers.nsmctc import NSMCTC
from spacearm.controllers.pd import PD
from spacearm.controllers.registry import CONTROLLERS, register
from spacearm.controllers.smc import SMC

register("pd", PD)
register("ctc", CTC)
register("smc", SMC)
register("nsmctc", NSMCTC)

__all__ = ["CONTROLLERS", "CTC", "LOG_NAMES", "NSMCTC", "PD", "SMC", "SWITCHING", "Controller",
           "log_names", "register"]
