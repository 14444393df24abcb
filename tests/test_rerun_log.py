"""The Rerun recording of the cross-check, read back with rerun's own reader
(rerun.chunk.RrdReader, rerun-sdk 0.41)."""

import math
import os
import stat
import sys
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402

from spherical_robot.model import rotations  # noqa: E402
from spherical_robot.crosscheck import rerun_log  # noqa: E402
from rrd_reading import Recording, matrix_from_quaternion, ns, rx, ry, rz  # noqa: E402

DT = 0.01
R_S, R_P = 0.3, 0.18
PARAMS = {"R_s": R_S, "R_p": R_P, "m_s": 3.0}
ENGINES = ("fmu", "mujoco")
# display factors, stated here rather than taken from the module
DEGREES = 180.0 / math.pi
SCALE = {"phi": DEGREES, "theta": DEGREES, "beta": DEGREES, "psi_dot": 1.0, "X": 1.0, "Z": 1.0}
UNIT = {"phi": "deg", "theta": "deg", "beta": "deg", "psi_dot": "rad/s", "X": "m", "Z": "m"}
SUMMARY = "# Cross-check: synthetic\n\n| signal | max error |\n|---|---|\n| phi | 0.5 deg |\n"


def synthetic_run(t, eps):
    """A rolling, turning, leaning robot; eps makes the second engine differ."""
    return {
        "time": t,
        "phi": 0.4 * np.sin(0.7 * t) + eps,
        "theta": 0.08 * np.sin(1.3 * t) - 0.5 * eps,
        "psi": 2.0 * t + 0.3 * np.sin(t) + 3 * eps,
        "beta": 0.25 * np.sin(0.9 * t + eps),
        "X": 0.6 * t + eps,
        "Z": 0.2 * np.sin(0.5 * t) - eps,
        "psi_dot": 2.0 + 0.3 * np.cos(t),
        "phi_dot": 0.28 * np.cos(0.7 * t),
        "theta_dot": 0.104 * np.cos(1.3 * t),
    }


def synthetic(t_end=3.0, dt=DT):
    t = np.round(np.arange(0.0, t_end + dt / 2, dt), 12)
    runs = {"fmu": synthetic_run(t, 0.0), "mujoco": synthetic_run(t, 0.01)}
    errors = {s: runs["mujoco"][s] - runs["fmu"][s] for s in rerun_log.SIGNALS}
    slip = 1e-4 * (1.0 + np.sin(3 * t) ** 2)
    return runs, errors, slip


@pytest.fixture(scope="module")
def data():
    return synthetic()


TOLERANCES = {"phi": math.radians(1.0), "X": 0.02}


def slip_max_of(slip):
    return 3.0 * slip          # the maximum over the steps of each interval, above the sample


def _png(path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(1, 1))
    fig.savefig(path, dpi=20)
    plt.close(fig)
    return path


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    folder = tmp_path_factory.mktemp("png")
    return {"eight_panels": _png(folder / "eight_panels.png"), "discrepancy": _png(folder / "discrepancy.png")}


@pytest.fixture(scope="module")
def recording(data, tmp_path_factory, figures):
    runs, errors, slip = data
    path = tmp_path_factory.mktemp("rrd") / "sub" / "crosscheck.rrd"
    returned = rerun_log.log_crosscheck(path, runs, errors, slip, SUMMARY, PARAMS, title="crosscheck synthetic",
                                        slip_speed_max=slip_max_of(slip), tolerances=TOLERANCES,
                                        figures=figures)
    assert Path(returned) == path and path.is_file() and path.stat().st_size > 0
    return Recording(path)


# ------------------------------------------------------------------ the file

def test_one_recording_and_one_blueprint_store(recording):
    assert len(recording.recordings) == 1
    assert len(recording.blueprints) == 1
    rec, bp = recording.recordings[0], recording.blueprints[0]
    assert rec.kind == "recording" and bp.kind == "blueprint"
    # the viewer applies a blueprint to the recordings of the same application
    assert bp.application_id == rec.application_id
    # the footer (chunk manifest) was written: the lazy, manifest-based store opens
    assert len(recording.reader.store()) > 0
    assert recording.static["/__properties"].get("RecordingInfo:name") == ["crosscheck synthetic"]


