"""Smoke run of the benchmark (`spherical-robot bench --quick`): every engine
runs, for every model, and reports the figures the JSON promises. No timing
assertions: the machines are shared; the figures are printed, not judged."""
import json
import math

import pytest

from spherical_robot.bench import engines as bench
from spherical_robot import cli
from spherical_robot.codegen import variables

# the quick run of both models on the session's build: 25 s here
pytestmark = pytest.mark.slow
# the tests of the quick benchmark's JSON: one xdist worker runs them (the benchmark once)
BENCH_GROUP = pytest.mark.xdist_group("bench-quick")

# every model's engines, MuJoCo on each model's MJCF
ENGINES = {key: ("fmu_native", "fmu_native_1ms", "fmu_cs_fmpy", "fmu_cs_fmpy_1ms", "fmu_me_fmpy", "mujoco",
                 "scipy_radau") for key in ("paper", "free_yoke")}


@pytest.fixture(scope="module")
def quick(fmu_dir, tmp_path_factory):
    """The quick benchmark of the session's build (a Release build with the C drivers; that
    the benchmark builds its own without --fmu-dir is test_without_fmu_dir_it_builds_its_own)."""
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    assert cli.main(["bench", "--quick", "--fmu-dir", str(fmu_dir), "--json", str(path)]) == 0
    return json.loads(path.read_text())


def test_without_fmu_dir_it_builds_its_own(build_calls, tmp_path):
    """No --fmu-dir: one Release build (build.build, here a copy of the session's) into the
    benchmark's own folder, whose FMUs it runs."""
    import shutil
    path = tmp_path / "bench.json"
    try:
        assert cli.main(["bench", "--quick", "--campaign-only", "--campaign-robots", "1", "--json", str(path)]) == 0
    finally:
        for out, _ in build_calls:
            shutil.rmtree(out.parent, ignore_errors=True)
    ((out, options),) = build_calls
    assert out.name == "fmus" and out.parent.name.startswith("sr-bench-build-") and options == {}
    assert json.loads(path.read_text())["campaign"]["runs"] == len(variables.MODELS)


@BENCH_GROUP
def test_every_model_is_benchmarked(quick):
    assert list(quick["models"]) == list(variables.MODELS) == list(ENGINES)
    for key, m in quick["models"].items():
        assert m["identifier"] == variables.MODELS[key].identifier


@pytest.mark.parametrize("model", ENGINES)
@BENCH_GROUP
def test_every_engine_reports_speed_and_accuracy(quick, model):
    engines = quick["models"][model]["engines"]
    assert list(engines) == list(ENGINES[model])
    for name, e in engines.items():
        for key in ("wall_s", "realtime_factor", "max_error_phi_rad", "max_error_theta_rad"):
            assert math.isfinite(e[key]) and e[key] >= 0.0, (model, name, key, e[key])
        assert e["realtime_factor"] == pytest.approx(quick["t_end_s"] / e["wall_s"])
    # each model against its own converged run: the same FMU at rtol 1e-11
    ref = quick["models"][model]["reference"]
    assert ref["engine"] == "fmu_native" and ref["rtol"] == bench.REFERENCE_RTOL == 1e-11


@pytest.mark.parametrize("model", ENGINES)
@BENCH_GROUP
def test_solver_work_and_rhs_cost_are_reported(quick, model):
    m = quick["models"][model]
    solver = m["engines"]["fmu_native"]["solver"]
    assert solver["reported"] and solver["rhs_evaluations"] > solver["steps"] > 0
    c = m["rhs_cost"]
    assert c["ns_rhs"] > 0 and c["ns_generated_expressions"] > 0
    assert c["rhs_over_expressions"] == pytest.approx(c["ns_rhs"] / c["ns_generated_expressions"], rel=1e-3)


