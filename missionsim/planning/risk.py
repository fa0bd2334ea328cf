"""Risk-averse cost functions (``cost.method = "cvar"`` or ``"chance"``).

Both keep the paper's weighted sum J = w_time T^ + w_terrain D^ + w_prognosis P^ and its edge
weights (:class:`~missionsim.planning.costs.WeightedCost`); they change what the prognosis term
is and which plans are feasible:

- ``cvar``: P = CVaR_alpha of the end-of-mission fault (alpha = ``prognosis.risk``), the mean of
  its worst (1 - alpha) tail, in place of FVaR_alpha, both in J and in the feasibility rule
  (CVaR < critical).  CVaR >= FVaR always, and unlike FVaR it sees how heavy the tail is.
- ``chance``: the chance constraint P(fault at the end >= critical) <= ``epsilon`` is the
  feasibility rule; P in J stays the FVaR.  ``epsilon`` (default 0.05) is its own key in
  ``[cost]``.  With a Gaussian prognosis and epsilon = 1 - alpha it is the weighted rule again.

Both need the prognoser to report the extra (``Prediction.cvar``, ``Prediction.exceed``); the
built-in ``ekf`` and ``particle`` prognosers do.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from missionsim.errors import PluginError
from missionsim.hookspecs import Register, hookimpl
from missionsim.params import Param, param_values
from missionsim.planning.costs import WeightedCost

if TYPE_CHECKING:
    from missionsim.config import CostConfig
    from missionsim.health.base import Prediction


def _extra(prediction, name: str, cost: str) -> np.ndarray:
    value = getattr(prediction, name, None)
    if value is None:
        raise PluginError(f"cost function {cost!r} needs a prognoser that reports "
                          f"Prediction.{name}; this one does not")
    return np.asarray(value)


class CVaRCost(WeightedCost):
    """The weighted cost with CVaR_alpha of the end-of-mission fault in place of FVaR_alpha."""

    name = "cvar"

    def prognosis_term(self, prediction: Prediction) -> np.ndarray:
        """The prognosis term P of J: CVaR_alpha at the end of each plan."""
        return _extra(prediction, "cvar", self.name)

    def feasible(self, prediction: Prediction, critical: float) -> np.ndarray:
        """Feasible when CVaR_alpha at the end of the mission is below the critical fault."""
        return self.prognosis_term(prediction) < critical


class ChanceConstrainedCost(WeightedCost):
    """The weighted cost with the chance constraint P(f_end >= critical) <= epsilon."""

    name = "chance"
    params = {
        "epsilon": Param(0.05, "largest admissible probability that the fault at the end of "
                         "the mission reaches the critical fault", ge=0.0, lt=1.0),
    }

    def __init__(self, config: CostConfig) -> None:
        super().__init__(config)
        self.epsilon = float(param_values(config, self.params)["epsilon"])

    def feasible(self, prediction: Prediction, critical: float) -> np.ndarray:
        """Feasible when P(fault at the end >= critical) <= epsilon."""
        return _extra(prediction, "exceed", self.name) <= self.epsilon


@hookimpl
def missionsim_register_cost_functions(register: Register) -> None:
    register("cvar", CVaRCost)
    register("chance", ChanceConstrainedCost)
