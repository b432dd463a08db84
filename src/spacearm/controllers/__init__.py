"""Controllers, one file each, registered by name (``registry.CONTROLLERS``).

Adding one: a new file with the dataclass and its compiled step function
(see ``base.py`` for the contract), and one ``register`` line here.
"""

from spacearm.controllers.base import SWITCHING, Controller, ControllerArrays, logged
from spacearm.controllers.ctc import CTC
from spacearm.controllers.impedance import Impedance
from spacearm.controllers.nsmctc import NSMCTC
from spacearm.controllers.pd import PD
from spacearm.controllers.registry import CONTROLLERS, canonical, register
from spacearm.controllers.smc import SMC

register("pd", PD)
register("ctc", CTC)
register("smc", SMC)
register("nsmctc", NSMCTC)
register("impedance", Impedance)

__all__ = ["CONTROLLERS", "CTC", "NSMCTC", "Impedance", "PD", "SMC", "SWITCHING", "Controller",
           "ControllerArrays", "canonical", "logged", "register"]