def test_time_series_of_both_engines(recording, data):
    runs, _, _ = data
    t = runs["fmu"]["time"]
    for s in rerun_log.SIGNALS:
        unit, scale = UNIT[s], SCALE[s]
        for e in ENGINES:
            entity = f"/signals/{s}/{e}"
            times, values = recording.column(entity, "Scalars:scalars")
            assert len(values) == len(t), entity
            np.testing.assert_array_equal(times, ns(t))
            np.testing.assert_allclose(values, runs[e][s] * scale, rtol=0, atol=1e-12)
            name = recording.static[entity]["SeriesLines:names"][0]
            assert s in name and f"[{unit}]" in name and rerun_log.ENGINE_LABELS[e] in name
            assert recording.static[entity]["SeriesLines:colors"]
        # both engines in distinct colours
        c = [recording.static[f"/signals/{s}/{e}"]["SeriesLines:colors"] for e in ENGINES]
        assert c[0] != c[1]
    assert "deg" in recording.static["/signals/phi/fmu"]["SeriesLines:names"][0]


def test_angles_are_plotted_in_degrees(recording, data):
    runs, _, _ = data
    _, values = recording.column("/signals/theta/mujoco", "Scalars:scalars")
    np.testing.assert_allclose(values, np.degrees(runs["mujoco"]["theta"]), atol=1e-12)
    _, values = recording.column("/signals/X/fmu", "Scalars:scalars")
    np.testing.assert_allclose(values, runs["fmu"]["X"], atol=1e-12)


def test_discrepancy_and_slip_series(recording, data):
    runs, errors, slip = data
    t = runs["fmu"]["time"]
    for s in rerun_log.SIGNALS:
        times, values = recording.column(f"/discrepancy/{s}", "Scalars:scalars")
        np.testing.assert_array_equal(times, ns(t))
        np.testing.assert_allclose(values, errors[s] * SCALE[s], atol=1e-12)
        assert f"[{UNIT[s]}]" in recording.static[f"/discrepancy/{s}"]["SeriesLines:names"][0]
        assert s in recording.static[f"/discrepancy/{s}"]["SeriesLines:names"][0]
    times, values = recording.column("/mujoco/slip_speed/sample", "Scalars:scalars")
    np.testing.assert_array_equal(times, ns(t))
    np.testing.assert_allclose(values, slip, rtol=1e-15)
    assert "m/s" in recording.static["/mujoco/slip_speed/sample"]["SeriesLines:names"][0]
    assert "10 ms samples" in recording.static["/mujoco/slip_speed/sample"]["SeriesLines:names"][0]


def test_slip_per_interval_maximum(recording, data):
    """The maximum over every MuJoCo step of each interval is what the summary's
    maximum is: logged beside the samples, named so, and kept at its peaks
    when the viewer aggregates a zoomed-out plot."""
    runs, _, slip = data
    times, values = recording.column("/mujoco/slip_speed/interval_max", "Scalars:scalars")
    np.testing.assert_array_equal(times, ns(runs["fmu"]["time"]))
    np.testing.assert_allclose(values, slip_max_of(slip), rtol=1e-15)
    static = recording.static["/mujoco/slip_speed/interval_max"]
    assert "max over every MuJoCo step of each 10 ms interval" in static["SeriesLines:names"][0]
    assert static["SeriesLines:aggregation_policy"] == [rr.components.AggregationPolicy.Max.value]
    views, _, _ = _blueprint(recording)
    (name,) = [v["ViewBlueprint:display_name"][0] for v in views.values()
               if v["ViewBlueprint:space_origin"] == ["mujoco/slip_speed"]]
    assert "max over every MuJoCo step of each 10 ms interval" in name


