"""A robot FMU and the controller FMU in one fixed-step Co-Simulation loop (FMPy), and the
heading-change measurement of issue 13 on it.

Coupling order, at every communication point t_k (Gauss-Seidel, controller first):
  1. get the robot's outputs phi, theta, theta_dot, psi_dot at t_k,
  2. set them as the controller's inputs (and phi_ref in force at t_k),
  3. get the controller's outputs psi_dot_ref, beta_ref (at a sample instant they follow
     the inputs of step 2: direct feedthrough),
  4. set them as the robot's inputs,
  5. DoStep the robot, then the controller, from t_k by h.
The robot's outputs used are states (no feedthrough from its inputs), so this order has no
algebraic loop and applies the law without delay; a Jacobi master (outputs of both taken
before either input is set) delays the commands by one communication step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fmu import fmi
from ..codegen import variables
from ..engines import fmu as fmu_engine
from ..model.scenarios import TURNING, parameter_defaults
from ..model.trajectory import Trajectory, amplitude

# the connections: equal names (the controller's table takes them from the robot's)
MEASURED = variables.MEASURED
COMMANDS = variables.COMMANDS
LOGGED = ("phi", "theta", "theta_dot", "psi_dot", "beta")   # of the robot, besides the commands


STEP = parameter_defaults(variables.CONTROLLER)["sample_step"]   # s: the loop steps at the controller's sample


def simulate(robot_fmu, controller_fmu, phi_ref, *, t_end: float, step: float = STEP,
             robot_parameters: dict | None = None, controller_parameters: dict | None = None,
             initial: dict | None = None) -> Trajectory:
    """Run the loop from t = 0 to t_end. phi_ref(t) -> rad: the heading reference in force at
    t (read at each communication point). The robot runs with servo = true. Returns the
    robot's LOGGED outputs, the controller's commands and phi_ref at every point."""
    from ..model.trajectory import steps
    n = steps(0.0, t_end, step)
    robot = fmi.Instance(robot_fmu, name="robot")
    controller = fmi.Instance(controller_fmu, name="controller")
    try:
        robot.set({"servo": True, **(robot_parameters or {}), **(initial or {})})
        robot.initialize()
        controller.set({**(controller_parameters or {}), **dict(zip(MEASURED, robot.get(MEASURED))),
                        "phi_ref": phi_ref(0.0)})
        controller.initialize()
        r_loop = robot.step_loop(COMMANDS, list(MEASURED) + ["beta"])
        c_loop = controller.step_loop(list(MEASURED) + ["phi_ref"], COMMANDS)
        rows = np.empty((n + 1, len(LOGGED) + len(COMMANDS) + 1))
        for k in range(n + 1):
            t = k * step
            y = r_loop.get_outputs()                                   # 1
            reference = phi_ref(t)
            c_loop.set_inputs([*y[:len(MEASURED)], reference])        # 2
            u = c_loop.get_outputs()                                   # 3
            rows[k] = [*y, *u, reference]
            if k == n:
                break
            r_loop.set_inputs(u)                                       # 4
            r_loop.do_step(t, step)                                    # 5
            c_loop.do_step(t, step)
        robot.terminate()
        controller.terminate()
    finally:
        robot.free()
        controller.free()
    names = [*MEASURED, "beta", *COMMANDS, "phi_ref"]
    return Trajectory.from_rows(np.arange(n + 1) * step, names, rows,
                                info={"coupling": "Gauss-Seidel, controller first", "step": step})


# ------------------------------------------------------------- the measurement ---
HEADING_CHANGE = math.radians(90.0)
STEP_TIME = 5.0          # the reference steps here, after the robot rolls straight (as the paper's beta)
T_END = 40.0             # the closed loop: long enough for a 5 s window after a slow settling
SETTLE_BAND = math.radians(2.0)
WINDOW = 5.0             # the wobble amplitude: half the peak-to-peak theta over this long
WOBBLE_REDUCTION = 10.0  # the target: open-loop wobble / closed-loop wobble at least this
OPEN_LOOP_WINDOW = (TURNING.t_end - WINDOW, TURNING.t_end)   # the last 5 s, beta back at 0 since 20 s


def settling_time(t, error, band, after) -> float:
    """The first time from which |error| stays within band, counted from `after`; inf if
    it never does."""
    outside = np.flatnonzero((np.abs(error) > band) & (t >= after))
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    return math.inf if last == len(t) - 1 else float(t[last + 1] - after)


@dataclass
class HeadingChange:
    model: str
    settling_time: float          # s after the reference step
    final_error: float            # rad, at the end
    wobble_closed: float          # rad, over WINDOW from the settling
    wobble_open: float            # rad, the paper's manoeuvre over OPEN_LOOP_WINDOW
    window: tuple
    closed: Trajectory
    open: Trajectory
    speed: float                  # rad/s, the controller's psi_dot_ref

    @property
    def ratio(self) -> float:
        return self.wobble_open / self.wobble_closed if self.wobble_closed > 0 else math.inf

    def meets_target(self) -> bool:
        """Issue 13's: settled within SETTLE_BAND, wobble WOBBLE_REDUCTION times smaller."""
        return (STEP_TIME + self.settling_time + WINDOW <= T_END + 1e-9 and abs(self.final_error) <= SETTLE_BAND
                and self.ratio >= WOBBLE_REDUCTION)

    def report(self) -> str:
        deg = math.degrees
        return "\n".join([
            f"{self.model}: {deg(HEADING_CHANGE):g} deg heading change at psi_dot_ref = "
            f"{self.speed:g} rad/s, reference stepped at {STEP_TIME:g} s",
            f"  settling time (within {deg(SETTLE_BAND):g} deg): {self.settling_time:.2f} s; "
            f"heading error at {T_END:g} s: {deg(self.final_error):.3f} deg",
            f"  wobble amplitude, closed loop ({self.window[0]:.2f}-{self.window[1]:.2f} s): "
            f"{deg(self.wobble_closed):.4f} deg",
            f"  wobble amplitude, open loop (paper's manoeuvre, {OPEN_LOOP_WINDOW[0]:g}-"
            f"{OPEN_LOOP_WINDOW[1]:g} s): {deg(self.wobble_open):.4f} deg",
            f"  ratio open / closed: {self.ratio:.1f} (target >= {WOBBLE_REDUCTION:g}): "
            f"{'met' if self.meets_target() else 'NOT met'}"])


