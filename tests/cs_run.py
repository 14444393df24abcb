"""A Co-Simulation run of a scenario through the project's FMI adapter, with logging on: the
outputs at every communication point, the warnings logged and the statuses returned (the
normal-force and motor-limit tests read the FMU this way)."""
import re

import numpy as np

from spherical_robot.codegen import variables
from spherical_robot.fmu import fmi


class Run:
    """A Co-Simulation run of a scenario at a fixed communication step with logging on: the
    outputs at every communication point, the warnings the FMU logged and the statuses its
    calls returned."""

    def __init__(self, fmu_path, scenario, params=None, *, step=0.01, t_start=None, outputs=None):
        """step: the communication step from t_start on (default from 0), 10 ms before; the
        outputs are recorded from t_start on."""
        self.log, self.fmu_path = [], fmu_path
        inst = fmi.Instance(fmu_path, logging_on=True,
                            logger=lambda status, category, text: self.log.append((status, category, text)))
        self.model = variables.model_of_fmu(inst.fmu.md.modelName)
        self.p = scenario.with_parameters(params or {}, model=self.model.key)
        names = outputs or [v.name for v in self.model.variables if v.causality == "output"]
        t_start = 0.0 if t_start is None else t_start
        coarse = int(round(t_start / 0.01))
        times = np.concatenate([np.arange(coarse) * 0.01,
                                t_start + np.arange(int(round((scenario.t_end - t_start) / step)) + 1) * step])
        times = np.round(times, 9)
        try:
            statuses = [inst.set(self.p), inst.set(scenario.initial), inst.set(scenario.inputs_at(0.0)),
                        inst.initialize()]
            rows = [inst.get(names)]
            for t, t_next in zip(times[:-1], times[1:]):
                statuses.append(inst.set(scenario.inputs_at(t)))
                statuses.append(inst.do_step(t, t_next - t))
                rows.append(inst.get(names))
            statuses.append(inst.terminate())
            self.statuses = set(statuses)    # every call's: OK, the warnings notwithstanding
        finally:
            inst.free()
        keep = times >= t_start - 1e-12
        self.time = times[keep]
        self.values = dict(zip(names, np.array(rows)[keep].T))

    def __getitem__(self, name):
        return self.values[name]

    def warnings(self, about=""):
        return [text for status, category, text in self.log
                if status == fmi.WARNING and category == "logStatusWarning" and about in text]


def warned_at(texts):
    """The times (s) and values the warnings name."""
    return [tuple(float(x) for x in re.search(r"at t = (\S+) s \w+ = (\S+)", t).groups()) for t in texts]