def test_series_are_sent_as_columns(recording):
    # one temporal chunk per series, not one row per log call
    for s in rerun_log.SIGNALS:
        assert len(recording.temporal[f"/signals/{s}/fmu"]) == 1
        assert recording.temporal[f"/signals/{s}/fmu"][0].num_rows == 301


# ------------------------------------------------------------------ 3D

def test_world_is_y_up(recording):
    expected = rr.ViewCoordinates.RIGHT_HAND_Y_UP.as_component_batches()[0].as_arrow_array().to_pylist()
    assert recording.static["/world"]["ViewCoordinates:xyz"] == expected
    assert "LineStrips3D:strips" in recording.static["/world/ground"]


def test_3d_entities_of_both_engines(recording):
    entities = recording.entities()
    for e in ENGINES:
        for part in ("hull", "yoke", "pendulum", "trajectory"):
            assert f"/world/{e}/{part}" in entities, (e, part)
        hull = recording.static[f"/world/{e}/hull"]
        np.testing.assert_allclose(hull["Ellipsoids3D:half_sizes"], [[R_S] * 3], rtol=1e-6)
        assert "LineStrips3D:strips" in recording.static[f"/world/{e}/hull/spin_marker"]
        assert "Boxes3D:half_sizes" in recording.static[f"/world/{e}/yoke"]
        rod = recording.static[f"/world/{e}/pendulum"]["LineStrips3D:strips"]
        np.testing.assert_allclose(rod, [[[0, 0, 0], [0, -R_P, 0]]], rtol=1e-6)
        np.testing.assert_allclose(recording.static[f"/world/{e}/pendulum/mass"]["Points3D:positions"],
                                   [[0, -R_P, 0]], rtol=1e-6)
    colors = [recording.static[f"/world/{e}/hull"]["Ellipsoids3D:colors"] for e in ENGINES]
    assert colors[0] != colors[1]


def test_each_robot_carries_its_name(recording, data):
    """A label over each robot, shown, in its colour, following the hull centre."""
    runs, _, _ = data
    for e in ENGINES:
        static = recording.static[f"/world/{e}/name"]
        assert static["Points3D:labels"] == [rerun_log.ENGINE_LABELS[e]]
        assert static["Points3D:show_labels"] == [True]
        assert static["Points3D:colors"] == recording.static[f"/world/{e}/hull"]["Ellipsoids3D:colors"]
        _, translation = recording.column(f"/world/{e}/name", "Transform3D:translation")
        np.testing.assert_allclose(translation[:, 0], runs[e]["X"], atol=1e-6)


def test_signal_lines_of_the_engines_differ_in_width(recording):
    """The FMU's line is wide and under MuJoCo's narrow one: where they agree both show."""
    for s in rerun_log.SIGNALS:
        fmu, mj = (recording.static[f"/signals/{s}/{e}"] for e in ENGINES)
        assert fmu["SeriesLines:widths"][0] > 2 * mj["SeriesLines:widths"][0]
        assert fmu["SeriesLines:colors"] != mj["SeriesLines:colors"]

def test_trajectory_is_the_contact_path(recording, data):
    runs, _, _ = data
    for e in ENGINES:
        (strip,) = recording.static[f"/world/{e}/trajectory"]["LineStrips3D:strips"]
        strip = np.asarray(strip)
        assert strip.shape == (len(runs[e]["time"]), 3)
        np.testing.assert_allclose(strip[:, 0], runs[e]["X"], atol=1e-6)
        np.testing.assert_allclose(strip[:, 1], 0.0, atol=0)
        np.testing.assert_allclose(strip[:, 2], runs[e]["Z"], atol=1e-6)