def heading_change(robot_fmu, controller_fmu, *, step: float = STEP,
                   controller_parameters: dict | None = None) -> HeadingChange:
    """The issue's target on one robot: the closed loop's 90 deg heading change, against the
    open-loop paper manoeuvre (the `turning` scenario) of the same robot FMU."""
    model = fmu_engine.model_of(robot_fmu)

    def reference(t):
        return HEADING_CHANGE if t >= STEP_TIME - 1e-9 else 0.0

    closed = simulate(robot_fmu, controller_fmu, reference, t_end=T_END, step=step,
                      controller_parameters=controller_parameters)
    t = closed.time
    error = closed["phi_ref"] - closed["phi"]
    ts = settling_time(t, error, SETTLE_BAND, STEP_TIME)
    start = STEP_TIME + ts
    if not start + WINDOW <= T_END + 1e-9:
        # never settled, or too late for a whole window: the wobble over the run's last WINDOW,
        # and the target is not met (settling_time says why)
        start = T_END - WINDOW
    window = (start, start + WINDOW)
    opened = fmu_engine.simulate_cs(robot_fmu, TURNING, step=step, outputs=["theta"])
    return HeadingChange(model, ts, float(error[-1]), amplitude(t, closed["theta"], *window),
                         amplitude(opened.time, opened["theta"], *OPEN_LOOP_WINDOW), window,
                         closed, opened, float(closed["psi_dot_ref"][-1]))
