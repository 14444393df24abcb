"""The FMU says where its model holds (issue 19, item 6): the outputs normal_force (the floor's
vertical reaction that rolling on the floor needs, positive pushing up) and friction_ratio (the
tangential reaction over it), checked against the weight at rest and against the momentum
balance of the FMU's own trajectory, computed here from the states alone (numpy rotations, no
generated code); and the warnings (logStatusWarning, once per excursion) where a robot would
lift off or, with the friction coefficient mu, slip. For every model."""
import math

import fmpy
import numpy as np
import pytest

from spherical_robot.codegen import variables
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.engines import reference
from spherical_robot.fmu import fmi
from cs_run import Run, warned_at
from spherical_robot.model import population, scenarios
from spherical_robot.model.rotations import rot_x, rot_y, rot_z

TURNING = scenarios.TURNING
CAP = 1e6       # friction_ratio where normal_force <= 0 (SR_FRICTION_RATIO_MAX)


def weight(p):
    return (p["m_H"] + p["m_Y"] + p["m_P"]) * p["g"]


# ------------------------------------------------------------------ at rest ---
@pytest.mark.parametrize("version", [2, 3])
def test_at_rest_the_floor_carries_the_weight(model_fmus, model, version):
    """Default robot, servo off, no inputs: normal_force is the total weight (m_H + m_Y + m_P) g
    to 1e-9, friction_ratio 0, no warning; in Co-Simulation and in Model Exchange."""
    p = scenarios.parameter_defaults(model.key)
    for kind in ("cs", "me"):
        log = []
        inst = fmi.Instance(model_fmus[version], kind, logging_on=True,
                            logger=lambda status, category, text: log.append((status, text)))
        inst.initialize()
        if kind == "cs":
            for k in range(10):
                inst.do_step(0.1 * k, 0.1)
        N, ratio = inst.get(["normal_force", "friction_ratio"])
        inst.terminate()
        inst.free()
        print(f"{model.key} FMI {version} {kind}: normal_force {N!r} N, weight {weight(p)!r} N, "
              f"friction_ratio {ratio!r}")
        assert N == pytest.approx(weight(p), rel=1e-9, abs=0)
        assert ratio == 0.0
        assert not [t for s, t in log if s != fmi.OK], log


# ---------------------------------------------- against the momentum balance ---
def pendulum_offset(model, s):
    """The pendulum's centre of mass from the hull centre, world frame, at each sample (numpy
    rotations: G_R_P = R_Y(phi) R_X(theta) [R_Z(alpha)] R_X(beta), offset (0, -R_p, 0))."""
    R = rot_y(s["phi"]) @ rot_x(s["theta"])
    if "alpha" in model.by_name:
        R = R @ rot_z(s["alpha"])
    R = R @ rot_x(s["beta"])
    return R[..., :, 1]       # times -R_p: the column of the body's y axis


def second_derivative(y, h):
    """d2y/dt2 at the samples 2..n-3, the five-point formula: error O(h^4)."""
    return (-y[4:] + 16 * y[3:-1] - 30 * y[2:-2] + 16 * y[1:-3] - y[:-4]) / (12 * h**2)


@pytest.fixture(scope="module")
def turning_runs(all_fmus):
    """Each model's turning manoeuvre, FMI 3 Co-Simulation at 10 ms, rtol 1e-10."""
    return {key: Run(all_fmus[key][3], TURNING, {"rtol": 1e-10}) for key in variables.MODELS}