def test_poses(recording, data):
    """Hull centre at (X, R_s, Z); yoke R_Y(phi) R_X(theta); hull yoke R_Z(psi);
    pendulum R_Y(phi) R_X(theta + beta) with the mass at centre + R (0, -R_p, 0)."""
    runs, _, _ = data
    for e in ENGINES:
        run = runs[e]
        t = run["time"]
        poses = {}
        for part in ("hull", "yoke", "pendulum"):
            entity = f"/world/{e}/{part}"
            times, translation = recording.column(entity, "Transform3D:translation")
            times_q, quaternion = recording.column(entity, "Transform3D:quaternion")
            np.testing.assert_array_equal(times, times_q)
            np.testing.assert_array_equal(times, ns(t))       # 301 frames: not subsampled
            poses[part] = (translation, matrix_from_quaternion(quaternion))
        for i in (0, 57, 150, len(t) - 1):
            centre = np.array([run["X"][i], R_S, run["Z"][i]])
            yoke = ry(run["phi"][i]) @ rx(run["theta"][i])
            hull = yoke @ rz(run["psi"][i])
            pend = ry(run["phi"][i]) @ rx(run["theta"][i] + run["beta"][i])
            for part, r in (("hull", hull), ("yoke", yoke), ("pendulum", pend)):
                translation, rotation = poses[part]
                np.testing.assert_allclose(translation[i], centre, atol=1e-6, err_msg=part)
                np.testing.assert_allclose(rotation[i], r, atol=2e-6, err_msg=part)
            mass = poses["pendulum"][0][i] + poses["pendulum"][1][i] @ np.array([0.0, -R_P, 0.0])
            np.testing.assert_allclose(mass, centre + pend @ np.array([0.0, -R_P, 0.0]), atol=2e-6)
            np.testing.assert_allclose(rerun_log.pendulum_mass_position(
                {k: run[k][i] for k in ("X", "Z", "phi", "theta", "beta")}, R_S, R_P), mass, atol=2e-6)
        # the engines sit overlaid in the same world frame (no separation asked for)
        np.testing.assert_allclose(recording.static[f"/world/{e}"]["Transform3D:translation"], [[0, 0, 0]])


def test_rotation_helpers_are_right_handed():
    a = 0.3
    # R_X turns y towards z, R_Y turns z towards x, R_Z turns x towards y
    np.testing.assert_allclose(rotations.rot_x(a) @ [0, 1, 0], [0, math.cos(a), math.sin(a)], atol=1e-15)
    np.testing.assert_allclose(rotations.rot_y(a) @ [0, 0, 1], [math.sin(a), 0, math.cos(a)], atol=1e-15)
    np.testing.assert_allclose(rotations.rot_z(a) @ [1, 0, 0], [math.cos(a), math.sin(a), 0], atol=1e-15)
    q = rerun_log.body_quaternions(0.2, -0.1, 1.7, 0.4)
    np.testing.assert_allclose(matrix_from_quaternion(q["hull"]), ry(0.2) @ rx(-0.1) @ rz(1.7), atol=1e-12)
    np.testing.assert_allclose(rerun_log.quat_from_matrix(ry(0.2) @ rx(0.3)), q["pendulum"], atol=1e-12)


def test_long_runs_subsample_the_3d_scene_only(tmp_path):
    runs, errors, slip = synthetic(t_end=25.0, dt=0.005)       # 5001 samples
    n = len(runs["fmu"]["time"])
    path = rerun_log.log_crosscheck(tmp_path / "long.rrd", runs, errors, slip, SUMMARY, PARAMS,
                                    separation=1.0)
    rec = Recording(path)
    times, values = rec.column("/signals/psi_dot/mujoco", "Scalars:scalars")
    assert len(values) == n
    times, translation = rec.column("/world/mujoco/hull", "Transform3D:translation")
    assert 500 <= len(times) <= rerun_log.MAX_3D_FRAMES
    assert times[0] == 0 and times[-1] == ns(runs["fmu"]["time"][-1])
    assert np.all(np.diff(times) > 0)
    # side by side: the second engine is shifted along world z, and its name and the 3D view say so
    np.testing.assert_allclose(rec.static["/world/mujoco"]["Transform3D:translation"], [[0, 0, 1.0]])
    assert rec.static["/world/mujoco/name"]["Points3D:labels"] == ["MuJoCo (+1 m in Z)"]
    views, _, _ = _blueprint(rec)
    (title,) = [v["ViewBlueprint:display_name"][0] for v in views.values()
                if v["ViewBlueprint:space_origin"] == ["world"]]
    assert title == "3D: FMU (blue) vs MuJoCo (orange, drawn +1 m along Z)"


