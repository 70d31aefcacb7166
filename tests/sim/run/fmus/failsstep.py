"""An FMU whose doStep fails after 0.5 s."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class FailsStep(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.steer_rate = 0.0
        self.register_variable(Real("steer_rate", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return current_time < 0.5
