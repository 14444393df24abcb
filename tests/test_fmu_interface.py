"""The FMU archives of every model: static validity, every FMI function
exported, the interface the issues ask for, and a source FMU that fmpy
compile builds."""
import ctypes
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import model_params
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from spherical_robot.fmu import build
from spherical_robot.model import scenarios
from spherical_robot.engines import fmu as fmu_engine


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validate_finds_no_problems(every_fmus, version):
    assert validate_fmu(str(every_fmus[version])) == []


def _declared_functions(version):
    header = (build.fmi_headers_dir() / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", header))


@pytest.mark.parametrize("version", [2, 3])
def test_every_function_of_the_version_is_exported(every_fmus, tmp_path, version):
    with zipfile.ZipFile(every_fmus[version]) as z:
        name = [n for n in z.namelist() if n.endswith(".so")][0]
        z.extract(name, tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / name)], capture_output=True,
                         text=True, check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if " T " in line}
    declared = _declared_functions(version)
    assert len(declared) > 40
    assert declared <= exported, declared - exported
    assert exported <= declared, f"exports beyond the standard: {exported - declared}"


# What the issues ask of each model's interface, written out here (not taken from the
# variable table, which the test checks): the paper's, and what the free-yoke model adds.
UNITS = {"m_H": "kg", "m_Y": "kg", "m_P": "kg", "R_s": "m", "R_p": "m", "g": "m/s2", "T_s": "N.m",
         "T_p": "N.m", "psi_dot_ref": "rad/s", "beta_ref": "rad", "energy": "J", "actuator_work": "J",
         "X_dot": "m/s", "Z_dot": "m/s", "normal_force": "N", "friction_ratio": None, "mu": None}
ANGLES = ["phi", "theta", "psi", "beta", "beta_ref"]
STATES = ["phi", "theta", "psi", "beta", "X", "Z", "phi_dot", "theta_dot", "psi_dot", "beta_dot",
          "actuator_work"]
TUNABLE = ["k_psi_dot", "k_beta", "d_beta", "rtol", "mu"]
STARTS = {"m_H": 0.6, "m_Y": 0.4, "m_P": 1.0, "R_s": 0.15, "R_p": 0.09, "g": 9.81, "mu": 0.0}
ADDED = {"paper": {},
         "free_yoke": dict(units={"alpha": "rad", "alpha_dot": "rad/s", "k_alpha": "N.m/rad",
                                  "d_alpha": "N.m.s/rad"},
                           angles=["alpha"], states=["alpha", "alpha_dot"], tunable=["k_alpha", "d_alpha"],
                           starts={"k_alpha": 0.0, "d_alpha": 0.0})}


@pytest.mark.parametrize("version", [2, 3])
def test_interface_names_units_and_kinds(model_fmus, model, version):
    added = ADDED[model.key]
    md = read_model_description(model_fmus[version])
    v = {x.name: x for x in md.modelVariables}
    for name, unit in {**UNITS, **added.get("units", {})}.items():
        assert v[name].unit == unit, name
    for name in ANGLES + added.get("angles", []):
        assert v[name].unit == "rad" and v[name].displayUnit == "deg", name
    for name in ("T_s", "T_p", "psi_dot_ref", "beta_ref"):
        assert v[name].causality == "input"
    states = STATES + added.get("states", [])
    for name in states + ["X_dot", "Z_dot", "energy", "T_s_applied", "T_p_applied", "normal_force",
                          "friction_ratio"]:
        assert v[name].causality == "output", name
    for name in states:     # settable start values
        assert v[name].initial == "exact" and float(v[name].start) == 0.0, name
    assert v["servo"].type == "Boolean" and v["servo"].causality == "parameter"
    for name in TUNABLE + added.get("tunable", []):
        assert v[name].causality == "parameter" and v[name].variability == "tunable", name
    assert md.numberOfContinuousStates == len(states)
    starts = {**STARTS, **added.get("starts", {})}
    assert {n: float(v[n].start) for n in starts} == starts