def test_frame_indices():
    assert list(rerun_log.frame_indices(5, 10)) == [0, 1, 2, 3, 4]
    idx = rerun_log.frame_indices(30001, 1000)
    assert len(idx) <= 1000 and idx[0] == 0 and idx[-1] == 30000
    assert len(set(np.diff(idx)[:-1])) == 1


# ------------------------------------------------------------------ report and layout

def test_summary_is_markdown(recording):
    doc = recording.static["/summary"]
    assert doc["TextDocument:text"] == [SUMMARY]
    assert doc["TextDocument:media_type"] == ["text/markdown"]


def test_figures_are_images_and_the_summary_links_none(tmp_path, data, figures, recording):
    """The figures are PNG images in the recording, each in a tab beside the summary;
    a relative image link (a file beside the report) is left out of the logged summary."""
    for name, png in figures.items():
        static = recording.static[f"/figures/{name}"]
        blob = static["EncodedImage:blob"]
        assert bytes(blob[0] if isinstance(blob[0], list) else blob) == png.read_bytes()
        assert static["EncodedImage:media_type"] == ["image/png"]
    views, containers, _ = _blueprint(recording)
    tabs = [c for c in containers.values()
            if c["ContainerBlueprint:container_kind"] == [rrb.components.ContainerKind.Tabs.value]]
    (tab,) = tabs
    assert [views[v]["ViewBlueprint:space_origin"][0] for v in tab["ContainerBlueprint:contents"]] == [
        "summary", "figures/eight_panels", "figures/discrepancy"]
    runs, errors, slip = data
    linked = SUMMARY + "\n## Figures\n\n![eight_panels](eight_panels.png)\n![x](sub/x.png)\n" \
                       "![web](https://example.org/a.png)\n"
    text = Recording(rerun_log.log_crosscheck(tmp_path / "l.rrd", runs, errors, slip, linked, PARAMS)
                     ).static["/summary"]["TextDocument:text"][0]
    assert "](eight_panels.png)" not in text and "](sub/x.png)" not in text
    assert "![web](https://example.org/a.png)" in text and "eight_panels" in text


def test_discrepancy_views_one_per_unit_with_the_tolerances(recording, data):
    """One discrepancy view per unit (deg, rad/s, m), each with room above the data
    for its legend; the tolerances drawn as +- lines in the signal's view."""
    runs, errors, _ = data
    views, _, other = _blueprint(recording)
    by_name = {v["ViewBlueprint:display_name"][0]: k for k, v in views.items()}
    expected = {"deg": ["phi", "theta", "beta"], "rad/s": ["psi_dot"], "m": ["X", "Z"]}
    for unit, group in expected.items():
        view = by_name[f"discrepancy MuJoCo - FMU [{unit}]"]
        assert other[f"{view}/ViewContents"]["ViewContents:query"] == [f"+ /discrepancy/{s}/**" for s in group]
        lo, hi = other[f"{view}/ScalarAxis"]["ScalarAxis:range"][0]
        top = max([np.max(np.abs(errors[s])) * SCALE[s] for s in group]
                  + [TOLERANCES[s] * SCALE[s] for s in group if s in TOLERANCES])
        assert lo <= -top and hi >= 2 * top          # the top of the view is left to the legend
        assert other[f"{view}/PlotLegend"]["PlotLegend:corner"] == [rrb.components.Corner2D.LeftTop.value]
    t = runs["fmu"]["time"]
    for s, tol in TOLERANCES.items():
        for side, sign in (("upper", 1), ("lower", -1)):
            times, values = recording.column(f"/discrepancy/{s}/tolerance_{side}", "Scalars:scalars")
            np.testing.assert_array_equal(times, ns([t[0], t[-1]]))
            np.testing.assert_allclose(values, sign * tol * SCALE[s])
            assert recording.static[f"/discrepancy/{s}/tolerance_{side}"]["SeriesLines:colors"] == \
                recording.static[f"/discrepancy/{s}"]["SeriesLines:colors"]
    assert "/discrepancy/theta/tolerance_upper" not in recording.entities()


