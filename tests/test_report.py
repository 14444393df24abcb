"""`spherical-robot report`: every scenario of the cross-check for the chosen models, one
verdict table (index.md, index.html) that matches each run's metrics.json, one recording
(validation.rrd) with every run under its own entity path opening on the verdict table,
and the exit status of the worst verdict. The fast tests run one short scenario for both
models, the free-yoke model's run made to fail by a pendulum 5 % heavier on MuJoCo's side
(1.4 cm of X at 0.5 ms, an accurate reference: a fail, not inconclusive)."""
import base64
import json
import math
import re

import pytest
import rerun.blueprint as rrb
from rrd_reading import Recording

from spherical_robot import cli
from spherical_robot.cli.crosscheck import EXIT_STATUS
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.codegen import variables
from spherical_robot.report import document as html
from spherical_robot.crosscheck import metrics, overview
from spherical_robot.model.scenarios import SCENARIOS

SHORT = "straight"
HEAVY = {"m_P": 1.05}   # MuJoCo's pendulum in the free-yoke model's run: the failing run
# display units of the table, stated here rather than taken from the module
TO_SI = {"deg": math.pi / 180, "cm": 0.01, "rad/s": 1.0}
# the tests of the failing report: one xdist worker runs them (the report once)
FAILING_REPORT = pytest.mark.xdist_group("failing-report")


@pytest.fixture(scope="module")
def failing_report(fmu_dir, tmp_path_factory):
    """The short scenario for both models, the free-yoke run against a MuJoCo robot with a heavier pendulum."""
    out = tmp_path_factory.mktemp("report")
    real = overview.check

    def check(fmu, scenario, out_dir, **options):
        if fmu_engine.model_of(fmu) == "free_yoke":
            options["mujoco_overrides"] = HEAVY
        return real(fmu, scenario, out_dir, **options)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(overview, "check", check)
        code = cli.main(["report", "--out", str(out), "--fmu-dir", str(fmu_dir), "--scenario", SHORT])
    return code, out