@pytest.mark.parametrize("version", [2, 3])
def test_the_free_yoke_fmu_has_the_paper_s_variables_as_they_are(all_fmus, version):
    """The same names, value references, units, kinds and start values as SphericalRobot
    wherever the variable exists."""
    def table(path):
        md = read_model_description(path)
        return {x.name: (x.valueReference, x.type, x.unit, x.displayUnit, x.causality, x.variability,
                         x.initial, x.start) for x in md.modelVariables}
    paper, free_yoke = table(all_fmus["paper"][version]), table(all_fmus["free_yoke"][version])
    assert set(paper) < set(free_yoke)
    for name, row in paper.items():
        assert free_yoke[name] == row, name


@pytest.mark.parametrize("version", [2, 3])
# about 4 s each (fmpy compile): the free-yoke model's run with the slow tests
@pytest.mark.parametrize("model", model_params(slow=("free_yoke",)))
def test_source_fmu_compiles_with_fmpy_and_matches_the_binary(model_fmus, model, tmp_path, version):
    src = tmp_path / "source.fmu"
    with zipfile.ZipFile(model_fmus[version]) as zin, zipfile.ZipFile(src, "w") as zout:
        for item in zin.namelist():
            if not item.startswith("binaries/"):
                zout.writestr(item, zin.read(item))
    fmpy_cli = Path(sys.executable).parent / "fmpy"   # the console script beside this interpreter
    subprocess.run([str(fmpy_cli), "compile", "--all-warnings", "--warning-as-error", str(src)],
                   check=True, capture_output=True)
    with zipfile.ZipFile(src) as z:
        assert any(n.startswith("binaries/") and n.endswith(".so") for n in z.namelist())
    sc = scenarios.TURNING
    short = scenarios.Scenario("short", "", 6.0, sc.parameters, {}, sc.schedule)
    a = fmu_engine.simulate_cs(src, short, step=0.05)
    b = fmu_engine.simulate_cs(model_fmus[version], short, step=0.05)
    for name in scenarios.state_names(model.key):
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-9, err_msg=name)


# ------------------------------------------------ what a tool expects inside the archive ---
import importlib.metadata
import io
from html.parser import HTMLParser

import matplotlib.image

import spherical_robot
from spherical_robot.fmu import icon
from spherical_robot.codegen import interface, variables

REPO = Path(__file__).resolve().parent.parent


class _Page(HTMLParser):
    """The tags, the attributes that point somewhere, the interface table's first cells."""

    def __init__(self):
        super().__init__()
        self.tags, self.pointers, self.interface_names, self.text = set(), [], [], []
        self._table, self._cell, self._first = None, None, False

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        a = dict(attrs)
        self.pointers += [(tag, k, v) for k, v in attrs if k in ("href", "src", "srcset", "action",
                                                                 "data", "poster", "background")]
        if tag == "table":
            self._table = a.get("id")
        elif tag == "tr":
            self._first = True
        elif tag in ("td", "th"):
            self._cell = [] if self._first and tag == "td" else None
            self._first = False

    def handle_endtag(self, tag):
        if tag in ("td",) and self._cell is not None and self._table == "interface-table":
            self.interface_names.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def _page(text):
    page = _Page()
    page.feed(text)
    page.close()
    return page


# what each role's page says besides the table (a robot's servo law, the controller's wiring)
ROLE_NEEDLES = {"robot": ("k_psi_dot (psi_dot_ref - psi_dot)", "simulate_fmu", "Sign conventions"),
                "controller": ("robot.phi -> SphericalRobotController.phi", "beta_ref -> robot.beta_ref",
                               "No Model Exchange")}