def _blueprint(recording):
    return recording.blueprint()


def test_blueprint_layout(recording):
    views, containers, other = _blueprint(recording)
    by_origin = sorted((v["ViewBlueprint:space_origin"][0], v["ViewBlueprint:class_identifier"][0])
                       for v in views.values())
    expected = [("world", "3D"), ("summary", "TextDocument"), ("mujoco/slip_speed", "TimeSeries"),
                ("figures/eight_panels", "2D"), ("figures/discrepancy", "2D")]
    expected += [("discrepancy", "TimeSeries")] * 3           # deg, rad/s, m
    expected += [(f"signals/{s}", "TimeSeries") for s in rerun_log.SIGNALS]
    assert by_origin == sorted(expected)
    kind = rrb.components.ContainerKind
    origin_of = {k: v["ViewBlueprint:space_origin"][0] for k, v in views.items()}
    layout = {c["ContainerBlueprint:container_kind"][0]: c["ContainerBlueprint:contents"]
              for c in containers.values()}
    # 3D view (over the summary and the figures, in tabs) beside a grid of all the plots
    (world, tabs) = layout[kind.Vertical.value]
    assert origin_of[world] == "world" and tabs.startswith("container/")
    assert [origin_of[v] for v in layout[kind.Tabs.value]][0] == "summary"
    assert sorted(origin_of[v] for v in layout[kind.Grid.value]) == sorted(
        o for o, c in expected if c == "TimeSeries")
    assert len(layout[kind.Horizontal.value]) == 2
    assert other["time_panel"]["TimePanelBlueprint:timeline"] == [rerun_log.TIMELINE]
    assert "viewport" in other


# ------------------------------------------------------------------ isolation and checks

def test_file_is_complete_while_the_stream_object_lives_on(tmp_path, data, monkeypatch):
    """The footer is written when log_crosscheck returns, not only when the
    RecordingStream happens to be garbage-collected."""
    kept = []

    class KeptStream(rr.RecordingStream):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            kept.append(self)

    monkeypatch.setattr(rr, "RecordingStream", KeptStream)
    runs, errors, slip = data
    path = rerun_log.log_crosscheck(tmp_path / "kept.rrd", runs, errors, slip, SUMMARY, PARAMS)
    assert len(kept) == 1
    store = RrdReader(path).store()             # needs the footer's chunk manifest
    assert "/signals/phi/fmu" in store.summary() and "/summary" in store.summary()
    assert Recording(path).static["/summary"]["TextDocument:text"] == [SUMMARY]


def test_calls_are_independent_and_leave_no_global_recording(tmp_path, data):
    runs, errors, slip = data
    a = rerun_log.log_crosscheck(tmp_path / "a.rrd", runs, errors, slip, "# A", PARAMS)
    b = rerun_log.log_crosscheck(tmp_path / "b.rrd", runs, errors, slip, "# B", PARAMS)
    ra, rb = Recording(a), Recording(b)
    assert ra.static["/summary"]["TextDocument:text"] == ["# A"]
    assert rb.static["/summary"]["TextDocument:text"] == ["# B"]
    assert ra.recordings[0].recording_id != rb.recordings[0].recording_id
    assert len(ra.temporal["/signals/phi/fmu"]) == 1          # nothing of b leaked into a
    assert rr.get_global_data_recording() is None
    assert rr.get_thread_local_data_recording() is None


@pytest.mark.parametrize("breakage", ["short_run", "short_error", "short_slip", "no_R_p", "no_psi",
                                      "no_psi_dot"])
