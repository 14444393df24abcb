"""The heading controller FMU (SphericalRobotController): its interface against the robots',
the law and its sampling through FMI 2.0 and 3.0, the rules every FMU of the project keeps
(rejected values, call sequence, FMU states, refused capabilities), the fuzzer, the design
from the robot's linear model, and the closed-loop target of issue 13.

The fmpy validation and the exported functions are in test_fmu_interface.py (every FMU)."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from fmpy import read_model_description

from spherical_robot.cosim import closed_loop
from spherical_robot.fmu import fmi
from spherical_robot.analysis import heading_design
from spherical_robot.codegen import variables
from spherical_robot.fuzz import runner

VERSIONS = [2, 3]
versions = pytest.mark.parametrize("version", VERSIONS)
CONTROLLER = variables.CONTROLLER
DEFAULTS = {v.name: v.start for v in CONTROLLER.slot_members("parameter")}


@pytest.fixture(scope="module")
def controller_fmus(all_fmus):
    return all_fmus["controller"]


class Controller(fmi.Instance):
    """A Co-Simulation instance that returns statuses and keeps the FMU's messages."""

    def __init__(self, path, name="controller"):
        self.log = []
        super().__init__(path, "cs", name, logging_on=True, strict=False,
                         logger=lambda status, category, text: self.log.append((status, category, text)))

    def errors(self):
        return [text for status, _, text in self.log if status >= fmi.DISCARD]

    def started(self, **values):
        assert self.set(values) == fmi.OK, self.errors()
        assert self.initialize() == fmi.OK, self.errors()
        return self

    def beta_ref(self) -> float:
        status, values = self.try_get(["beta_ref"])
        assert status == fmi.OK, self.errors()
        return float(values[0])


@pytest.fixture
def make(controller_fmus):
    made = []

    def factory(version):
        made.append(Controller(controller_fmus[version], f"controller{len(made)}"))
        return made[-1]

    yield factory
    for c in made:
        c.free()


def law(p, phi_ref, phi, theta, theta_dot, psi_dot):
    """The law as docs/controller.md states it (the test's own statement of it)."""
    e = math.remainder(phi_ref - phi, 2 * math.pi)
    s = min(max(psi_dot / p["speed"], 0.0), 1.0)
    heading = min(max(p["k_phi"] * s * e, p["beta_min"]), p["beta_max"])
    raw = heading + p["k_theta"] * theta + p["k_theta_dot"] * theta_dot
    return min(max(raw, p["beta_min"]), p["beta_max"])


# ------------------------------------------------------------- interface ---
@versions
def test_the_connections_join_equal_names_units_and_opposite_causalities(all_fmus, version):
    ctl = {v.name: v for v in read_model_description(all_fmus["controller"][version]).modelVariables}
    for robot in variables.MODELS:
        rob = {v.name: v for v in read_model_description(all_fmus[robot][version]).modelVariables}
        for name in variables.MEASURED:
            assert (rob[name].causality, ctl[name].causality) == ("output", "input"), name
            assert rob[name].unit == ctl[name].unit, name
        for name in variables.COMMANDS:
            assert (ctl[name].causality, rob[name].causality) == ("output", "input"), name
            assert rob[name].unit == ctl[name].unit and ctl[name].variability == "discrete", name
    assert ctl["phi_ref"].causality == "input" and ctl["phi_ref"].unit == "rad"


@versions
def test_co_simulation_only_without_states_or_derivatives(controller_fmus, version):
    md = read_model_description(controller_fmus[version])
    assert md.modelExchange is None and md.coSimulation is not None
    assert md.numberOfContinuousStates == 0
    assert md.coSimulation.providesDirectionalDerivative is False    # FMPy's name in both versions


