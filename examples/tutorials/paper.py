"""Tutorial: the paper's experiment, one controller at a time.

``spacearm reproduce --out results`` runs every experiment of the paper and
judges its claims (about 15-20 s warm: ``benchmarks/README.md``).  This
script shows the same building blocks from Python: the packaged scenario of
the paper's section 4 on the uncertain plant (link 2 30 % heavier than the
controllers believe), run by computed torque (CTC) and by the paper's
NSMCTC, and the metrics the reproduction judges.

Run: ``python examples/tutorials/paper.py``
"""

import numpy as np

from spacearm.metrics import evaluate
from spacearm.scenarios import load_scenario, run

sc = load_scenario("paper-uncertain")                 # or a path to your own TOML
for name in ("ctc", "nsmctc"):
    result = run(sc, controller=name, t_final=1.0)     # -> SimResult (t, q, qd, tau, q_ref, ...)
    m = evaluate(result)                               # rmse, iae, chattering_tv, V ...
    print(f"{name:7s} {result.message}: RMSE [rad] {np.round(m['rmse'], 6)}, "
          f"torque variation {np.round(m['chattering_tv'], 3)}")
    assert result.success
