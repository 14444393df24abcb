"""SSP packages: the writer against the SSP 1.0 schema (tests/data/ssp1, the standard's own
XSDs), the reader, and the project's master against ecos on the same package and step.

The system here is two robots, the second's servo references driven by the first's outputs
(a leader and a follower): it needs nothing beyond the robot FMU and it exercises
connections both engines pass on every step. The connections are the test's own (they
join differently named variables); the heading-control package (at the end) derives its
own from the variable tables."""
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from rrd_reading import Recording

from spherical_robot import cli
from spherical_robot.cosim import loops, master, system
from spherical_robot.model import scenarios
from spherical_robot.fmu import ssp
from spherical_robot.codegen import variables
from spherical_robot.engines import ecos, fmu as fmu_engine
from spherical_robot.model.trajectory import Trajectory

SCHEMAS = Path(__file__).parent / "data" / "ssp1"
STEP = 0.01
TOLERANCE = 1e-9        # absolute, in each output's SI unit


def ssd_schema() -> etree.XMLSchema:
    """The SSD schema with the parameter-value schema beside it, so that inline
    ssv:ParameterSet elements (xs:any, processContents lax) are validated too."""
    wrapper = f"""<xs:schema xmlns:xs="http://www.w3.org/2001/XMLSchema">
      <xs:import namespace="{ssp.NS['ssd']}" schemaLocation="{(SCHEMAS / 'SystemStructureDescription.xsd').as_uri()}"/>
      <xs:import namespace="{ssp.NS['ssv']}" schemaLocation="{(SCHEMAS / 'SystemStructureParameterValues.xsd').as_uri()}"/>
    </xs:schema>"""
    return etree.XMLSchema(etree.fromstring(wrapper.encode()))


def ssd_of(path) -> etree._Element:
    with zipfile.ZipFile(path) as z:
        return etree.fromstring(z.read(ssp.SSD))


def assert_valid(doc):
    schema = ssd_schema()
    assert schema.validate(doc), "\n".join(str(e) for e in schema.error_log)


LEADER_INPUTS = {"servo": True, "psi_dot_ref": 1.0, "beta_ref": math.radians(15.0)}
FOLLOW = [ssp.Connection("leader", "beta", "follower", "beta_ref"),
          ssp.Connection("leader", "psi_dot", "follower", "psi_dot_ref")]
RECORD = {"leader": ["phi", "theta", "beta", "psi_dot"],
          "follower": ["phi", "theta", "beta", "psi_dot", "beta_ref", "psi_dot_ref"]}


@pytest.fixture(scope="module")
def follow_ssp(fmus, tmp_path_factory):
    paper = variables.model("paper")
    components = [ssp.Component("leader", fmus[2], paper), ssp.Component("follower", fmus[2], paper)]
    return ssp.write(tmp_path_factory.mktemp("ssp") / "Follow.ssp", "Follow", components, FOLLOW,
                     {"leader": LEADER_INPUTS, "follower": {"servo": True}}, stop_time=8.0)


def test_the_ssd_is_valid_ssp_1_0(follow_ssp):
    doc = ssd_of(follow_ssp)
    assert_valid(doc)
    with zipfile.ZipFile(follow_ssp) as z:
        assert sorted(z.namelist()) == [ssp.SSD, "resources/SphericalRobot.fmu"]


def test_the_schema_check_can_fail(follow_ssp):
    """A connector without its kind, and an inline parameter without its value, are refused:
    the SSD schema and, through the lax wildcard, the parameter-value schema are both applied."""
    schema = ssd_schema()
    doc = ssd_of(follow_ssp)
    del doc.find(".//ssd:Connector", ssp.NS).attrib["kind"]
    assert not schema.validate(doc) and "kind" in str(schema.error_log)
    doc = ssd_of(follow_ssp)
    del doc.find(".//ssv:Real", ssp.NS).attrib["value"]
    assert not schema.validate(doc) and "value" in str(schema.error_log)


def test_the_package_reads_back_as_written(follow_ssp):
    with ssp.read(follow_ssp) as system:
        assert system.name == "Follow" and list(system.fmus) == ["leader", "follower"]
        assert system.connections == FOLLOW
        assert system.parameters == {"leader": LEADER_INPUTS, "follower": {"servo": True}}   # exact doubles
        assert system.parameter_sets == ("parameters",)
        assert (system.start_time, system.stop_time) == (0.0, 8.0)
        folder = system.fmus["leader"].parent
        assert folder.is_dir()
    assert not folder.exists(), "the extracted package outlived its System"