# ------------------------------------------------------------------- law ---
@versions
@pytest.mark.parametrize("inputs", [
    dict(phi_ref=0.05, phi=0.0, theta=0.01, theta_dot=-0.02, psi_dot=1.0),       # linear
    dict(phi_ref=math.pi / 2, phi=0.0, theta=0.0, theta_dot=0.0, psi_dot=1.0),   # saturated low
    dict(phi_ref=-math.pi / 2, phi=0.0, theta=0.0, theta_dot=0.0, psi_dot=1.0),  # saturated high
    dict(phi_ref=math.pi / 2, phi=0.0, theta=0.1, theta_dot=0.2, psi_dot=1.0),   # heading term saturated first
    dict(phi_ref=2 * math.pi + 0.05, phi=0.0, theta=0.0, theta_dot=0.0, psi_dot=1.0),   # wrapped
    dict(phi_ref=0.3, phi=0.0, theta=0.0, theta_dot=0.0, psi_dot=0.4),           # speed scale
    dict(phi_ref=0.3, phi=0.0, theta=0.0, theta_dot=0.0, psi_dot=-1.0),          # not rolling forward
], ids=["linear", "low", "high", "heading-first", "wrap", "speed-scale", "backwards"])
def test_the_law(make, version, inputs):
    c = make(version).started(**inputs)
    assert c.beta_ref() == pytest.approx(law(DEFAULTS, **inputs), rel=1e-12, abs=1e-15)
    assert c.get(["psi_dot_ref"])[0] == DEFAULTS["speed"]


@versions
def test_saturation_and_sign(make, version):
    c = make(version).started(psi_dot=1.0, phi_ref=math.radians(90))
    assert c.beta_ref() == DEFAULTS["beta_min"]     # turn left: beta negative (phi grows)
    c.set({"phi_ref": math.radians(-90)})
    assert c.beta_ref() == DEFAULTS["beta_max"]
    # with the heading term at its limit the wobble term still moves beta_ref
    c.set({"phi_ref": math.radians(90), "theta_dot": 0.2})
    assert c.beta_ref() == pytest.approx(DEFAULTS["beta_min"] + DEFAULTS["k_theta_dot"] * 0.2)
    c.set({"beta_max": 0.1, "beta_min": -0.05, "phi_ref": -1.0, "theta_dot": 0.0})   # tunable limits
    assert c.beta_ref() == 0.1


def _sampled(make, version, sample_step, h, n):
    """beta_ref / 0.01 at each of n points h apart, theta set to 0.01 times the point's index
    there (beta_ref = theta, well inside the limits)."""
    c = make(version).started(sample_step=sample_step, k_theta=1.0, k_theta_dot=0.0, theta=0.0)
    out = []
    for k in range(n):
        assert c.set({"theta": 0.01 * k}) == fmi.OK
        out.append(round(c.beta_ref() / 0.01, 9))
        assert c.do_step(k * h, h) == fmi.OK, c.errors()
    return out


@versions
def test_sampling_once_per_sample_step(make, version):
    # sample step 0.05 s, communication step 0.01 s: samples at 0, 0.05, 0.10
    assert _sampled(make, version, 0.05, 0.01, 12) == [0, 0, 0, 0, 0, 5, 5, 5, 5, 5, 10, 10]
    # longer communication steps: one sample per step
    assert _sampled(make, version, 0.01, 0.05, 4) == [0, 1, 2, 3]
    # 0.03 s steps on a 0.05 s sample grid: the first point at or after each instant
    assert _sampled(make, version, 0.05, 0.03, 8) == [0, 0, 2, 2, 4, 5, 5, 7]


def _off_grid_warnings(make, version, sample_step, h, n):
    c = make(version).started(sample_step=sample_step)
    for k in range(n):
        assert c.do_step(k * h, h) == fmi.OK, c.errors()
    return [text for status, _, text in c.log if status == fmi.WARNING]


@versions
def test_a_master_step_off_the_sample_grid_is_warned_of_once(make, version):
    """The DefaultExperiment's stepSize is sample_step's; a master at a step that holds a sample
    instant inside it (0.25 s steps on the 10 ms grid: it skips 24 of each 25 samples; 0.03 s on
    0.05 s: it samples late) is told once, a step on the grid (its divisors too) not at all."""
    from spherical_robot.codegen import variables
    assert _off_grid_warnings(make, version, 0.01, 0.01, 10) == []
    assert _off_grid_warnings(make, version, 0.05, 0.01, 10) == []
    (skips,) = _off_grid_warnings(make, version, 0.01, 0.25, 4)
    assert "holds 24 sample instants of sample_step = 0.01 s inside it" in skips and "skips samples" in skips
    (late,) = _off_grid_warnings(make, version, 0.05, 0.03, 8)
    assert "holds 1 sample instant of sample_step = 0.05 s inside it (the first at 0.05 s)" in late
    assert variables.CONTROLLER.step_size_parameter == "sample_step"