def test_normal_force_is_the_vertical_momentum_balance(turning_runs, model):
    """normal_force = m g + m_P d2y_P/dt2 (the hull's and the yoke's centres of mass stay at height
    R_s), with the pendulum's height y_P from the FMU's states and differentiated numerically
    (five points, 10 ms: about 4e-7 N of truncation error); away from the input switches (5 s,
    20 s), whose 1 ms servo transients 10 ms samples do not resolve. The tangential force
    likewise, m d2X/dt2 + m_P d2x_P/dt2 in X and in Z: friction_ratio too."""
    run = turning_runs[model.key]
    p, h = run.p, 0.01
    m = p["m_H"] + p["m_Y"] + p["m_P"]
    offset = -p["R_p"] * pendulum_offset(model, run)
    ddot = lambda y: second_derivative(y, h)
    N_balance = weight(p) + p["m_P"] * ddot(offset[:, 1])
    F_x = m * ddot(run["X"]) + p["m_P"] * ddot(offset[:, 0])
    F_z = m * ddot(run["Z"]) + p["m_P"] * ddot(offset[:, 2])
    t = run.time[2:-2]
    quiet = t > 0.5
    for ts in TURNING.switch_times():
        quiet &= np.abs(t - ts) > 0.5
    N = run["normal_force"][2:-2][quiet]
    ratio = run["friction_ratio"][2:-2][quiet]
    err_N = np.abs(N - N_balance[quiet])
    err_ratio = np.abs(ratio - np.hypot(F_x, F_z)[quiet] / N_balance[quiet])
    print(f"{model.key}: normal_force {N.min():.6f}..{N.max():.6f} N (weight {weight(p):.4f} N), "
          f"max |N - balance| {err_N.max():.2e} N; friction_ratio up to {ratio.max():.4f}, "
          f"max |difference| {err_ratio.max():.2e}")
    assert err_N.max() < 1e-7 * weight(p)
    assert err_ratio.max() < 1e-6 * ratio.max()
    # the check is not of a constant: the turn loads and unloads the floor, and needs friction
    assert np.ptp(N) > 1e-2 * weight(p) and ratio.max() > 0.05


def test_normal_force_at_the_kick_is_the_reference_s(turning_runs, model):
    """Where beta_ref steps back at 20 s the servo's torque jumps, and the accelerations with it:
    the normal force at the state there with the new inputs, as the FMU reports it (Get after
    Set) and as the Python reference's generated equations give it."""
    run, sc = turning_runs[model.key], TURNING
    fmu = fmi.Instance(run.fmu_path)
    x = {n: run[n][2000] for n in scenarios.state_names(model.key)}
    fmu.set({**run.p, **x, **sc.inputs_at(19.99)})
    fmu.initialize()
    fmu.set(sc.inputs_at(20.0))
    N, ratio = fmu.get(["normal_force", "friction_ratio"])
    fmu.free()
    eq = reference.Equations(model.key)
    F = eq.contact_force(np.array(list(x.values())), run.p, sc.inputs_at(20.0))
    print(f"{model.key}: at the kick N = {N:.6g} N (reference {F[1]:.6g} N), friction_ratio {ratio:.6g}")
    assert N == pytest.approx(F[1], rel=1e-9, abs=1e-9 * weight(run.p))
    expected_ratio = np.hypot(F[0], F[2]) / F[1] if F[1] > 0 else CAP
    assert ratio == pytest.approx(min(expected_ratio, CAP), rel=1e-9)


# --------------------------------------------------------------- warnings ---
# What the turning manoeuvre does to the floor (measured; docs/model.md): the paper's robot needs
# the floor to pull at 20 s, where beta_ref steps back to 0 with the robot tilted (-68 N, for
# 0.39 ms); the free-yoke robot's yoke pitches instead and its normal force stays above 19 N.
LIFT_OFF = {"paper": [(20.0, -67.96)], "free_yoke": []}
# A robot of the population's corner (heavy pendulum, large hull; gains scaled as a campaign
# scales them) whose free-yoke model lifts off at 20 s (-387 N, for 0.73 ms), as it does in MuJoCo
CORNER = {"m_H": 0.3, "m_Y": 0.2, "m_P": 2.0, "R_s": 0.25, "R_p": 0.2}


def corner_robot(model):
    return {**CORNER, **population.scaled_gains(CORNER, model.key)}


