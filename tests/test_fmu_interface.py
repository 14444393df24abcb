"""The FMU archives: static validity, every FMI function exported, the
interface the issue asks for, and a source FMU that fmpy compile builds."""
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from spherical_robot import build, scenarios
from spherical_robot.engines import fmu as fmu_engine


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validate_finds_no_problems(fmus, version):
    assert validate_fmu(str(fmus[version])) == []


def _declared_functions(version):
    header = (build.fmi_headers_dir() / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", header))


@pytest.mark.parametrize("version", [2, 3])
def test_every_function_of_the_version_is_exported(fmus, tmp_path, version):
    with zipfile.ZipFile(fmus[version]) as z:
        name = [n for n in z.namelist() if n.endswith(".so")][0]
        z.extract(name, tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / name)], capture_output=True,
                         text=True, check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if " T " in line}
    declared = _declared_functions(version)
    assert len(declared) > 40
    assert declared <= exported, declared - exported
    assert exported <= declared, f"exports beyond the standard: {exported - declared}"


@pytest.mark.parametrize("version", [2, 3])
def test_interface_names_units_and_kinds(fmus, version):
    md = read_model_description(fmus[version])
    v = {x.name: x for x in md.modelVariables}
    for name, unit in (("m_H", "kg"), ("m_Y", "kg"), ("m_P", "kg"), ("R_s", "m"), ("R_p", "m"),
                       ("g", "m/s2"), ("T_s", "N.m"), ("T_p", "N.m"), ("psi_dot_ref", "rad/s"),
                       ("beta_ref", "rad"), ("energy", "J"), ("actuator_work", "J"),
                       ("X_dot", "m/s"), ("Z_dot", "m/s")):
        assert v[name].unit == unit, name
    for name in ("phi", "theta", "psi", "beta", "beta_ref"):
        assert v[name].unit == "rad" and v[name].displayUnit == "deg", name
    for name in ("T_s", "T_p", "psi_dot_ref", "beta_ref"):
        assert v[name].causality == "input"
    for name in scenarios.STATE_NAMES + ["X_dot", "Z_dot", "energy", "T_s_applied", "T_p_applied"]:
        assert v[name].causality == "output", name
    assert v["servo"].type == "Boolean" and v["servo"].causality == "parameter"
    for name in ("k_psi_dot", "k_beta", "d_beta", "rtol"):
        assert v[name].variability == "tunable"
    assert md.numberOfContinuousStates == 11
    starts = {n: float(v[n].start) for n in ("m_H", "m_Y", "m_P", "R_s", "R_p", "g")}
    assert starts == {"m_H": 0.6, "m_Y": 0.4, "m_P": 1.0, "R_s": 0.15, "R_p": 0.09, "g": 9.81}


@pytest.mark.parametrize("version", [2, 3])
def test_source_fmu_compiles_with_fmpy_and_matches_the_binary(fmus, tmp_path, version):
    src = tmp_path / "source.fmu"
    with zipfile.ZipFile(fmus[version]) as zin, zipfile.ZipFile(src, "w") as zout:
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
    b = fmu_engine.simulate_cs(fmus[version], short, step=0.05)
    np.testing.assert_allclose(a["phi"], b["phi"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a["theta"], b["theta"], rtol=0, atol=1e-9)