@pytest.mark.parametrize("model", ENGINES)
@BENCH_GROUP
def test_growth_and_work_precision_tables(quick, model):
    m = quick["models"][model]
    assert [d["t_end_s"] for d in m["duration_scaling"]] == list(bench.QUICK.durations)
    assert [d["instances"] for d in m["instance_scaling"]] == list(bench.QUICK.instances)
    assert all(d["identical"] for d in m["instance_scaling"])
    for engine in ("fmu_native", "scipy_radau"):
        rows = [w for w in m["work_precision"] if w["engine"] == engine]
        assert [w["rtol"] for w in rows] == list(bench.QUICK.precision_rtols)
        assert all(math.isfinite(w["max_error_phi_rad"]) and w["wall_s"] > 0 for w in rows)


@pytest.mark.parametrize("model", ENGINES)
@BENCH_GROUP
def test_the_mujoco_runner_against_mj_step_alone(quick, model):
    """The runner's time per step and mj_step's on the same model (each the best of the
    interleaved repeats), their ratio printed and a target."""
    m = quick["models"][model]
    r = m["mujoco_runner"]
    assert r["steps"] == round(quick["t_end_s"] / r["timestep_s"])
    assert len(r["repeats_us_per_step"]) == bench.QUICK.slow_repeats
    for i, key in enumerate(("runner_us_per_step", "mj_step_us_per_step", "mj_step_runner_model_us_per_step")):
        assert math.isfinite(r[key]) and r[key] == min(row[i] for row in r["repeats_us_per_step"]) > 0.0
    assert r["ratio"] == pytest.approx(r["runner_us_per_step"] / r["mj_step_us_per_step"])
    target = {t["target"]: t for t in quick["targets"]}[f"{model}: MuJoCo runner time per step / mj_step alone <= 1.5"]
    assert target["measured"] == r["ratio"]
    assert f"{model}: runner {r['runner_us_per_step']:.2f} us, mj_step {r['mj_step_us_per_step']:.2f} us " \
           f"(ratio {r['ratio']:.2f})" in bench.format_table(quick)


@BENCH_GROUP
def test_targets_and_table(quick):
    targets = {t["target"]: t for t in quick["targets"]}
    assert len(targets) == 14 and all(isinstance(t["met"], bool) for t in targets.values())
    # issue 29's: the Coulomb FMU at mu 0.8, 1000 times faster than real time, its error beside it
    floor = targets["free_yoke: fmu_native on the Coulomb floor (mu 0.8) realtime factor >= 1000"]
    row = quick["models"]["free_yoke"]["coulomb_floor"]
    assert floor["measured"] == row["realtime_factor"] and row["identifier"] == "SphericalRobotFreeYokeCoulomb"
    assert f"{row['max_error_phi_rad']:.2e} rad" in floor["note"]
    assert row["solver"]["steps"] > 0
    # the target for the free yoke, with its heading error printed beside it
    free = targets["free_yoke: fmu_native realtime factor >= 1000"]
    native = quick["models"]["free_yoke"]["engines"]["fmu_native"]
    assert free["measured"] == native["realtime_factor"]
    assert f"{native['max_error_phi_rad']:.2e} rad" in free["note"]
    text = bench.format_table(quick)
    for model, engines in ENGINES.items():
        for name in engines:
            assert any(line.split()[:2] == [model, name] for line in text.splitlines()), (model, name)
        for engine in ("fmu_native", "scipy_radau"):      # work-precision rows
            assert any(line.split()[:3] == [model, engine, "1e-04"] for line in text.splitlines())
    assert f"free_yoke: fmu_native realtime factor >= 1000: measured {free['measured']:.3g} ({free['note']})" in text


def test_one_model_only(fmu_dir, tmp_path):
    path = tmp_path / "bench.json"
    assert cli.main(["bench", "--quick", "--model", "free-yoke", "--repeats", "1", "--campaign-robots", "1",
                     "--fmu-dir", str(fmu_dir), "--json", str(path)]) == 0
    r = json.loads(path.read_text())
    assert list(r["models"]) == ["free_yoke"]
    assert [t["target"] for t in r["targets"]] == [
        "free_yoke: fmu_native realtime factor >= 1000",
        "free_yoke: fmu_native on the Coulomb floor (mu 0.8) realtime factor >= 1000",
        "free_yoke: MuJoCo runner time per step / mj_step alone <= 1.5",
        f"campaign parallel efficiency on {r['campaign']['workers']} workers >= 0.8",
        "campaign overhead / runs' time < 0.05"]
    assert r["campaign"]["models"] == ["free_yoke"]