def test_the_controller_s_default_experiment_steps_at_its_sample_step(controller_fmus):
    from fmpy import read_model_description
    from spherical_robot.codegen import variables
    for version in (2, 3):
        experiment = read_model_description(controller_fmus[version]).defaultExperiment
        assert float(experiment.stepSize) == variables.CONTROLLER.by_name["sample_step"].start


@versions
def test_fmu_state_restores_the_sample_clock(make, version):
    c = make(version).started(sample_step=0.05, k_theta=1.0, theta=0.01)
    state = c.get_state()
    blob = c.serialize_state(state)
    for k in range(3):      # the inputs set at t = 0 (0.01) were sampled there; these are not
        c.do_step(k * 0.01, 0.01)
        c.set({"theta": 0.02 * (k + 2)})
    assert c.beta_ref() == pytest.approx(0.01)      # held: no sample since t = 0
    assert c.set_state(state) == fmi.OK
    assert c.beta_ref() == pytest.approx(0.01)
    restored = c.deserialize_state(blob)
    assert c.set_state(restored) == fmi.OK
    assert c.get(["time"])[0] == 0.0
    c.set({"theta": 0.03})
    assert c.beta_ref() == pytest.approx(0.03)      # at t = 0 the sample is due again
    c.free_state(state)
    c.free_state(restored)


# ------------------------------------------------------------- rejected ---
BAD_PARAMETERS = [("beta_max", -0.01), ("beta_max", 2.0), ("beta_min", 0.1), ("beta_min", -2.0),
                  ("sample_step", 0.0), ("sample_step", -0.01), ("speed", 0.0), ("speed", -1.0)]


@versions
@pytest.mark.parametrize("name, value", BAD_PARAMETERS)
def test_out_of_range_parameter_is_rejected_at_exit_initialization(make, version, name, value):
    c = make(version)
    assert c.set({name: value}) == fmi.OK           # ranges are checked all together, at the exit
    assert c.enter_initialization_mode() == fmi.OK
    assert c.exit_initialization_mode() == fmi.ERROR
    assert any(re.search(rf"\b{name} = {value:g}\b.*invalid: expected", t) for t in c.errors()), c.errors()


@versions
@pytest.mark.parametrize("name", ["k_phi", "k_theta", "k_theta_dot", "speed", "beta_max", "sample_step",
                                  "phi", "theta", "theta_dot", "psi_dot", "phi_ref"])
def test_non_finite_value_is_rejected_at_set(make, version, name):
    c = make(version)
    assert c.set({name: math.nan}) == fmi.ERROR
    assert any(f"{name} = nan" in t for t in c.errors()), c.errors()


@versions
def test_in_step_mode_a_bad_limit_is_rejected_at_once_and_the_sample_step_is_fixed(make, version):
    c = make(version).started()
    assert c.set({"beta_max": 2.0}) == fmi.ERROR
    assert any("beta_max = 2" in t and "not changed" in t for t in c.errors())
    assert c.set({"sample_step": 0.02}) == fmi.ERROR
    assert any("sample_step" in t and "cannot be set in Step Mode" in t for t in c.errors())
    assert c.get(["beta_max", "sample_step"]).tolist() == [DEFAULTS["beta_max"], DEFAULTS["sample_step"]]


@versions
def test_a_law_that_is_not_a_number_is_discarded(make, version):
    c = make(version).started(k_theta=1e308, k_theta_dot=1e308)
    c.set({"theta": 10.0, "theta_dot": -10.0})      # inf - inf
    status, _ = c.try_get(["beta_ref"])
    assert status == fmi.DISCARD and any("not a number" in t for t in c.errors()), c.errors()
    status = c.do_step(0.0, 0.01)
    assert status == fmi.DISCARD and c.try_get(["time"])[1][0] == 0.0


@versions
def test_model_exchange_and_derivatives_are_refused_with_a_reason(controller_fmus, make, version):
    fmu = fmi.FMU(controller_fmus[version])
    messages = []
    try:
        with pytest.raises(Exception):
            fmi.Instance(fmu, "me", "me", logging_on=True, logger=lambda s, c, text: messages.append(text))
    finally:
        fmu.close()
    assert any("Co-Simulation only" in t for t in messages), messages
    c = make(version).started()
    functions = c.fmu.functions         # both interfaces' functions, on this instance's handle
    one = (fmi.c_uint32 * 1)
    unknown, known, seed, out = one(c.vr["beta_ref"]), one(c.vr["theta"]), (fmi.c_double * 1)(1.0), (fmi.c_double * 1)()
    sizes = ((1, 1), (1,), (1,)) if version == 3 else ((1, 1), (), ())
    status = functions("GetDirectionalDerivative", c.component, unknown, 1, known, 1, seed, *sizes[1], out, *sizes[2])
    assert status == fmi.ERROR and any("not supported" in t for t in c.errors()), c.errors()
    status = functions("GetNominalsOfContinuousStates", c.component, (fmi.c_double * 1)(), 0)
    assert status == fmi.ERROR and any("Model Exchange function" in t for t in c.errors()), c.errors()


