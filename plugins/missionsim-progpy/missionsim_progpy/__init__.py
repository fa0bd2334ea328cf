"""NASA ProgPy models in missionsim: ``fault.model = "progpy"`` runs any ``progpy.models``
class (or ``module:Class`` of a user's own ``PrognosticsModel``) as a health model, and
``prognosis.method = "progpy_ukf"`` / ``"progpy_pf"`` estimate with ProgPy's own state
estimators and predict with its Monte Carlo predictor (README.md)."""

from __future__ import annotations

from typing import Any

from missionsim.hookspecs import hookimpl
from missionsim_progpy.estimators import ProgPyPFPrognoser, ProgPyUKFPrognoser
from missionsim_progpy.model import ModelProblem, ProgPyModel

__version__ = "0.1.0"
__all__ = ["ModelProblem", "ProgPyModel", "ProgPyPFPrognoser", "ProgPyUKFPrognoser"]


@hookimpl
def missionsim_register_fault_models(register: Any) -> None:
    register("progpy", ProgPyModel)


@hookimpl
def missionsim_register_prognosers(register: Any) -> None:
    register("progpy_ukf", ProgPyUKFPrognoser)
    register("progpy_pf", ProgPyPFPrognoser)
