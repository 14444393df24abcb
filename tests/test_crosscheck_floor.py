"""The MuJoCo cross-check on the Coulomb floor (`crosscheck --floor coulomb`): the Coulomb FMU
against MuJoCo with the floor's friction coefficient, judged through the slides and the hop
by the same ladder, extrapolation and error budget; MuJoCo's hop is in the FMU's domain there,
not outside it."""
import json

import pytest

from spherical_robot import cli, crosscheck
from spherical_robot.codegen import variables
from spherical_robot.cli.crosscheck import EXIT_STATUS
from spherical_robot.model import scenarios


def _coulomb(all_fmus, model):
    return all_fmus[variables.on_floor(model, "coulomb").key][3]


@pytest.mark.slow
def test_the_papers_manoeuvre_on_mu_0_8_passes_against_mujoco_at_the_same_friction(all_fmus, tmp_path):
    """The paper's robot with the ideal servo on mu 0.8: it slides at 0, 5 and 20 s and hops for
    about a millisecond at 20 s, in both engines; the check passes at 0.1 deg / 1 cm with MuJoCo
    refined to 0.0625 ms (the hop does not cap the ladder on this floor) and agrees to what the
    independent Python reference agreed (tests/test_floor.py): 0.0016 deg of heading, 0.0060 deg
    of wobble, 0.003 cm. The energy books close (friction and landings counted)."""
    out = tmp_path / "cc"
    code = cli.main(["crosscheck", "--floor", "coulomb", "--set", "mu=0.8", "--fmu",
                     str(_coulomb(all_fmus, "paper")), "--out", str(out), "--workers", "2"])
    m = json.loads((out / "metrics.json").read_text())
    assert code == EXIT_STATUS["pass"] and m["verdict"] == "pass", m["verdict_reasons"]
    assert m["floor"] == "coulomb" and m["fmu_model"] == "SphericalRobotCoulomb"
    assert m["contact"]["friction"][0] == 0.8
    assert m["reference"]["timesteps"][-1] == pytest.approx(6.25e-5)
    err = m["max_abs_error"]
    assert err["phi"] < 0.005 * 3.14159 / 180 and err["theta"] < 0.01 * 3.14159 / 180 and err["X"] < 1e-4
    dom = m["domain"]
    assert dom["lift_off"] == [] and dom["slip"] == []
    # MuJoCo's hop, in the domain, where the FMU flies too (its landing's loss)
    assert any(19.9 <= f["start"] <= 20.1 and f["fmu_flies"] for f in dom["flight"])
    assert m["fmu_energy_drift"] < 1e-6


@pytest.mark.slow
def test_the_free_yoke_on_mu_0_8_is_inconclusive_where_mujoco_does_not_converge(all_fmus, tmp_path):
    """The free yoke on mu 0.8: MuJoCo's levels do not settle at first order down to 0.03125 ms
    (observed orders outside [0.5, 2]), so the check cannot decide; it says so and why, and
    does not call the run outside the domain nor fail it on an untrusted reference."""
    result, _ = crosscheck.check(_coulomb(all_fmus, "free_yoke"), scenarios.TURNING, tmp_path, {"mu": 0.8},
                                 progress=False, workers=2)
    assert result["verdict"] == "inconclusive", result["verdict_reasons"]
    assert any("observed order" in r or "remaining error" in r for r in result["verdict_reasons"])
    assert result["domain"]["lift_off"] == []
    # why: MuJoCo's hull leaves the floor at the kicks, where the FMU's slides on it
    assert any(f["start"] <= 5.0 <= f["end"] and not f["fmu_flies"] for f in result["domain"]["flight"])
    assert any("leaves the floor where the FMU's slides" in r for r in result["verdict_reasons"])
    assert max(result["max_abs_error"][s] for s in ("phi", "theta")) < 0.2 * 3.14159 / 180
    assert result["agree_until_s"] > 5.0      # 14.8 s measured