@versions
def test_call_sequence_is_checked(make, version):
    c = make(version)
    status, _ = c.functions.do_step(c.component, 0.0, 0.01)
    assert status == fmi.ERROR and any("must not be called in Instantiated" in t for t in c.errors())
    c.started()
    assert c.do_step(0.5, 0.01) == fmi.ERROR        # not the current time
    assert c.do_step(0.0, -0.01) == fmi.ERROR
    assert c.get(["time"])[0] == 0.0


def test_the_fuzzer_finds_nothing_and_reaches_both_versions(controller_fmus):
    a, b = (runner.run(3000, 5, fmus=controller_fmus, keep_going=True) for _ in range(2))
    assert a["findings"] == [], a["findings"]
    for key in ("calls", "statuses", "functions"):
        assert a[key] == b[key], key
    for name in ("fmi2DoStep", "fmi3DoStep"):
        assert a["functions"][name].get("OK", 0) > 0, name
    for name in ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"):   # refused: no ME instance
        assert a["functions"].get(name, {}).get("OK", 0) == 0, name


# ---------------------------------------------------------------- design ---
@pytest.fixture(scope="module")
def design(all_fmus):
    return heading_design.design(all_fmus["paper"][3])


def test_the_table_s_gains_are_the_design_s(design, capsys):
    with capsys.disabled():
        print("\n" + design.report())
    for name, value in design.gains.items():
        assert DEFAULTS[name] == pytest.approx(value, rel=1e-3), name


def test_the_design_is_stable_damped_and_has_margins(design):
    assert design.closed_poles.real.max() < -0.5
    wobble = [e for e in design.closed_poles if e.imag > 1e-9]
    assert wobble and min(-e.real / abs(e) for e in wobble) > 0.4
    assert design.gain_margins[0] > 2.0 and design.phase_margin > 30.0
    # the whole model: only the heading's first integral stays at 0 (no input moves it)
    full = np.sort_complex(design.full_closed_poles)
    assert sum(abs(e) < 1e-9 for e in full) == 1 and full.real.max() < 1e-9
    assert all(r < 1.0 for r in design.sampled.values())


# ----------------------------------------------------------- closed loop ---
def test_the_loop_applies_the_law_at_each_point_without_delay(all_fmus):
    run = closed_loop.simulate(all_fmus["paper"][3], all_fmus["controller"][3],
                               lambda t: 0.3 if t >= 0.5 else 0.0, t_end=2.0)
    expected = [law(DEFAULTS, r, p, th, thd, w) for r, p, th, thd, w in
                zip(run["phi_ref"], run["phi"], run["theta"], run["theta_dot"], run["psi_dot"])]
    assert np.allclose(run["beta_ref"], expected, rtol=0, atol=1e-15)
    assert np.ptp(run["phi"]) > 0.01         # it did turn


@pytest.mark.parametrize("model", list(variables.MODELS))
def test_a_90_deg_heading_change_settles_and_damps_the_wobble(all_fmus, model, capsys):
    result = closed_loop.heading_change(all_fmus[model][3], all_fmus["controller"][3])
    with capsys.disabled():
        print("\n" + result.report())
    assert math.isfinite(result.settling_time)
    assert abs(result.final_error) <= closed_loop.SETTLE_BAND
    assert result.ratio >= closed_loop.WOBBLE_REDUCTION, result.report()
    assert result.meets_target()
    # through the turn the heading term is at its limit and the wobble term still damps: a
    # steady lean, not the wobble of a turn at the limit (docs/controller.md)
    turn = (result.closed.time >= 7.0) & (result.closed.time <= 12.0)
    assert np.all(np.abs(result.closed["phi_ref"][turn] - result.closed["phi"][turn]) > math.radians(15))
    assert np.ptp(result.closed["theta"][turn]) < math.radians(1.0)