def test_bad_inputs_are_refused(tmp_path, breakage):
    runs, errors, slip = synthetic(t_end=0.5)
    runs = {e: dict(r) for e, r in runs.items()}
    params = dict(PARAMS)
    if breakage == "short_run":
        runs["mujoco"]["beta"] = runs["mujoco"]["beta"][:-1]
    elif breakage == "short_error":
        errors = dict(errors, X=errors["X"][:-2])
    elif breakage == "short_slip":
        slip = slip[:-1]
    elif breakage == "no_R_p":
        del params["R_p"]
    elif breakage == "no_psi_dot":          # a plotted signal; only the yoke pitch may be absent
        del runs["mujoco"]["psi_dot"]
    else:
        del runs["fmu"]["psi"]
    with pytest.raises(ValueError):
        rerun_log.log_crosscheck(tmp_path / "bad.rrd", runs, errors, slip, SUMMARY, params)


# ------------------------------------------------------------------ a model with the yoke pitch

def test_yoke_pitch_poses_and_series(tmp_path):
    """Two models, one with the yoke pitch alpha: its series is drawn for that
    model only, its yoke pitched by alpha (yoke R_Y(phi) R_X(theta) R_Z(alpha),
    hull yoke R_Z(psi), pendulum yoke R_X(beta)); the other's yoke stays level.
    Without MuJoCo there is no slip series and no slip view; the differences
    are named as asked."""
    t = np.round(np.arange(0.0, 2.0 + DT / 2, DT), 12)
    level = synthetic_run(t, 0.0)
    pitched = {**synthetic_run(t, 0.02), "alpha": 0.3 * np.sin(2.1 * t)}
    runs = {"paper": level, "free_yoke": pitched}
    signals = ("phi", "theta", "alpha", "psi_dot", "beta", "X", "Z")
    errors = {s: pitched[s] - level[s] for s in rerun_log.SIGNALS}
    path = rerun_log.log_crosscheck(tmp_path / "models.rrd", runs, errors, None, SUMMARY, PARAMS,
                                    signals=signals, difference="free_yoke - paper")
    rec = Recording(path)
    entities = rec.entities()
    assert "/signals/alpha/free_yoke" in entities and "/signals/alpha/paper" not in entities
    _, values = rec.column("/signals/alpha/free_yoke", "Scalars:scalars")
    np.testing.assert_allclose(values, np.degrees(pitched["alpha"]), atol=1e-12)
    assert "[deg]" in rec.static["/signals/alpha/free_yoke"]["SeriesLines:names"][0]
    assert not any(e.startswith("/mujoco") for e in entities)
    assert "free_yoke - paper" in rec.static["/discrepancy/phi"]["SeriesLines:names"][0]
    for e, run in runs.items():
        alpha = run.get("alpha", np.zeros_like(t))
        poses = {part: matrix_from_quaternion(rec.column(f"/world/{e}/{part}", "Transform3D:quaternion")[1])
                 for part in ("hull", "yoke", "pendulum")}
        translation = rec.column(f"/world/{e}/pendulum", "Transform3D:translation")[1]
        for i in (0, 77, len(t) - 1):
            yoke = ry(run["phi"][i]) @ rx(run["theta"][i]) @ rz(alpha[i])
            np.testing.assert_allclose(poses["yoke"][i], yoke, atol=2e-6)
            np.testing.assert_allclose(poses["hull"][i], yoke @ rz(run["psi"][i]), atol=2e-6)
            np.testing.assert_allclose(poses["pendulum"][i], yoke @ rx(run["beta"][i]), atol=2e-6)
            mass = translation[i] + poses["pendulum"][i] @ np.array([0.0, -R_P, 0.0])
            np.testing.assert_allclose(rerun_log.pendulum_mass_position(
                {k: run[k][i] for k in run if k != "time"}, R_S, R_P), mass, atol=2e-6)
    # the yoke does pitch in the drawing: alpha reaches 0.3 rad
    assert np.max(np.abs(pitched["alpha"])) > 0.29
    views, _, _ = _blueprint(rec)
    origins = {v["ViewBlueprint:space_origin"][0] for v in views.values()}
    names = {v["ViewBlueprint:display_name"][0] for v in views.values()}
    assert "mujoco/slip_speed" not in origins and "signals/alpha" in origins
    assert {"discrepancy free_yoke - paper [deg]", "discrepancy free_yoke - paper [rad/s]",
            "discrepancy free_yoke - paper [m]"} <= names