def test_bad_connections_and_parameters_are_refused(fmus, tmp_path):
    paper = variables.model("paper")
    a, b = ssp.Component("a", fmus[2], paper), ssp.Component("b", fmus[2], paper)
    with pytest.raises(ValueError, match=r"'beta_ref' is not an output of a"):
        ssp.write(tmp_path / "x.ssp", "X", [a, b], [ssp.Connection("a", "beta_ref", "b", "beta")], {}, stop_time=1)
    with pytest.raises(ValueError, match=r"no component 'c'"):
        ssp.write(tmp_path / "x.ssp", "X", [a, b], [ssp.Connection("a", "beta", "c", "beta_ref")], {}, stop_time=1)
    with pytest.raises(ValueError, match=r"a has no parameters, inputs or states \['m_X'\]"):
        ssp.write(tmp_path / "x.ssp", "X", [a, b], [], {"a": {"m_X": 1.0}}, stop_time=1)


def test_the_master_on_one_robot_is_the_fmu_engine(fmus, tmp_path):
    """One component with constant inputs: the master steps it as engines.fmu does."""
    path = ssp.write(tmp_path / "One.ssp", "One", [ssp.Component("robot", fmus[2], variables.model("paper"))], [],
                     {"robot": LEADER_INPUTS}, stop_time=3.0)
    with ssp.read(path) as system:
        run = master.run(system, step=STEP)
    constant = scenarios.Scenario("constant", "", 3.0, {"servo": True}, {},
                                  ((0.0, {k: v for k, v in LEADER_INPUTS.items() if k != "servo"}),))
    alone = fmu_engine.simulate_cs(fmus[2], constant, step=STEP)
    assert run.on_grid_of(alone, tolerance=0.0)
    for name in alone.signals:
        assert np.max(np.abs(run[f"robot.{name}"] - alone[name])) <= TOLERANCE, name



def test_ecos_runs_the_package_like_the_master(ecospy, follow_ssp):
    with ssp.read(follow_ssp) as system:
        ours = master.run(system, step=STEP, record=RECORD)
    theirs = ecos.simulate_ssp(follow_ssp, step=STEP, record=RECORD)
    assert ours.on_grid_of(theirs, tolerance=0.0) and len(ours.time) == 801
    assert list(ours.signals) == list(theirs.signals)
    # not void: the connections carry the leader's pendulum angle (read at each point,
    # held by the follower over the next step)
    assert np.array_equal(ours["follower.beta_ref"], ours["leader.beta"])
    assert ours["follower.beta"][-1] > math.radians(14) and ours["follower.phi"][-1] < -1.0
    worst = {n: float(np.max(np.abs(ours[n] - theirs[n]))) for n in ours.signals}
    print("master vs ecos, largest |difference|:", max(worst.values()), max(worst, key=worst.get))
    assert max(worst.values()) <= TOLERANCE, worst


# --- the heading-control package that `spherical-robot build` writes

@pytest.fixture(scope="module")
def heading_ssp(all_fmus, tmp_path_factory):
    return system.write_ssp(all_fmus, tmp_path_factory.mktemp("build"))


def test_the_heading_control_package_is_valid_and_wired_from_the_tables(heading_ssp):
    assert heading_ssp.relative_to(heading_ssp.parents[1]) == Path("ssp", "HeadingControl.ssp")
    assert_valid(ssd_of(heading_ssp))
    with zipfile.ZipFile(heading_ssp) as z:
        assert sorted(z.namelist()) == [ssp.SSD, "resources/SphericalRobot.fmu",
                                        "resources/SphericalRobotController.fmu"]
    robot, controller = system.ROBOT, system.CONTROLLER
    with ssp.read(heading_ssp) as package:
        assert set(package.connections) == (
            {ssp.Connection(robot, m, controller, m) for m in variables.MEASURED}
            | {ssp.Connection(controller, c, robot, c) for c in variables.COMMANDS})
        # every input of the controller but its reference is fed, every output is used
        fed = {c.end_connector for c in package.connections if c.end_element == controller}
        inputs = {v.name for v in variables.CONTROLLER.variables if v.causality == "input"}
        assert fed == inputs - {"phi_ref"}
        used = {c.start_connector for c in package.connections if c.start_element == controller}
        assert used == {v.name for v in variables.CONTROLLER.variables if v.causality == "output"}
        assert package.parameters[robot]["servo"] is True
        assert package.parameters[controller]["phi_ref"] == math.radians(system.PHI_REF_DEG)
        assert package.parameters[controller]["sample_step"] == system.SAMPLE_STEP
        assert (package.start_time, package.stop_time) == (0.0, variables.CONTROLLER.stop_time)