def test_lift_off_is_warned_once_where_the_floor_would_have_to_pull(turning_runs, model):
    """Default mu (0: off): the only warnings on the turning manoeuvre are the lift-offs, one
    per excursion below 0, naming its first point's time and normal force; none where the
    normal force stays positive (the free-yoke robot, the paper's before 20 s)."""
    run = turning_runs[model.key]
    seen = warned_at(run.warnings("lift off"))
    print(f"{model.key}: min normal_force at the samples {run['normal_force'].min():.4f} N; "
          f"warnings {seen}")
    assert len(seen) == len(LIFT_OFF[model.key])
    for (t, N), (t_expected, N_expected) in zip(seen, LIFT_OFF[model.key]):
        assert t == t_expected and N == pytest.approx(N_expected, abs=0.01)
    # and one at each lift-off's end: nothing else
    assert len(run.warnings("pulled the hull")) == len(seen)
    assert all("lift off" in w or "pulled the hull" in w for w in run.warnings())
    assert run.statuses == {fmi.OK}     # a warning is logged, the calls return OK
    assert np.all(run["normal_force"] > 19.0)      # the samples: 10 ms misses the 0.39 ms pull


@pytest.mark.parametrize("version", [2, 3])
def test_a_corner_robot_lifts_off_at_20_s(all_fmus, model, version):
    """The corner robot: its free-yoke model lifts off at the kick (one warning, though the
    normal force stays negative over several communication points of 0.1 ms and the solver's
    steps between them), its paper model does not."""
    path = all_fmus[model.key][version]
    short = scenarios.Scenario("short", "", 20.01, TURNING.parameters, {}, TURNING.schedule)
    coarse = Run(path, short, corner_robot(model), outputs=["normal_force"])
    fine = Run(path, short, corner_robot(model), step=1e-4, t_start=19.99, outputs=["normal_force"])
    negative = fine.time[fine["normal_force"] < 0]
    print(f"{model.key} FMI {version}: warnings {warned_at(coarse.warnings())}; normal force below 0 at "
          f"{len(negative)} points of 0.1 ms, min {fine['normal_force'].min():.1f} N")
    for run in (coarse, fine):
        assert run.statuses == {fmi.OK}
        seen = warned_at(run.warnings("lift off"))
        if model.key == "free_yoke":
            assert len(seen) == 1 and seen[0][0] == 20.0 and seen[0][1] == pytest.approx(-387.2, abs=0.1)
        else:
            assert seen == []
    if model.key == "free_yoke":
        # the samples (before the Set at each point): below 0 from the first after the kick on
        assert 5 <= len(negative) <= 9 and negative[0] == pytest.approx(20.0001, abs=1e-9)
    else:
        assert len(negative) == 0


def test_lift_off_is_warned_in_model_exchange(all_fmus, model):
    """FMI 3 Model Exchange under FMPy's CVODE: EnterContinuousTimeMode after the input event at
    20 s is a point the FMU watches, so the kick is seen there as in Co-Simulation."""
    log = []
    fmpy.simulate_fmu(all_fmus[model.key][3], fmi_type="ModelExchange", stop_time=21.0,
                      output_interval=0.01, relative_tolerance=1e-8, debug_logging=True,
                      start_values=TURNING.with_parameters({}, model=model.key),
                      input=fmu_engine.input_table(TURNING), output=["normal_force"],
                      logger=lambda env, status, category, message: log.append(
                          (status, category.decode(), message.decode())))
    seen = warned_at([m for s, c, m in log if s == fmi.WARNING and c == "logStatusWarning" and "lift off" in m])
    print(f"{model.key}: Model Exchange warnings {seen}")
    assert len(seen) == len(LIFT_OFF[model.key])
    for (t, N), (t_expected, N_expected) in zip(seen, LIFT_OFF[model.key]):
        assert t == t_expected and N == pytest.approx(N_expected, abs=0.05)     # CVODE's state


