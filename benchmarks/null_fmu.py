"""A pythonfmu slave that does nothing, with the gearbox FMU's call pattern (2 inputs, 10
outputs read per step): the per-step cost of pythonfmu's C/Python bridge plus fmpy's ctypes
calls, i.e. the floor of the FMU overhead of any pythonfmu FMU (benchmarks/run.py)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

slave_class = "NullSlave"


class NullSlave(Fmi2Slave):
    """2 real inputs, 10 real outputs, doStep returns at once."""

    author = "fmu_gearbox benchmarks"
    description = "empty slave: pythonfmu/fmpy call overhead"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = [0.0, 0.0]
        self.y = [0.0] * 10
        for i in range(2):
            self.register_variable(Real(f"u{i}", causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous,
                                        getter=(lambda i=i: self.u[i]),
                                        setter=(lambda v, i=i: self.u.__setitem__(i, v))))
        for i in range(10):
            self.register_variable(Real(f"y{i}", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        getter=(lambda i=i: self.y[i])))

    def do_step(self, current_time, step_size):
        return True