@pytest.mark.parametrize("version", [2, 3])
def test_the_heading_control_package_has_no_algebraic_loop(all_fmus, tmp_path, version):
    """The robot's measured outputs depend on no input (their declared dependencies): the loop
    robot -> controller -> robot has no direct feedthrough all round. Without the dependencies an
    importer must assume every output depends on every input, and the loop is algebraic."""
    package_path = system.write_ssp(all_fmus, tmp_path, version)
    with ssp.read(package_path) as package:
        assert loops.algebraic_loops(package) == []
        undeclared = loops.algebraic_loops(package, declared=False)
    robot, controller = system.ROBOT, system.CONTROLLER
    connected = {f"{c.start_element}.{c.start_connector}" for c in package.connections} | {
        f"{c.end_element}.{c.end_connector}" for c in package.connections}
    assert undeclared == [sorted(connected)]       # every connected signal, at both ends
    assert f"{robot}.phi" in connected and f"{controller}.beta_ref" in connected


@pytest.mark.parametrize("version", [2, 3])
def test_ecos_runs_the_heading_control_package_like_the_master(ecospy, all_fmus, heading_ssp, version,
                                                               tmp_path):
    """The issue's check: the same package, the same step (the controller's sample step),
    the whole DefaultExperiment; the master couples in ecos's (Jacobi) order, so that a
    master that let the robot see the controller's command of the same point (Gauss-Seidel)
    would fail here. FMI 3.0: the same package of the FMI 3.0 FMUs."""
    if version != system.FMI_VERSION:
        heading_ssp = system.write_ssp(all_fmus, tmp_path, version)
    ours = system.simulate(heading_ssp)
    with ssp.read(heading_ssp) as package:
        record = system.record(package)
    theirs = ecos.simulate_ssp(heading_ssp, step=system.SAMPLE_STEP, record=record)
    assert ours.on_grid_of(theirs, tolerance=0.0)
    assert ours.time[-1] == variables.CONTROLLER.stop_time and list(ours.signals) == list(theirs.signals)
    # not void: the controller commanded the pendulum and the robot turned
    assert np.ptp(ours["controller.beta_ref"]) > math.radians(5) and np.ptp(ours["robot.phi"]) > math.radians(10)
    worst = {n: float(np.max(np.abs(ours[n] - theirs[n]))) for n in ours.signals}
    print(f"HeadingControl FMI {version}, master vs ecos over {ours.time[-1]:g} s: largest |difference| "
          f"{max(worst.values()):.3g} ({max(worst, key=worst.get)})")
    assert max(worst.values()) <= TOLERANCE, {n: w for n, w in worst.items() if w > TOLERANCE}


def test_the_system_command_writes_its_files(heading_ssp, tmp_path):
    out = tmp_path / "run"
    assert cli.main(["system", "--ssp", str(heading_ssp), "--phi-ref", "45", "--stop", "2",
                     "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"report.md", "system.csv", "system.png", "system.rrd"}
    run = Trajectory.read_csv(out / "system.csv")
    assert run.time[-1] == pytest.approx(2.0) and len(run.time) == 201
    assert np.allclose(run["controller.phi_ref"], math.radians(45.0), rtol=1e-11, atol=0)     # %.12g
    report = (out / "report.md").read_text()
    assert "| heading reference phi_ref | 45.000 deg |" in report and "Jacobi" in report
    recording = Recording(out / "system.rrd")
    _, phi = recording.column("/signals/0/robot.phi", "Scalars:scalars")
    assert np.allclose(phi, np.degrees(run["robot.phi"]), rtol=1e-10, atol=1e-10)
    _, translation = recording.column("/world/robot/hull", "Transform3D:translation")
    R_s = system.parameters()[system.ROBOT]["R_s"]      # the centre is R_s over the ground
    assert np.allclose(translation[-1], [run["robot.X"][-1], R_s, run["robot.Z"][-1]])


def test_the_system_command_refuses_a_package_without_the_two_components(follow_ssp, tmp_path):
    with pytest.raises(SystemExit, match=r"has no component 'robot'"):
        cli.main(["system", "--ssp", str(follow_ssp), "--out", str(tmp_path)])