# ------------------------------------------------------------------ viewer

def _fake_executable(folder: Path, name="rerun") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / name
    exe.write_text("#!/bin/sh\nexit 0\n")
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return exe


def test_viewer_command_prefers_the_rerun_beside_the_interpreter(tmp_path, monkeypatch):
    venv_rerun = _fake_executable(tmp_path / "venv" / "bin")
    _fake_executable(tmp_path / "elsewhere")
    monkeypatch.setattr(sys, "executable", str(tmp_path / "venv" / "bin" / "python"))
    monkeypatch.setenv("PATH", str(tmp_path / "elsewhere"))
    rrd = tmp_path / "x.rrd"
    assert rerun_log.viewer_command(rrd) == [str(venv_rerun), str(rrd), "--bind", "127.0.0.1"]
    assert rerun_log.viewer_command(rrd, web=True) == [str(venv_rerun), str(rrd), "--bind", "127.0.0.1",
                                                       "--web-viewer"]


def test_viewer_command_falls_back_to_path(tmp_path, monkeypatch):
    on_path = _fake_executable(tmp_path / "elsewhere")
    monkeypatch.setattr(sys, "executable", str(tmp_path / "no_venv" / "python"))
    monkeypatch.setenv("PATH", str(tmp_path / "elsewhere"))
    assert rerun_log.viewer_command("r.rrd", web=True) == [str(on_path), "r.rrd", "--bind", "127.0.0.1",
                                                           "--web-viewer"]
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(FileNotFoundError, match="rerun"):
        rerun_log.viewer_command("r.rrd")


def test_the_real_viewer_ships_with_the_wheel():
    exe = Path(rerun_log.rerun_executable())
    assert exe.name.startswith("rerun") and os.access(exe, os.X_OK)


def test_view_of_a_missing_file_is_a_clear_error(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(rerun_log.subprocess, "call", lambda *a, **k: calls.append(a) or 0)
    missing = tmp_path / "nothing_here.rrd"
    with pytest.raises(FileNotFoundError, match="nothing_here.rrd"):
        rerun_log.view(missing)
    assert calls == []


def test_view_runs_the_viewer_command_and_returns_its_exit_code(tmp_path, monkeypatch):
    rrd = tmp_path / "r.rrd"
    rrd.write_bytes(b"")
    calls = []
    monkeypatch.setattr(rerun_log.subprocess, "call", lambda cmd, **k: calls.append(cmd) or 3)
    assert rerun_log.view(rrd, web=True) == 3
    assert calls == [rerun_log.viewer_command(rrd, web=True)]
    assert calls[0][1:] == [str(rrd), "--bind", "127.0.0.1", "--web-viewer"]


def test_view_binds_to_this_machine_unless_asked(tmp_path, monkeypatch):
    """The viewer's own default is 0.0.0.0; the command passes 127.0.0.1 unless --bind says."""
    from spherical_robot import cli
    rrd = tmp_path / "r.rrd"
    rrd.write_bytes(b"")
    calls = []
    monkeypatch.setattr(rerun_log.subprocess, "call", lambda cmd, **k: calls.append(cmd) or 0)
    assert cli.main(["view", str(rrd), "--web"]) == 0
    assert cli.main(["view", str(rrd), "--bind", "0.0.0.0"]) == 0
    assert [c[c.index("--bind") + 1] for c in calls] == ["127.0.0.1", "0.0.0.0"]
