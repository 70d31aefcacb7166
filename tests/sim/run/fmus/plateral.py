"""An FMU of a known P controller (the example package's LateralP, as an FMU)."""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PLateral(Fmi2Slave):
    author = "ldmsim tests"
    description = "steer = atan(L kappa) - k_lateral e - k_heading e_psi"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k_lateral, self.k_heading, self.wheelbase = 0.05, 0.8, 2.686
        self.e, self.lateral_error, self.path_curvature, self.steer = 0.0, 0.0, 0.0, 0.0
        for name in ("k_lateral", "k_heading", "wheelbase"):
            tunable = Real(name, causality=Fmi2Causality.parameter, variability="tunable")
            self.register_variable(tunable)
        self.register_variable(Real("e", causality=Fmi2Causality.input))  # mapped: heading_error
        self.register_variable(Real("lateral_error", causality=Fmi2Causality.input))
        self.register_variable(Real("path_curvature", causality=Fmi2Causality.input))
        self.register_variable(Real("steer", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.steer = (
            math.atan(self.wheelbase * self.path_curvature)
            - self.k_lateral * self.lateral_error
            - self.k_heading * self.e
        )
        return True
