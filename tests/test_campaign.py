"""Campaigns and maps: the robots drawn, the gains' scaling, the grid syntax, one campaign
serial and on a local Dask cluster (the same rows; each worker loads each FMU once), the
command a report gives reruns its row, and what the commands write."""
import json
import math
import os
import shlex

import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest

from spherical_robot.campaign import runs as campaign, cluster, maps as wobble_map
from spherical_robot.analysis import claims
from spherical_robot import cli
from spherical_robot.cli.campaign import parse_range
from spherical_robot.cli.crosscheck import EXIT_STATUS as EXIT
from spherical_robot.errors import InvalidValue
from spherical_robot.model import population, scenarios
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.codegen import variables
from spherical_robot.model.scenarios import parameter_defaults

MODELS = list(variables.MODELS)
SCENARIOS = ["straight"]          # 5 s: the machinery, not the physics, is under test here
N = 3
# the tests of the serial rows: one xdist worker runs them (the rows once)
SERIAL_ROWS = pytest.mark.xdist_group("campaign-serial-rows")


@pytest.fixture(scope="session")
def fmu3_of(all_fmus):
    return {key: fmus[3] for key, fmus in all_fmus.items()}


@pytest.fixture(scope="module")
def serial_rows(fmu3_of):
    return campaign.run(N, 7, MODELS, SCENARIOS, fmu3_of, progress=False)


def test_a_robot_depends_on_seed_and_index_only():
    forwards = [population.draw(3, i) for i in range(5)]
    backwards = [population.draw(3, i) for i in reversed(range(5))][::-1]
    assert forwards == backwards
    assert population.draw(3, 2) != population.draw(4, 2)
    assert len({tuple(r.values()) for r in forwards}) == 5


def test_robots_stay_in_their_ranges():
    for i in range(200):
        p = population.draw(0, i)
        for name in ("m_H", "m_Y", "m_P", "R_s"):
            assert population.RANGES[name].low <= p[name] <= population.RANGES[name].high
        r = population.RANGES["R_p/R_s"]
        assert r.low <= p["R_p"] / p["R_s"] <= r.high and p["R_p"] < p["R_s"]


def test_scaled_gains_keep_the_default_loops():
    defaults = parameter_defaults("paper")
    reference = population.time_constants(defaults)
    assert reference["speed_loop_s"] == pytest.approx(1.08e-3, rel=0.01)     # ~1 ms, as the defaults
    assert reference["pendulum_fast_s"] == pytest.approx(2.7e-4, rel=0.01)
    for i in range(20):
        p = population.draw(1, i)
        assert population.time_constants(p) == pytest.approx(reference, rel=1e-12)
    assert population.scaled_gains(defaults) == pytest.approx({k: defaults[k] for k in population.GAINS})


def test_bad_campaign_input_is_refused():
    # the library names its parameter, the CLI its option (exit status 2)
    with pytest.raises(InvalidValue, match="n = 0: expected a count >= 1"):
        campaign.runs(0, 1, MODELS, SCENARIOS)
    with pytest.raises(InvalidValue, match="scenarios = 'sideways'"):
        campaign.runs(1, 1, MODELS, ["sideways"])
    with pytest.raises(ValueError, match="seed"):
        population.draw(-1, 0)
    with pytest.raises(SystemExit, match="--workers 0"):
        cli.main(["campaign", "--n", "1", "--workers", "0", "--out", "unused"])
    with pytest.raises(InvalidValue, match="workers = 0"):
        with cluster.client(workers=0):
            pass


def test_the_cli_names_the_option_of_a_refused_parameter(capsys):
    assert cli.main(["campaign", "--n", "0", "--out", "unused"]) == 2
    assert "spherical-robot campaign: --n 0: expected a count >= 1" in capsys.readouterr().err


@pytest.mark.parametrize("text, values", [
    ("0:20:5", [0, 5, 10, 15, 20]),
    ("0:20:3", [0, 10, 20]),
    ("0:1:0.25", [0, 0.25, 0.5, 0.75, 1.0]),
    ("5,10,15", [5, 10, 15]),
    ("15", [15]),
    ("2:2:1", [2]),
])
def test_range_syntax(text, values):
    assert parse_range(text, "--beta") == pytest.approx(values)