@pytest.mark.parametrize("version", [2, 3])
def test_archive_carries_documentation_from_the_table(every_fmus, fmu_model, version):
    model = fmu_model
    with zipfile.ZipFile(every_fmus[version]) as z:
        pages = {name: z.read(name).decode() for name in variables.DOCUMENTATION_IN_ARCHIVE[version]}
    assert "documentation/index.html" in pages
    for name, text in pages.items():
        page = _page(text)
        # one row per model variable, in the table's order
        assert page.interface_names == [v.name for v in model.variables], name
        # self-contained: nothing loaded or linked from elsewhere, only in-page anchors
        assert not page.tags & {"script", "link", "img", "iframe", "object", "embed", "base"}, page.tags
        assert all(k == "href" and v.startswith("#") for _, k, v in page.pointers), page.pointers
        assert "url(" not in text and "@import" not in text and "://" not in text
        body = " ".join(page.text)
        for needle in ("Pendulum Actuated Spherical Robot: Dynamic Modeling & Analysis for Wobble "
                       "& Precession", model.identifier, "Limitations",
                       variables.GENERATION_TOOL, variables.LICENSE_SPDX, *ROLE_NEEDLES[model.role]):
            assert needle in body, needle
        for v in model.slot_members("parameter"):   # each default, as the table has it
            assert interface._start_text(v) in body


@pytest.mark.parametrize("version", [2, 3])
def test_archive_carries_the_licence(every_fmus, version):
    with zipfile.ZipFile(every_fmus[version]) as z:
        text = z.read(variables.LICENSE_IN_ARCHIVE[version]).decode()
    assert text == (REPO / "LICENSE").read_text()
    assert text.startswith("BSD 2-Clause License")


def _icon(fmu, version):
    with zipfile.ZipFile(fmu) as z:
        data = z.read(variables.ICON_IN_ARCHIVE[version])
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return matplotlib.image.imread(io.BytesIO(data), format="png")   # rows x columns x RGBA


def _colour(hex_colour):
    return np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])


@pytest.mark.parametrize("version", [2, 3])
def test_archive_carries_an_icon_drawn_from_the_geometry(model_fmus, model, version):
    img = _icon(model_fmus[version], version)
    assert img.shape == (icon.SIZE_PX, icon.SIZE_PX, 4)

    def near(xy, colour, tol=0.08):
        px = img[icon.to_pixel(*xy)]
        return px[3] > 0.99 and np.abs(px[:3] - _colour(icon.COLOURS[colour])).max() < tol

    assert img[2, 2, 3] == 0 and img[2, -3, 3] == 0          # transparent outside the hull
    assert near((0, 0), "axle")                               # the drive axle at the centre
    # the hull (radius R_s) inside, clear of yoke and pendulum, and nothing beyond it sideways
    assert near((0, 0.6 * icon.HULL_FRACTION), "hull") and near((-0.45, -0.6), "hull")
    assert img[icon.to_pixel(0.97, 0.3)][3] == 0
    # the pendulum's bob where R_p / R_s and the yoke pitch put it
    bob = icon.bob_centre(model)
    assert near(bob, "pendulum")
    p = model.by_name
    level_bob = (0.0, -icon.HULL_FRACTION * p["R_p"].start / p["R_s"].start)
    if "alpha" in p:     # pitched: the bob swung sideways, where a level yoke's bob was is hull
        assert bob[0] > 0.1 and near(level_bob, "hull")
        assert near((-0.5 * icon.HULL_FRACTION * np.cos(icon.pitch(model)),
                     -0.5 * icon.HULL_FRACTION * np.sin(icon.pitch(model))), "yoke")
    else:                # level: the yoke bar lies along the horizontal
        assert bob == pytest.approx(level_bob)
        assert near((-0.5 * icon.HULL_FRACTION, 0.0), "yoke") and near((0.5 * icon.HULL_FRACTION, 0.0), "yoke")


def test_the_two_icons_differ():
    a, b = (icon.draw(m) for m in (variables.PAPER, variables.FREE_YOKE))
    assert a != b


