"""A flatloops controller as an FMI 2.0 co-simulation slave (pythonfmu): the base of the FMUs
``python -m bench export-fmu`` writes, so that a Simulink or Modelica user runs the paper's law
(or any built-in) on a plant of their own.

The FMU follows flatloops' variable convention (:mod:`flatloops.controllers.fmu`): inputs
``x13[i]``, ``x46[i]``, ``p[i]``, ``v[i]``, ``a[i]`` (and ``j[i]``, ``s[i]`` for a four-stage
system), outputs ``u[j]``, the controller's numeric parameters tunable, and its timing: the
outputs at ``t_k`` are the law's step at ``t_k`` on the inputs set at ``t_k`` (computed once per
instant: a law with states of its own steps once), and ``doStep(t_k, T)`` moves the time on. The
law is built (fresh: a reset is a new run) when the FMU leaves its initialization mode, with the
system, gains and control rate it was exported for; the FMU runs where Python has flatloops and
pythonfmu installed.
"""

from __future__ import annotations

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

from flatloops.controllers.output import as_output


class ExportedLaw(Fmi2Slave):
    """The slave of one exported law; ``config`` (a class attribute the generated script sets):
    ``controller``, ``system``, ``rate`` [Hz], ``gains`` (k1, k2, more: lists), ``params``
    (name -> default), ``match``."""

    config: dict = {}
    author = "flatloops"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from flatloops.systems import SYSTEMS

        config = self.config
        self.description = f"flatloops' {config['controller']} for the {config['system']}, exported"
        system = SYSTEMS.get(config["system"])
        n, entries, inputs = system.n, len(system.x13_labels), len(system.u_labels)
        self.values = {"x13": np.zeros(entries), "x46": np.zeros(entries)}
        names = ["p", "v", "a", "j", "s"][: system.stages + 1]
        self.values.update({name: np.zeros(n) for name in names})
        self.outputs = np.zeros(inputs)
        self.params = dict(config["params"])
        self.law, self.time, self.fresh = None, 0.0, False
        for source, array in self.values.items():
            for i in range(len(array)):
                self.register_variable(Real(f"{source}[{i + 1}]", causality=Fmi2Causality.input,
                                            getter=self._getter(array, i), setter=self._setter(array, i)))
        for j in range(inputs):
            self.register_variable(Real(f"u[{j + 1}]", causality=Fmi2Causality.output,
                                        getter=self._output(j)))
        for name in self.params:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable,
                                        getter=self._param_getter(name), setter=self._param_setter(name)))

    def _getter(self, array, i):
        return lambda: float(array[i])

    def _setter(self, array, i):
        def set_value(value):
            array[i] = value
            self.fresh = False
        return set_value

    def _param_getter(self, name):
        return lambda: float(self.params[name])

    def _param_setter(self, name):
        def set_value(value):
            self.params[name] = float(value)
        return set_value

    def _output(self, j):
        def get():
            if not self.fresh:
                self._compute()
            return float(self.outputs[j])
        return get

    def exit_initialization_mode(self):
        """Build the law for a new run (its states, if any, start afresh)."""
        from flatloops.controllers import resolve
        from flatloops.controllers.base import Setup
        from flatloops.method.gains import Gains
        from flatloops.systems import SYSTEMS

        config = self.config
        system = SYSTEMS.get(config["system"])
        gains = Gains.of(config["gains"]["k1"], config["gains"]["k2"], system.n, *config["gains"]["more"])
        setup = Setup.of(system, gains=gains, rate=config["rate"], match=config["match"], params=self.params)
        self.law = resolve(config["controller"]).build(setup)
        self.fresh = False
        return True

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = float(start_time)

    def _compute(self):
        from flatloops.trajectories.base import Reference, Reference4

        v = self.values
        ref = (Reference(v["p"], v["v"], v["a"]) if "j" not in v
               else Reference4(v["p"], v["v"], v["a"], v["j"], v["s"]))
        out = as_output(self.law.step(self.time, v["x13"].copy(), v["x46"].copy(),
                                      type(ref)(*(f.copy() for f in ref))))
        self.outputs[:] = out.u
        self.fresh = True

    def do_step(self, current_time, step_size):
        if not self.fresh:  # the law steps once per instant, whether or not its outputs were read
            self._compute()
        self.time = current_time + step_size
        self.fresh = False
        return True