@pytest.mark.parametrize("text, message", [
    ("20:0:5", "below START"), ("0:20:0", "COUNT 0"), ("0:1:0.3", "does not reach"),
    ("0:20", "three fields"), ("0:x:5", "'x' is not a number"), ("0:1:-0.5", "must be > 0"),
    ("", "expected"), ("0:nan:3", "not finite"),
])
def test_bad_ranges_are_refused(text, message):
    with pytest.raises(ValueError, match=message):
        parse_range(text, "--beta")


@SERIAL_ROWS
def test_serial_rows_are_complete(serial_rows):
    assert [r["run"] for r in serial_rows] == list(range(N * len(MODELS)))
    for r in serial_rows:
        assert r["error"] is None and r["passed"] is True, r
        assert set(r) == set(campaign.COLUMNS)
        assert (r["max_alpha"] is None) == (r["model"] == "paper")
        assert r["fmu_wall_s"] > 0 and r["mujoco_wall_s"] > 0


@pytest.mark.slow
@SERIAL_ROWS
def test_local_cluster_gives_the_serial_rows_and_loads_each_fmu_once_per_worker(fmu3_of, serial_rows):
    with cluster.client(workers=2) as client:
        rows = campaign.run(N, 7, MODELS, SCENARIOS, fmu3_of, client=client, progress=False)
        loads = cluster.worker_loads(client)
        pids = [os.getpid(), *client.run(os.getpid).values()]
        listening = {c.laddr.ip for pid in pids for c in psutil.Process(pid).net_connections("inet")
                     if c.status == psutil.CONN_LISTEN}
    assert listening == {"127.0.0.1"}          # scheduler, nannies, workers and their HTTP servers
    assert [campaign.comparable(r) for r in rows] == [campaign.comparable(r) for r in serial_rows]
    ran = {w: sum(r["worker"] == w for r in rows) for w in loads}
    models_on = {w: len({r["model"] for r in rows if r["worker"] == w}) for w in loads}
    # each worker extracted each model's FMU it ran exactly once, however many runs it did
    assert loads == models_on, (loads, ran)
    assert sum(ran.values()) == len(rows) > sum(loads.values())


@SERIAL_ROWS
def test_the_reported_command_reruns_the_row(serial_rows, fmu3_of, tmp_path):
    row = max((r for r in serial_rows if r["model"] == "free_yoke"), key=lambda r: r["worst_ratio"])
    argv = shlex.split(campaign.command(row, out=str(tmp_path / "rerun")))
    assert argv[:2] == ["spherical-robot", "crosscheck"]
    assert cli.main(argv[1:] + ["--fmu", str(fmu3_of["free_yoke"])]) == 0
    again = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    # the row is the cross-check itself: the same ladder, reference and verdict, bit for bit
    for s, value in again["max_abs_error"].items():
        assert value == row[f"max_{s}"], s
        assert again["reference"]["error_estimate"].get(s) == row[f"reference_error_{s}"], s
    assert again["max_slip_speed"] == row["max_slip_speed"]
    assert (again["verdict"], again["passed"]) == (row["verdict"], row["passed"])


def test_a_run_the_fmu_rejects_is_a_row_with_its_error(fmu3_of, monkeypatch):
    real = population.draw

    def impossible(seed, index, model="paper"):
        p = real(seed, index, model)
        if index == 1:
            p["R_p"] = 2 * p["R_s"]         # the pendulum outside the hull
        return p
    monkeypatch.setattr(population, "draw", impossible)
    rows = campaign.run(2, 7, ["paper"], SCENARIOS, fmu3_of, progress=False)
    assert rows[0]["error"] is None and rows[0]["passed"] is True
    assert rows[1]["error"] and rows[1]["passed"] is None and rows[1]["max_phi"] is None