@pytest.mark.parametrize("version", [2, 3])
def test_model_description_says_who_made_it_in_which_version(every_fmus, version):
    md = read_model_description(every_fmus[version])
    version_ = spherical_robot.__version__
    assert version_ == importlib.metadata.version("spherical-robot")   # pyproject reads it from there
    assert md.generationTool == f"spherical-robot {version_}"
    assert md.version == version_
    assert md.license == "BSD-2-Clause"
    licence = (REPO / "LICENSE").read_text()
    assert md.copyright.startswith("Copyright (c) ") and md.copyright in licence
    assert md.author and md.author in md.copyright


@pytest.mark.parametrize("version", [2, 3])
def test_the_controller_carries_its_icon_too(all_fmus, version):
    img = _icon(all_fmus[variables.CONTROLLER.key][version], version)
    assert img.shape == (icon.SIZE_PX, icon.SIZE_PX, 4)

    def colour_at(xy):
        px = img[icon.to_pixel(*xy)]
        assert px[3] > 0.99, xy
        return px[:3]

    R = icon.HULL_FRACTION
    heading = icon.CONTROLLER_REFERENCE_DEG + icon.CONTROLLER_ERROR_DEG
    assert img[2, 2, 3] == 0                                   # transparent outside the dial
    assert np.abs(colour_at(icon.needle(heading, 0.55 * R)) - _colour(icon.COLOURS["heading"])).max() < 0.08
    assert np.abs(colour_at(icon.needle(-135.0, 0.5 * R)) - _colour(icon.COLOURS["dial"])).max() < 0.08
    assert np.abs(colour_at((0.0, 0.0)) - _colour(icon.COLOURS["hull"])).max() < 0.08


def test_every_declared_unit_is_used(fmu_model):
    """UnitDefinitions name the units the model's variables use, no other (unit "1" is none)."""
    import xml.etree.ElementTree as ET
    from spherical_robot.codegen import variables
    for version in (2, 3):
        root = ET.parse(variables.SRC / fmu_model.generated_dir / f"fmi{version}" / "modelDescription.xml").getroot()
        declared = {u.get("name") for u in root.iter("Unit")}
        used = {e.get("unit") for e in root.iter() if e.get("unit")}
        assert declared == used, (fmu_model.identifier, version, declared ^ used)


@pytest.mark.parametrize("version", [2, 3])
def test_every_quantity_has_its_type_and_the_states_their_nominals(every_fmus, fmu_model, version):
    """Each Float64 variable with a unit declares the type of its quantity (TypeDefinitions: one per
    unit used, none unused), and the states' nominals (from the robot's scale: X and Z R_s, the
    works M g R_s) are what GetNominalsOfContinuousStates gives."""
    from spherical_robot.codegen import variables
    from spherical_robot.fmu import fmi
    md = read_model_description(str(every_fmus[version]))
    types = {t.name: t for t in md.typeDefinitions}
    for v in md.modelVariables:
        if v.type in ("Real", "Float64") and v.unit:
            t = types[v.declaredType.name if hasattr(v.declaredType, "name") else v.declaredType]
            assert (t.unit, t.quantity) == (v.unit, variables.UNIT_BY_NAME[v.unit].quantity), v.name
    used = {v.unit for v in md.modelVariables if v.unit}
    assert {t.unit for t in types.values()} == used
    states = fmu_model.slot_members("state")
    if not states:
        return
    by_name = {v.name: v for v in md.modelVariables}
    declared = [float(by_name[s.name].nominal or 1.0) for s in states]
    R_s = fmu_model.by_name["R_s"].start
    assert declared[[s.name for s in states].index("X")] == R_s
    for name in variables.SLIP_STATES:      # the Coulomb floor's: 1 % of a speed
        if name in fmu_model.by_name:
            assert declared[[s.name for s in states].index(name)] == pytest.approx(0.01 * R_s)
    inst = fmi.Instance(str(every_fmus[version]), "me", "nominals")
    try:
        inst.initialize()
        got = (ctypes.c_double * len(states))()
        assert inst.call("GetNominalsOfContinuousStates", got, len(states)) == fmi.OK
        assert list(got) == declared
    finally:
        inst.free()
