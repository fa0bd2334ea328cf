"""A user's own ProgPy model, for ``fault.progpy_model = "progpy_user_model:Drained"``: a
tank of charge q drained by the input i, empty at q = 0."""

from __future__ import annotations

from progpy import PrognosticsModel


class Drained(PrognosticsModel):
    inputs = ["i"]
    states = ["q"]
    outputs = ["q"]
    events = ["empty"]
    default_parameters = {"capacity": 10.0, "x0": {"q": 10.0}}
    state_limits = {"q": (0.0, float("inf"))}

    def dx(self, x, u):
        return self.StateContainer({"q": -u["i"]})

    def output(self, x):
        return self.OutputContainer({"q": x["q"]})

    def event_state(self, x):
        return {"empty": x["q"] / self.parameters["capacity"]}

    def threshold_met(self, x):
        return {"empty": x["q"] <= 0.0}