def test_campaign_command_writes_its_files(fmu3_of, tmp_path, capsys):
    fmu_dir = fmu3_of["paper"].parent.parent
    out = tmp_path / "c"
    assert cli.main(["campaign", "--n", "2", "--seed", "7", "--model", "all", "--scenarios", "straight",
                     "--out", str(out), "--fmu-dir", str(fmu_dir), "--serial"]) == 0
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 4 and rows[0]["m_H"] == population.draw(7, 0)["m_H"]
    text = (out / "report.md").read_text()
    assert "| paper | straight | 2 | 2 | 0 | 0 | 0 | 0 | 100.0 % |" in text
    assert "spherical-robot crosscheck --model" in text and "histogram_phi.png" in text
    assert "<table>" in (out / "report.html").read_text()
    for name in ("campaign.rrd", "histogram_phi.png", "histogram_alpha.png", "against_parameters.png"):
        assert (out / name).stat().st_size > 1000
    assert "2/2 passed" in capsys.readouterr().out


def test_map_measures_the_turning_manoeuvre(fmu3_of, tmp_path):
    """The default grid point is the paper's manoeuvre: the claims' numbers (README)."""
    rows = wobble_map.run(["paper"], [0.0, 15.0], [1.0], {"paper": {}}, fmu3_of, progress=False)
    still, turning = rows
    assert still["precession_deg_s"] == pytest.approx(0.0, abs=1e-9) and still["radius_m"] == math.inf
    assert still["wobble_frequency_hz"] is None
    assert turning["error"] is None
    assert turning["precession_deg_s"] == pytest.approx(-9.7, abs=0.1)
    # the paper's robot lifts off at 20 s (-67.96 N for 0.39 ms, between the samples); standing, not
    assert turning["normal_force_min_N"] == pytest.approx(-67.96, abs=0.01)
    assert still["normal_force_min_N"] > 19.0
    # the radius against the chord of the circle window: |chord| = 2 R sin(heading change / 2)
    run = fmu_engine.simulate_cs(fmu3_of["paper"], wobble_map.manoeuvre(15.0, 1.0), step=0.01)
    a, b = claims.Phases.of(scenarios.TURNING).circle
    i, j = (int(round(t / 0.01)) for t in (a, b))
    chord = math.hypot(run["X"][j] - run["X"][i], run["Z"][j] - run["Z"][i])
    turned = math.radians(abs(turning["precession_deg_s"])) * (b - a)
    assert turning["radius_m"] == pytest.approx(chord / (2 * math.sin(turned / 2)), rel=0.03)
    assert turning["wobble_amplitude_deg"] > 1.0 and 0.1 < turning["wobble_frequency_hz"] < 5.0
    assert abs(turning["heading_drift_deg_s"]) < abs(turning["precession_deg_s"])
    wobble_map.write(rows, tmp_path, ["paper"], [0.0, 15.0], [1.0],
                     {"beta": "0,15", "psi_dot": "1", "where": "serial", "wall_s": 1.0, "sets": ""})
    assert pq.read_table(tmp_path / "map.parquet").num_rows == 2
    for column, _, _ in wobble_map.MEASURES:
        assert (tmp_path / f"{column}.png").stat().st_size > 1000
    assert (tmp_path / "map.rrd").stat().st_size > 1000 and "<img" in (tmp_path / "map.html").read_text()


def test_map_refuses_a_bad_range(tmp_path):
    with pytest.raises(SystemExit, match="--beta '0:20:x'"):
        cli.main(["map", "--beta", "0:20:x", "--psi-dot", "1", "--out", str(tmp_path)])


