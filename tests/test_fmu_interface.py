"""The FMU archives of every model: static validity, every FMI function
exported, the interface the issues ask for, and a source FMU that fmpy
compile builds."""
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

from spherical_robot import build, scenarios
from spherical_robot.engines import fmu as fmu_engine


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validate_finds_no_problems(model_fmus, version):
    assert validate_fmu(str(model_fmus[version])) == []


def _declared_functions(version):
    header = (build.fmi_headers_dir() / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", header))


@pytest.mark.parametrize("version", [2, 3])
def test_every_function_of_the_version_is_exported(model_fmus, tmp_path, version):
    with zipfile.ZipFile(model_fmus[version]) as z:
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
         "X_dot": "m/s", "Z_dot": "m/s"}
ANGLES = ["phi", "theta", "psi", "beta", "beta_ref"]
STATES = ["phi", "theta", "psi", "beta", "X", "Z", "phi_dot", "theta_dot", "psi_dot", "beta_dot",
          "actuator_work"]
TUNABLE = ["k_psi_dot", "k_beta", "d_beta", "rtol"]
STARTS = {"m_H": 0.6, "m_Y": 0.4, "m_P": 1.0, "R_s": 0.15, "R_p": 0.09, "g": 9.81}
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
    for name in states + ["X_dot", "Z_dot", "energy", "T_s_applied", "T_p_applied"]:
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