def test_the_floor_must_be_the_fmus(all_fmus, tmp_path):
    with pytest.raises(SystemExit, match="is on the coulomb floor"):
        cli.main(["crosscheck", "--floor", "rolling", "--fmu", str(_coulomb(all_fmus, "paper")),
                  "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="Y: unknown"):
        cli.main(["crosscheck", "--floor", "rolling", "--out", str(tmp_path), "--set", "Y=0.2"])


def test_simulate_runs_the_coulomb_fmu_and_says_what_the_floor_took(all_fmus, tmp_path, capsys):
    """`simulate --floor coulomb`: a drop of 5 cm onto the floor, the start height a --set start value."""
    code = cli.main(["simulate", "--floor", "coulomb", "--scenario", "straight", "--set", "Y=0.2",
                     "--fmu", str(_coulomb(all_fmus, "paper")), "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert code == 0
    assert "on the Coulomb floor (mu = 0.8)" in text and "impact_loss = 0.981" in text
    header = (tmp_path / "straight.csv").read_text().splitlines()[0].split(",")
    assert {"Y", "contact_mode", "slip_speed", "friction_work", "impact_loss"} <= set(header)


@pytest.mark.slow
def test_the_campaigns_corner_robot_on_mu_0_6_is_inconclusive_not_outside_the_domain(all_fmus, tmp_path):
    """The corner robot of issue 29 (free yoke, m_H 0.3, m_Y 0.2, m_P 2.0, R_s 0.25, R_p 0.2, on
    mu 0.6; the hull starts on its own floor, Y = R_s, without being told): outside the rolling
    FMU's domain, inside the Coulomb one's. MuJoCo does not converge there, so the check is
    inconclusive, naming the orders it measured; it neither fails it nor calls it outside."""
    robot = {"mu": 0.6, "m_H": 0.3, "m_Y": 0.2, "m_P": 2.0, "R_s": 0.25, "R_p": 0.2}
    result, _ = crosscheck.check(_coulomb(all_fmus, "free_yoke"), scenarios.TURNING, tmp_path, robot,
                                 progress=False, workers=2)
    assert result["verdict"] == "inconclusive", result["verdict_reasons"]
    assert any("observed order" in r for r in result["verdict_reasons"])
    assert result["domain"]["lift_off"] == [] and result["domain"]["slip"] == []
    # and how long the two engines agree (10.07 s measured: past the kick at 5 s)
    assert 5.0 < result["agree_until_s"] < 30.0
    assert f"the engines agree within every tolerance up to t = {result['agree_until_s']:g} s" in result["verdict_reasons"]
    # and how sensitive the FMU's own trajectory is (0.0122 deg of heading for 1e-6 of m_P, measured)
    sens = result["fmu_sensitivity"]
    assert sens["parameter"] == "m_P" and sens["relative_change"] == 1e-6 and sens["max_change"]["phi"] > 0.0
    assert any("its sensitivity" in r for r in result["verdict_reasons"])


def test_mujocos_flights_are_matched_against_the_fmus_modes_and_landings():
    """A MuJoCo interval without contact is the FMU's too where a sample is in flight or a
    landing's loss falls in it; otherwise it is named among the reasons of a verdict that is
    not a pass."""
    import numpy as np
    from spherical_robot.crosscheck import verdict
    from spherical_robot.model.trajectory import Trajectory
    t = np.arange(11) * 0.01
    mode = np.zeros(11)
    loss = np.where(t >= 0.075, 1e-3, 0.0)        # a landing between 0.07 and 0.08 s
    fmu = Trajectory(t, {"contact_mode": mode, "impact_loss": loss})
    assert verdict.fmu_flies(fmu, 0.07, 0.08) and not verdict.fmu_flies(fmu, 0.02, 0.03)
    mode[5] = 2.0
    assert verdict.fmu_flies(fmu, 0.045, 0.055)
    dom = {"flight": [{"start": 0.02, "end": 0.03, "no_contact_s": 0.004, "fmu_flies": False},
                      {"start": 0.07, "end": 0.08, "no_contact_s": 0.001, "fmu_flies": True}]}
    assert verdict.unmatched_flights(dom) == dom["flight"][:1]


@pytest.mark.slow
def test_a_discrepancy_after_mujoco_lifts_a_sliding_hull_is_inconclusive_not_a_fail(all_fmus, tmp_path):
    """Robot 1 of `campaign --n 10 --seed 1 --floor coulomb --draw mu=0.3:1.0` (free yoke, turning,
    mu 0.352): MuJoCo's reference converges (remaining error 0.013 deg) 0.30 deg of heading from
    the FMU, but from t = 0 MuJoCo's hull leaves the floor at each kick where the FMU's slides on
    it: the reference is not the Coulomb law's there, so the check cannot call it the FMU's error
    (it was a fail)."""
    robot = {"m_H": 0.5986851526812904, "m_Y": 0.5671375841873953, "m_P": 1.261448989838625,
             "R_s": 0.12344472644085874, "R_p": 0.08907928098766096, "k_psi_dot": 39.879913598914825,
             "k_beta": 494.3084921184171, "d_beta": 49.43084921184172, "mu": 0.35199851556700135}
    result, _ = crosscheck.check(_coulomb(all_fmus, "free_yoke"), scenarios.TURNING, tmp_path, robot,
                                 progress=False, workers=2)
    assert result["verdict"] == "inconclusive", result["verdict_reasons"]
    assert result["max_abs_error"]["phi"] > 0.2 * 3.14159 / 180       # over the tolerance, trusted
    assert any(r.startswith("phi: discrepancy") and "untrusted" not in r for r in result["verdict_reasons"])
    assert any("leaves the floor where the FMU's slides" in r for r in result["verdict_reasons"])


def test_a_robot_dropped_onto_the_floor_is_cross_checked_from_the_drop(all_fmus, tmp_path):
    """`--set Y=0.2` drops the robot 5 cm in both engines (MuJoCo's twin starts its hull there,
    the contact point at rest): the flight at the start is both engines' (the domain's flight is
    matched by the FMU's), the landing and the roll after it pass at 0.1 deg / 1 cm (the free
    scenario: tilted, spinning; measured 0.015 deg heading, 0.072 deg wobble, 0.016 cm)."""
    result, _ = crosscheck.check(_coulomb(all_fmus, "paper"), scenarios.SCENARIOS["free"], tmp_path,
                                 {"mu": 0.8, "Y": 0.2}, progress=False, workers=2)
    assert result["verdict"] == "pass", result["verdict_reasons"]
    first = result["domain"]["flight"][0]
    assert first["start"] == 0.0 and first["fmu_flies"] and first["no_contact_s"] > 0.09
    with pytest.raises(Exception, match="slip_x"):
        crosscheck.check(_coulomb(all_fmus, "paper"), scenarios.SCENARIOS["free"], tmp_path,
                         {"mu": 0.8, "slip_x": 0.1}, progress=False)