def test_a_lift_off_s_end_says_how_long_how_deep_and_how_hard_the_floor_pulled(turning_runs, all_fmus):
    """The paper's robot at 20 s: the warning at the lift-off's end gives its start, duration,
    smallest normal force and pull impulse over the points the FMU watched (the embedded
    solver's, 10 ms communication points apart): what the cross-check's domain reads
    (verdict.fmu_warned_lift_off). Against the same FMU at 10 us communication points after
    the kick, whose samples resolve the pull: the impulse to 2 %, the duration to 20 us."""
    from spherical_robot.crosscheck import verdict
    run = turning_runs["paper"]
    (span,) = verdict.fmu_warned_lift_off(run.warnings(), run.time[-1])
    fine = Run(all_fmus["paper"][3], scenarios.Scenario("short", "", 20.002, TURNING.parameters, {},
                                                         TURNING.schedule),
               {"rtol": 1e-10}, step=1e-5, t_start=19.99, outputs=["normal_force"])
    # a communication point's outputs are read before the next inputs are set: the kick's own
    # point (20 s with the new inputs) is the start warning's
    (t_kick, n_kick), = warned_at(run.warnings("lift off"))
    after = fine.time > t_kick
    t = np.concatenate([[t_kick], fine.time[after]])
    n = np.concatenate([[n_kick], fine["normal_force"][after]])
    pulled = t[n < 0]
    impulse = np.trapezoid(np.maximum(-n, 0.0), t)
    print(f"paper at 20 s: warned {span}; 10 us samples: {pulled[0]:.6f}-{pulled[-1]:.6f} s, min {n.min():.3f} N, "
          f"impulse {impulse:.4e} N.s")
    assert span["start"] == 20.0 and span["normal_force_min"] == pytest.approx(n.min(), rel=0.02)
    assert span["end"] - span["start"] == pytest.approx(pulled[-1] - pulled[0], abs=2e-5)
    assert span["pull_impulse"] == pytest.approx(impulse, rel=0.02)


def test_model_exchange_watches_the_same_points_in_fmi_2_and_3(all_fmus, model):
    """The FMU watches its domain at each CompletedIntegratorStep: FMI 3.0's ModelExchange
    declares needsCompletedIntegratorStep (its default is false, and FMPy then skips the call,
    where FMI 2.0's default has it called), so both versions warn at the same points. On a
    floor of mu 0.05 the turning manoeuvre's friction ratio leaves the cone at every kick and
    in between (it reaches 0.08 to 0.11 away from them)."""
    assert fmpy.read_model_description(all_fmus[model.key][3]).modelExchange.needsCompletedIntegratorStep
    warnings = {}
    for version in (2, 3):
        log = []
        fmpy.simulate_fmu(all_fmus[model.key][version], fmi_type="ModelExchange", stop_time=21.0,
                          output_interval=0.01, relative_tolerance=1e-8, debug_logging=True,
                          start_values=TURNING.with_parameters({"mu": 0.05}, model=model.key),
                          input=fmu_engine.input_table(TURNING), output=["friction_ratio"],
                          # FMI 2.0's logger also takes the instance's name
                          logger=lambda *args: log.append((args[-3], args[-2].decode(), args[-1].decode())))
        # each warning names its function, fmi2... or fmi3...
        warnings[version] = [m.removeprefix(f"fmi{version}") for s, c, m in log
                             if s == fmi.WARNING and c == "logStatusWarning"]
    print(f"{model.key}: Model Exchange warnings, FMI 2 {len(warnings[2])}, FMI 3 {len(warnings[3])}")
    assert len(warnings[2]) > 3
    assert warnings[3] == warnings[2]


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_slip_is_warned_where_the_friction_ratio_exceeds_mu(turning_runs, all_fmus, model, mu):
    """With mu = 0.5 the turning manoeuvre would slip where the servo kicks: at the start (the
    speed loop's step, ratio 14 to 17), at 5 s (38) and at 20 s (the paper's right after its
    lift-off); in between the ratio stays below 0.11 (test above). With mu = 0 (the default),
    no such warning."""
    run = turning_runs[model.key] if mu == 0.0 else Run(all_fmus[model.key][3], TURNING, {"mu": mu},
                                                        outputs=["normal_force", "friction_ratio"])
    slips = warned_at(run.warnings("slip"))
    print(f"{model.key}, mu = {mu}: slip warnings {slips}")
    if mu == 0.0:
        assert slips == []
        return
    assert [round(t) for t, _ in slips] == [0, 5, 20]
    assert run.statuses == {fmi.OK}
    assert all(ratio > mu for _, ratio in slips)
    assert slips[0][1] == pytest.approx(run["friction_ratio"][0], rel=1e-5)     # at the start
    assert 20.0 <= slips[2][0] < 20.001
    # a slip is warned in contact only: the paper's robot slips once its lift-off ends
    lift_off = warned_at(run.warnings("lift off"))
    if lift_off:
        assert lift_off[0][0] < slips[2][0]