@BENCH_GROUP
def test_the_campaign_is_benchmarked(quick):
    c = quick["campaign"]
    assert c["runs"] == bench.QUICK.campaign_robots * len(variables.MODELS) and c["failed"] == 0
    assert c["identical_rows"] is True
    assert c["efficiency"] == pytest.approx(c["serial_wall_s"] / (c["workers"] * c["cluster_wall_s"]))
    assert c["overhead"] == pytest.approx((c["workers"] * c["cluster_wall_s"] - c["cluster_simulating_s"])
                                          / c["cluster_simulating_s"])
    assert 1 <= c["fmu_loads"] <= c["workers"] * len(variables.MODELS)
    text = bench.format_table(quick)
    assert "parallel efficiency = " in text and "runs/s" in text


def test_campaign_only(fmu_dir, tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert cli.main(["bench", "--quick", "--campaign-only", "--campaign-robots", "1", "--fmu-dir", str(fmu_dir),
                     "--json", str(path)]) == 0
    r = json.loads(path.read_text())
    assert r["models"] == {} and r["campaign"]["runs"] == len(variables.MODELS)
    assert [t["target"].split(" ")[1] for t in r["targets"]] == ["parallel", "overhead"]
    assert "parallel efficiency = " in capsys.readouterr().out


def test_a_folder_that_is_not_a_release_build_is_refused(fmu_dir, tmp_path, capsys, monkeypatch):
    """--fmu-dir: a folder without the drivers, or a build with the sanitizers (its CMake
    cache says so), exits 2 naming the folder; nothing is built or run."""
    from spherical_robot.fmu import build
    monkeypatch.setattr(build, "build", lambda *a, **k: pytest.fail("built FMUs for a bad --fmu-dir"))
    empty = tmp_path / "empty"
    empty.mkdir()
    # every file a build writes, its CMake cache saying what the sanitizer build's says
    sanitized = tmp_path / "sanitized"
    for path in fmu_dir.rglob("*"):
        if path.is_file() and (path.suffix == ".fmu" or path.parent == fmu_dir / "cmake-build"):
            (sanitized / path.relative_to(fmu_dir)).parent.mkdir(parents=True, exist_ok=True)
            (sanitized / path.relative_to(fmu_dir)).write_bytes(b"")
    cache = (fmu_dir / "cmake-build" / "CMakeCache.txt").read_text()
    assert "SR_SANITIZE:BOOL=OFF" in cache
    (sanitized / "cmake-build" / "CMakeCache.txt").write_text(cache.replace("SR_SANITIZE:BOOL=OFF",
                                                                            "SR_SANITIZE:BOOL=ON"))
    no_drivers = tmp_path / "no-drivers"          # the FMUs alone
    for fmu in fmu_dir.glob("fmi*/*.fmu"):
        (no_drivers / fmu.relative_to(fmu_dir)).parent.mkdir(parents=True, exist_ok=True)
        (no_drivers / fmu.relative_to(fmu_dir)).write_bytes(b"")
    for folder, why in ((empty, f": no {empty / 'fmi3' / 'SphericalRobot.fmu'}"),
                        (no_drivers, f"sr_drive_SphericalRobot, {no_drivers / 'cmake-build'}"),
                        (sanitized, "SR_SANITIZE=ON; the benchmark needs a Release build")):
        assert cli.main(["bench", "--quick", "--fmu-dir", str(folder)]) == 2
        err = capsys.readouterr().err
        assert f"--fmu-dir {folder}" in err and why in err, err
    assert bench.built(fmu_dir)[0] == fmu_dir / "cmake-build"