def table_rows(index: str) -> list[list[str]]:
    lines = [line for line in index.split("## Verdicts", 1)[1].split("\n") if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    return header, [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]


def parse_value(text: str) -> tuple[float, float]:
    """'0.0123 deg' -> (value in SI, half a unit of its last digit in SI)."""
    number, unit = text.split()
    decimals = len(number.split(".")[1]) if "." in number else 0
    return float(number) * TO_SI[unit], 0.5 * 10 ** -decimals * TO_SI[unit]


@FAILING_REPORT
def test_a_failing_run_fails_the_report(failing_report):
    code, out = failing_report
    assert code == EXIT_STATUS["fail"] == 1
    paper = json.loads((out / "paper" / SHORT / "metrics.json").read_text())
    assert paper["passed"] is True and paper["verdict"] == "pass"
    written = json.loads((out / "free-yoke" / SHORT / "metrics.json").read_text())
    assert written["passed"] is False and written["verdict"] == "fail" and written["checks"]["X"] is False
    assert written["reference"]["trusted"]["X"] is True and written["mujoco_overrides"] == HEAVY


@FAILING_REPORT
def test_the_table_matches_each_runs_metrics(failing_report):
    _, out = failing_report
    header, rows = table_rows((out / "index.md").read_text())
    assert [r[:2] for r in rows] == [[f"[{SHORT}](#{SHORT}-{m})", m] for m in ("paper", "free-yoke")]
    assert header[2] == "verdict"
    signals = [h.split()[0] for h in header[3:-4]]
    assert set(signals) == set(metrics.MODEL_TOLERANCES["free_yoke"])
    for row in rows:
        model = row[1]
        written = json.loads((out / model / SHORT / "metrics.json").read_text())
        assert written["model"] == variables.model(model).key and written["scenario"] == SHORT
        for signal, text in zip(signals, row[3:-4]):
            if signal not in written["tolerances"]:
                assert text == "n/a"
                continue
            fail = text.startswith("**")
            judged, ref_text = text.rsplit(" (ref ", 1)
            error_text, tol_text = re.split(r" <= | > ", judged.strip("*").removesuffix(" FAIL"))
            error, half = parse_value(error_text)
            assert abs(error - written["max_abs_error"][signal]) <= half * (1 + 1e-9), (model, signal, text)
            tol, half = parse_value(tol_text)
            assert abs(tol - written["tolerances"][signal]) <= half * (1 + 1e-9)
            assert fail == (not written["checks"][signal])
            ref, half = parse_value(ref_text.removesuffix(")").removesuffix(" untrusted"))
            assert abs(ref - written["reference"]["error_estimate"][signal]) <= half * (1 + 1e-9)
            assert ref_text.endswith(" untrusted)") == (not written["reference"]["trusted"][signal])
        steps, lift = row[-4:-2]
        assert steps == ", ".join(f"{h * 1e3:g}" for h in written["reference"]["timesteps"])
        assert lift == "none" and written["domain"]["lift_off"] == []
        verdict, (slip, energy) = row[2], row[-2:]
        assert float(slip) == pytest.approx(written["max_slip_speed"], rel=5e-4)
        mj, fmu = (float(v) for v in energy.split(" / "))
        assert mj == pytest.approx(written["mujoco_energy_drift"], rel=5e-4)
        assert fmu == pytest.approx(written["fmu_energy_drift"], rel=5e-4)
        assert verdict == {"pass": "PASS", "fail": "**FAIL**"}[written["verdict"]]


@FAILING_REPORT
def test_each_run_has_its_section_figures_and_files(failing_report):
    _, out = failing_report
    index = (out / "index.md").read_text()
    for model in ("paper", "free-yoke"):
        assert f"## {SHORT}: {model}" in index
        for name in ("report.md", "metrics.json", "crosscheck.rrd", "eight_panels.png", "discrepancy.png",
                     "convergence.png"):
            assert f"]({model}/{SHORT}/{name})" in index
            assert (out / model / SHORT / name).stat().st_size > 500


@FAILING_REPORT
def test_the_html_page_is_self_contained(failing_report):
    _, out = failing_report
    page = (out / "index.html").read_text()
    sources = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(sources) == 6          # three figures of each run
    for src in sources:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert page.count("<tr>") == 3 and "<strong>" in page
    assert "|---" not in page and "![" not in page and "](" not in page
    assert f'id="{SHORT}-free-yoke"' in page and f'href="#{SHORT}-free-yoke"' in page


@FAILING_REPORT
def test_one_recording_holds_every_run_and_opens_on_the_verdicts(failing_report):
    _, out = failing_report
    rec = Recording(out / "validation.rrd")
    assert len(rec.recordings) == 1 and len(rec.blueprints) == 1
    entities = rec.entities()
    for model in ("paper", "free-yoke"):
        for entity in ("signals/phi/fmu", "discrepancy/X", "world/mujoco/hull", "summary", "figures/eight_panels",
                       "figures/convergence"):
            assert f"/{model}/{SHORT}/{entity}" in entities, (model, entity)
    cover = rec.static["/verdicts"]["TextDocument:text"][0]
    assert "| straight | paper |" in cover and "**FAIL**" in cover
    assert not re.search(r"\]\((?![a-z][a-z0-9+.-]*:)", cover)          # no relative link or image
    views, containers, _ = rec.blueprint()
    tabs = [c for c in containers.values()
            if c["ContainerBlueprint:container_kind"] == [rrb.components.ContainerKind.Tabs.value]
            and c.get("ContainerBlueprint:active_tab")]
    (top,) = [c for c in tabs if views.get(c["ContainerBlueprint:active_tab"][0], {}).get(
        "ViewBlueprint:space_origin") == ["verdicts"]]
    names = [containers[k]["ContainerBlueprint:display_name"][0] for k in top["ContainerBlueprint:contents"][1:]]
    assert names == [f"{m} / {SHORT}" for m in ("paper", "free-yoke")]
    origins = {v["ViewBlueprint:space_origin"][0] for v in views.values()}
    assert {f"{m}/{SHORT}/world" for m in ("paper", "free-yoke")} <= origins


def test_the_report_refuses_what_it_cannot_run(tmp_path, all_fmus):
    with pytest.raises(ValueError, match="free_yoke"):
        overview.report({"paper": all_fmus["paper"][3]}, tmp_path, ["free_yoke"], progress=False)
    assert cli.main(["report", "--out", str(tmp_path), "--fmu-dir", str(tmp_path / "none")]) == 2
    with pytest.raises(SystemExit):
        cli.main(["report", "--model", "both"])


def test_html_refuses_markdown_it_does_not_render(tmp_path):
    with pytest.raises(ValueError, match="does not render"):
        html.page("# T\n\n> a quote\n", tmp_path, "t")
    assert "<em>x</em>" in html.page("*x*\n", tmp_path, "t")


@pytest.mark.slow
@pytest.mark.xdist_group("validation-report")      # test_crosscheck.py reads its runs
def test_the_whole_report_passes(validation_report):
    """Every scenario for every model: the cross-check's bar holds in each run."""
    code, out = validation_report
    assert code == 0
    _, rows = table_rows((out / "index.md").read_text())
    assert len(rows) == len(SCENARIOS) * len(variables.MODELS)
    assert all(r[2] == "PASS" for r in rows), [r[:3] for r in rows]
