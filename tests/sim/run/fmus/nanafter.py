"""An FMU that steers straight, then writes NaN after 1 s."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class NaNAfter(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time, self.steer = 0.0, 0.0
        self.register_variable(Real("time", causality=Fmi2Causality.input))
        self.register_variable(Real("steer", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.steer = float("nan") if current_time > 1.0 else 0.0
        return True