def test_the_documented_ranges_are_the_table():
    from pathlib import Path
    text = (Path(__file__).parents[1] / "docs" / "campaigns.md").read_text()
    for name, r in population.RANGES.items():
        line = next(line for line in text.splitlines() if line.startswith(f"| `{name}` |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert (float(cells[1]), float(cells[2]), cells[3]) == (r.low, r.high, r.unit), line


def test_a_killed_campaign_resumes_to_the_same_rows(fmu3_of, serial_rows, tmp_path):
    """Killed midway (SIGKILL: no chance to clean up), the campaign's checkpoint holds the runs
    finished so far; --resume keeps them as they are and runs the others: the rows of one
    uninterrupted run."""
    import subprocess
    import sys
    import time
    fmu_dir = fmu3_of["paper"].parent.parent
    out = tmp_path / "c"
    checkpoint = out / "results.parquet"
    cmd = [sys.executable, "-m", "spherical_robot", "campaign", "--n", str(N), "--seed", "7", "--model", "all",
           "--scenarios", ",".join(SCENARIOS), "--serial", "--fmu-dir", str(fmu_dir), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 900
        while not (checkpoint.is_file() and len(campaign.read_parquet(checkpoint)) >= 2):
            assert proc.poll() is None, "the campaign ended before it could be killed midway"
            assert time.monotonic() < deadline, "no checkpoint after 900 s"
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait()
    before = campaign.read_parquet(checkpoint)
    assert 2 <= len(before) < N * len(MODELS), len(before)
    assert cli.main(["campaign", "--resume", str(out), "--serial", "--fmu-dir", str(fmu_dir)]) == 0
    after = campaign.read_parquet(checkpoint)
    assert after[:len(before)] == before                     # finished runs kept, wall times too
    assert [campaign.comparable(r) for r in after] == [campaign.comparable(r) for r in serial_rows]
    assert "resumed with" in (out / "report.md").read_text()


def test_resume_refuses_a_definition_and_a_folder_without_a_campaign(tmp_path, capsys):
    with pytest.raises(SystemExit, match="--n: the campaign in"):
        cli.main(["campaign", "--resume", str(tmp_path), "--n", "3"])
    assert cli.main(["campaign", "--resume", str(tmp_path)]) == 2
    assert "no campaign.json" in capsys.readouterr().err


def test_the_scaled_motor_set_is_the_plausible_one_scaled_by_the_pendulum_s_weight():
    from spherical_robot.model import motors
    assert motors.scaled(parameter_defaults("paper")) == motors.PLAUSIBLE
    for i in range(5):
        p = population.draw(2, i)
        ratio = p["m_P"] * p["R_p"] / (parameter_defaults()["m_P"] * parameter_defaults()["R_p"])
        s = motors.scaled(p)
        assert s["T_s_max"] == pytest.approx(ratio) and s["T_p_max"] == pytest.approx(ratio)
        assert (s["psi_dot_max"], s["beta_dot_ref_max"]) == (20.0, 2.0)
    with pytest.raises(InvalidValue, match="limits = 'fast': expected one of plausible, scaled or a JSON file"):
        campaign.runs(1, 1, MODELS, SCENARIOS, limits="fast")


def test_a_campaign_with_a_motor_set_and_a_floor_records_them_and_reruns_them(fmu3_of, tmp_path, capsys):
    """--limits scaled --set mu=...: each row holds the motor set's values for its robot and the
    floor's friction; rolling from rest needs some friction, so the FMU warns at t = 0 that a
    floor of mu 1e-4 would let it slip (slip_start), and the command the report gives reruns
    the row bit for bit, its motors and floor too."""
    from spherical_robot.model import motors
    fmu_dir = fmu3_of["paper"].parent.parent
    out = tmp_path / "c"
    assert cli.main(["campaign", "--n", "1", "--seed", "7", "--model", "all", "--scenarios", "straight",
                     "--limits", "scaled", "--set", "mu=1e-4", "--out", str(out), "--fmu-dir", str(fmu_dir),
                     "--serial"]) == 0
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert json.loads((out / "campaign.json").read_text())["limits"] == "scaled"
    for row in rows:
        robot = population.draw(7, 0, row["model"])
        assert row["limits"] == "scaled" and row["mu"] == 1e-4 and row["sets"] is None
        assert {k: row[k] for k in motors.NAMES} == pytest.approx(motors.scaled(robot, row["model"]))
        assert row["slip_start"] == 0.0 and row["fmu_friction_ratio_max"] > 1e-4
        assert row["verdict"] == "pass"       # a pass stays one: MuJoCo's floor (friction 100) agrees
    assert "the plausible set scaled to each robot; set for every run: mu = 0.0001" in (out / "report.md").read_text()
    row = rows[1]
    argv = shlex.split(campaign.command(row, out=str(tmp_path / "rerun")))
    assert "--set mu=0.0001" in " ".join(argv) and f"--set T_s_max={row['T_s_max']!r}" in " ".join(argv)
    assert cli.main(argv[1:] + ["--fmu", str(fmu3_of[row["model"]])]) == 0
    again = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for s, value in again["max_abs_error"].items():
        assert value == row[f"max_{s}"], s
    assert again["domain"]["slip"][0]["start"] == 0.0


def test_a_campaign_refuses_a_start_value_and_an_unknown_motor_set(tmp_path, capsys):
    assert cli.main(["campaign", "--n", "1", "--set", "theta=0.1", "--out", str(tmp_path)]) == 2
    assert "--set theta: a start value; a campaign sets parameters only" in capsys.readouterr().err
    assert cli.main(["campaign", "--n", "1", "--limits", "fast", "--out", str(tmp_path)]) == 2
    assert "--limits fast: expected one of plausible, scaled or a JSON file" in capsys.readouterr().err


def test_a_slip_takes_a_failing_run_outside_the_domain():
    """verdict: with mu set, the FMU's slip warnings are where the run leaves the domain, as
    its lift-offs are: a run that is not a pass is outside the domain, and says where."""
    from spherical_robot.crosscheck import verdict
    text = ("at t = 5 s friction_ratio = 38.1243 > mu = 0.8: rolling without slip needs more friction than the "
            "floor's; the real robot would slip here (the model keeps it rolling)")
    slips = verdict.fmu_warned_slip([text, "at t = 20 s normal_force = -67.9 N < 0: ..."])
    assert slips == [{"start": 5.0, "end": 5.0, "by": "fmu", "friction_ratio": 38.1243, "mu": 0.8}]
    dom = {"lift_off_detail": [], "slip": slips}
    assert verdict.domain_left(dom) == [[5.0, 5.0]] and verdict.domain_left(dom, slips=False) == []
    assert verdict.decide({"phi": False}, {"phi": True}, bool(verdict.domain_left(dom))) == verdict.OUTSIDE_DOMAIN
    assert verdict.decide({"phi": True}, {"phi": True}, True) == verdict.PASS

    class Estimate:
        reasons = []
    m = {"checks": {}}
    assert verdict.reasons(verdict.OUTSIDE_DOMAIN, m, Estimate(), [], slips) == [
        "slip at 5 s: rolling needs friction_ratio 38.1 > mu = 0.8, more friction than the floor gives; "
        "the FMU keeps it rolling"]


def test_map_with_the_plausible_motors_runs_each_point_with_them(fmu3_of, tmp_path):
    """map --limits plausible: the paper's robot no longer lifts off at the 20 s step (the
    motor set's torque limits keep the pendulum's kick below what the floor can carry)."""
    fmu_dir = fmu3_of["paper"].parent.parent
    assert cli.main(["map", "--beta", "15", "--psi-dot", "1", "--limits", "plausible", "--serial",
                     "--fmu-dir", str(fmu_dir), "--out", str(tmp_path)]) == 0
    (row,) = pq.read_table(tmp_path / "map.parquet").to_pylist()
    assert row["error"] is None and row["normal_force_min_N"] > 0.0
    assert "--limits plausible" in (tmp_path / "map.md").read_text()
    assert cli.main(["map", "--beta", "15", "--psi-dot", "1", "--limits", "fast", "--out", str(tmp_path)]) == 2


def test_a_drawn_manoeuvre_depends_on_its_seed_and_index_and_keeps_to_its_ranges():
    a, b = scenarios.named("random:3:4"), scenarios.named("random:3:4")
    assert a == b and a != scenarios.named("random:3:5") and a != scenarios.named("random:4:4")
    for index in range(30):
        sc = scenarios.random_manoeuvre(1, index)
        assert sc.t_end == scenarios.RANDOM_T_END and sc.parameters == {"servo": True}
        sc.check_grid(scenarios.RANDOM_GRID_S)                   # every switch on the 10 ms grid
        times = [t for t, _ in sc.schedule]
        assert times == sorted(times) and times[0] == 0.0 and times[-1] <= sc.t_end - 1.0
        assert sc.schedule[0][1]["beta_ref"] == 0.0
        for _, change in sc.schedule:
            if "psi_dot_ref" in change:
                assert scenarios.RANDOM_PSI_DOT_REF[0] <= change["psi_dot_ref"] <= scenarios.RANDOM_PSI_DOT_REF[1]
            if "beta_ref" in change:
                assert abs(math.degrees(change["beta_ref"])) <= scenarios.RANDOM_BETA_REF_DEG[1] + 1e-12
    # ramps (staircases, RANDOM_RAMP_STAIR_S apart) and steps (a change alone) both occur
    gaps = np.concatenate([np.diff([t for t, _ in scenarios.random_manoeuvre(1, i).schedule] + [20.0])
                           for i in range(30)])
    assert np.any(np.isclose(gaps, scenarios.RANDOM_RAMP_STAIR_S))
    steps = [i for i in range(1, len(gaps)) if gaps[i - 1] >= 1.0 and gaps[i] >= 1.0]
    assert steps
    for bad in ("random:1", "random:-1:2", "random:x:2", "sideways"):
        with pytest.raises(InvalidValue, match=r"expected one of free, rocking, straight, turning or random:SEED:INDEX"):
            scenarios.named(bad)


def test_a_campaign_of_drawn_manoeuvres_reruns_each_one_by_its_name(fmu3_of, tmp_path):
    """--scenarios random: robot i runs manoeuvre random:SEED:i; the row's command names it,
    and reruns the row bit for bit."""
    rows = campaign.run(1, 5, ["paper"], ["random"], fmu3_of, limits="scaled", progress=False)
    (row,) = rows
    assert row["scenario"] == "random" and row["error"] is None and row["verdict"] == "pass"
    argv = shlex.split(campaign.command(row, out=str(tmp_path / "rerun")))
    assert argv[argv.index("--scenario") + 1] == "random:5:0"
    assert cli.main(argv[1:] + ["--fmu", str(fmu3_of["paper"])]) == 0
    again = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for s, value in again["max_abs_error"].items():
        assert value == row[f"max_{s}"], s
    assert again["verdict"] == row["verdict"]


def test_a_map_over_a_motor_limit_sweeps_it_across_in_place_of_the_speed(fmu3_of, tmp_path):
    """map --axis T_p_max=...: the pendulum motor's limit across the heatmaps; below what holding
    the pendulum at 15 deg takes (m_P g R_p sin 15 deg = 0.23 N.m) the wobble falls."""
    fmu_dir = fmu3_of["paper"].parent.parent
    assert cli.main(["map", "--beta", "15", "--psi-dot", "1", "--axis", "T_p_max=0.05,0.35", "--limits",
                     "plausible", "--serial", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path)]) == 0
    weak, strong = pq.read_table(tmp_path / "map.parquet").to_pylist()
    assert (weak["axis"], weak["axis_value"], strong["axis_value"]) == ("T_p_max", 0.05, 0.35)
    assert weak["wobble_amplitude_deg"] < 0.5 * strong["wobble_amplitude_deg"]
    assert "T_p_max 0.05,0.35 (2 values) at psi_dot_ref 1 rad/s" in (tmp_path / "map.md").read_text()
    assert (tmp_path / "wobble_amplitude_deg.png").stat().st_size > 1000


def test_map_refuses_an_axis_it_cannot_sweep(tmp_path, capsys):
    assert cli.main(["map", "--beta", "15", "--psi-dot", "0.5,1", "--axis", "T_p_max=0.1,0.2",
                     "--out", str(tmp_path)]) == 2
    assert "--psi-dot, which then takes one value, not 2" in capsys.readouterr().err
    assert cli.main(["map", "--beta", "15", "--psi-dot", "1", "--axis", "torque=1,2", "--out", str(tmp_path)]) == 2
    assert "--axis torque: expected a numeric parameter of the model" in capsys.readouterr().err


def test_a_campaign_on_the_coulomb_floor_draws_mu_per_robot_and_reruns_each_row(fmu3_of, tmp_path):
    """--floor coulomb --draw mu=0.5:1.0: each run is its model's Coulomb FMU against MuJoCo at
    the same friction; mu is drawn per robot from (seed, robot) apart from the robot's own draw
    (the robots are a rolling campaign's), the row records floor and mu, nothing leaves the
    domain, and the report's command reruns the row bit for bit."""
    fmu_dir = fmu3_of["paper"].parent.parent
    out = tmp_path / "c"
    assert cli.main(["campaign", "--n", "2", "--seed", "7", "--model", "all", "--scenarios", "straight",
                     "--floor", "coulomb", "--draw", "mu=0.5:1.0", "--out", str(out), "--fmu-dir", str(fmu_dir),
                     "--serial"]) == 0
    spec = json.loads((out / "campaign.json").read_text())
    assert spec["floor"] == "coulomb" and spec["draws"] == [["mu", 0.5, 1.0]]
    rows = pq.read_table(out / "results.parquet").to_pylist()
    mus = {}
    for row in rows:
        robot = population.draw(7, row["robot"], row["model"])
        assert all(row[k] == robot[k] for k in population.PARAMETERS)     # the robot as without the draw
        assert row["floor"] == "coulomb" and 0.5 <= row["mu"] <= 1.0
        mus.setdefault(row["robot"], set()).add(row["mu"])
        assert row["verdict"] in ("pass", "inconclusive") and row["lift_off_start"] is None, row["verdict_reason"]
    assert all(len(m) == 1 for m in mus.values()) and mus[0] != mus[1]   # one mu per robot, each its own
    assert "on the Coulomb floor" in (out / "report.md").read_text()
    row = rows[-1]
    argv = shlex.split(campaign.command(row, out=str(tmp_path / "rerun")))
    assert "--floor coulomb" in " ".join(argv) and f"--set mu={row['mu']!r}" in " ".join(argv)
    assert cli.main(argv[1:] + ["--fmu", str(fmu3_of[variables.on_floor(row["model"], "coulomb").key])]) == EXIT[row["verdict"]]
    again = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for s, value in again["max_abs_error"].items():
        assert value == row[f"max_{s}"], s


def test_a_draw_outside_the_parameters_range_is_refused_naming_it(tmp_path, capsys):
    for draw, message in (("mu=-0.1:0.5", "--draw mu -0.1:0.5: expected LOW:HIGH with LOW <= HIGH inside mu's range"),
                          ("mu=0.9:0.5", "--draw mu 0.9:0.5: expected LOW:HIGH"),
                          ("Y=0.2:0.3", "--draw Y: expected a numeric parameter"),
                          ("mu=0.5", "--draw mu=0.5: expected NAME=LOW:HIGH")):
        code = cli.main(["campaign", "--n", "1", "--floor", "coulomb", "--draw", draw, "--out", str(tmp_path)])
        assert code == 2 and message in capsys.readouterr().err, draw


def test_a_map_on_the_coulomb_floor_runs_the_coulomb_fmus(fmu3_of, tmp_path):
    """map --floor coulomb: each point on its model's Coulomb FMU; with the plausible motors on
    mu 100 (nothing slides or lifts) its measures are the rolling map's; with the ideal servo on
    mu 0.8 the paper's robot no longer needs the floor to pull (its normal force stays >= 0)."""
    from spherical_robot.model import motors
    fmu_dir = fmu3_of["paper"].parent.parent
    gentle = dict(motors.PLAUSIBLE, mu=100.0)
    coulomb = {m: fmu3_of[variables.on_floor(m, "coulomb").key] for m in ("paper",)}
    on_floor = wobble_map.run(["paper"], [15.0], [1.0], {"paper": gentle}, coulomb, progress=False)[0]
    rolling = wobble_map.run(["paper"], [15.0], [1.0], {"paper": gentle}, fmu3_of, progress=False)[0]
    for column, _, _ in wobble_map.MEASURES:
        if isinstance(rolling[column], float) and math.isfinite(rolling[column]):
            assert on_floor[column] == pytest.approx(rolling[column], rel=1e-4, abs=1e-6), column
    out = tmp_path / "m"
    assert cli.main(["map", "--beta", "15", "--psi-dot", "1.0", "--floor", "coulomb", "--set", "mu=0.8",
                     "--serial", "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 0
    row = pq.read_table(out / "map.parquet").to_pylist()[0]
    assert row["error"] is None and row["normal_force_min_N"] >= 0.0
    assert "on the Coulomb floor" in (out / "map.md").read_text()
