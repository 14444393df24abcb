"""Smoke run of the benchmark (`spherical-robot bench --quick`): every engine
runs and reports the figures the JSON promises. No timing assertions: the
machines are shared; the figures are printed, not judged."""
import json
import math

import pytest

from spherical_robot import bench, cli

ENGINES = ("fmu_native", "fmu_cs_fmpy", "fmu_me_fmpy", "mujoco", "scipy_radau")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    assert cli.main(["bench", "--quick", "--json", str(path)]) == 0
    return json.loads(path.read_text())


def test_every_engine_reports_speed_and_accuracy(quick):
    for name in ENGINES + ("fmu_native_1ms", "fmu_cs_fmpy_1ms"):
        e = quick["engines"][name]
        for key in ("wall_s", "realtime_factor", "max_error_phi_rad", "max_error_theta_rad"):
            assert math.isfinite(e[key]) and e[key] >= 0.0, (name, key, e[key])
        assert e["realtime_factor"] == pytest.approx(quick["t_end_s"] / e["wall_s"])


def test_solver_work_and_rhs_cost_are_reported(quick):
    solver = quick["engines"]["fmu_native"]["solver"]
    assert solver["reported"] and solver["rhs_evaluations"] > solver["steps"] > 0
    c = quick["rhs_cost"]
    assert c["ns_rhs"] > 0 and c["ns_generated_expressions"] > 0
    assert c["rhs_over_expressions"] == pytest.approx(c["ns_rhs"] / c["ns_generated_expressions"], rel=1e-3)


def test_growth_tables_and_targets(quick):
    assert [d["t_end_s"] for d in quick["duration_scaling"]] == list(bench.QUICK.durations)
    assert [d["instances"] for d in quick["instance_scaling"]] == list(bench.QUICK.instances)
    assert all(d["identical"] for d in quick["instance_scaling"])
    rtols = [w["rtol"] for w in quick["work_precision"] if w["engine"] == "fmu_native"]
    assert rtols == list(bench.QUICK.precision_rtols)
    assert len(quick["targets"]) == 7 and all(isinstance(t["met"], bool) for t in quick["targets"])
    text = bench.format_table(quick)
    for name in ENGINES:
        assert name in text
