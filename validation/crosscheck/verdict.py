"""The cross-check's verdict and the domain it holds in.

Four verdicts (VERDICTS):

- ``pass``: every judged signal's reference is accurate enough (crosscheck.ladder: its
  remaining error within REFERENCE_FRACTION of the tolerance, its order as expected) and
  every discrepancy MuJoCo - FMU (reference less FMU) is within its tolerance;
- ``fail``: a discrepancy over its tolerance on a signal whose reference is accurate
  enough: a model error, as far as the reference can tell;
- ``inconclusive``: no such failure, but a judged signal's reference is not accurate
  enough even at the ladder's finest step: MuJoCo cannot decide the run;
- ``outside_domain``: a run that would fail or be inconclusive while the floor lets go of
  the ball (lift-off: the FMU's normal force negative, or MuJoCo's contact without force)
  or, with the floor's friction coefficient `mu` set, while rolling needs more friction than
  the floor gives (slip: the FMU's friction_ratio over mu, at the embedded solver's points
  as its warnings give them), unless it already fails or is inconclusive before the run
  first leaves the domain. The FMU's rolling constraint is bilateral and never slips, a
  floor is neither: neither a pass nor a model error. MuJoCo's lift-off counts only where
  its contact is believed: a reference that slides whatever the step (the ladder's
  compliance check) bounces off the floor at every servo kick, and is inconclusive instead.
  On the Coulomb floor a run that would fail is inconclusive where MuJoCo's hull has left the
  floor while the FMU's slides on it (unmatched_flights: MuJoCo's contact lifts a sliding hull,
  so its reference is not the Coulomb law's there), unless it already fails before the first
  such flight.

The domain (`domain`) comes from the FMU's `normal_force` and `friction_ratio` outputs
where its trajectory has them, else from MuJoCo's contact (its normal force and the steps
without contact force, of the finest level); MuJoCo's lift-off counts in either case
(where its contact is believed, domain_left).
What a verdict does to an exit status is the CLI's business (cli/crosscheck.py)."""
from __future__ import annotations

import re

import numpy as np

PASS, FAIL, INCONCLUSIVE, OUTSIDE_DOMAIN = "pass", "fail", "inconclusive", "outside_domain"
VERDICTS = (PASS, FAIL, INCONCLUSIVE, OUTSIDE_DOMAIN)
#: how the reports write each verdict (a non-pass in bold)
LABELS = {PASS: "PASS", FAIL: "**FAIL**", INCONCLUSIVE: "**INCONCLUSIVE**", OUTSIDE_DOMAIN: "**OUTSIDE DOMAIN**"}
#: the order the reports rank a set of runs by, worst first
SEVERITY = (FAIL, INCONCLUSIVE, OUTSIDE_DOMAIN, PASS)


def decide(checks: dict, trusted: dict, lift_off: bool = False, before: tuple | None = None) -> str:
    """checks: {signal: discrepancy within its tolerance}; trusted: {signal: its
    reference accurate enough}; lift_off: the run left the FMU's domain somewhere;
    before: (checks, trusted) over the samples before the first lift-off, or None (no
    lift-off, or none before it).

    A failure where the reference is accurate enough is a fail, else an untrusted
    reference is inconclusive, else a pass. With a lift-off, a run that is not a pass is
    outside the domain, unless it already fails (or is inconclusive) before the first
    lift-off: a model error in the domain is a model error whatever follows."""
    failed_trusted = [s for s, ok in checks.items() if not ok and trusted.get(s, False)]
    if failed_trusted:
        verdict = FAIL
    elif not all(trusted.get(s, False) for s in checks):
        verdict = INCONCLUSIVE
    else:
        verdict = PASS
    if verdict == PASS or not lift_off:
        return verdict
    if before is not None:
        in_domain = decide(*before)
        if in_domain != PASS:
            return in_domain
    return OUTSIDE_DOMAIN


def domain_left(dom: dict, believe_mujoco: bool = True, slips: bool = True) -> list[list[float]]:
    """The merged [start, end] of where the run leaves the FMU's domain: its lift-offs (the
    FMU's floor pulls; MuJoCo's contact has no force, where it is believed: believe_mujoco,
    not where the reference slides whatever the step, crosscheck.ladder's compliance) and its
    slips (from the first point the FMU warned of; its warnings give no end; slips=False:
    the lift-offs alone)."""
    return _merge([d for d in dom["lift_off_detail"] if d["by"] == "fmu" or believe_mujoco]
                  + (dom["slip"] if slips else []))


def reasons(verdict: str, m: dict, estimate, lift_off: list, slip: list = (), flights: list = ()) -> list[str]:
    """Why: the signals over their tolerance (with the reference's error), the untrusted
    references, the lift-off intervals and the slips (domain's), and on the Coulomb floor
    MuJoCo's flights where the FMU stays on the floor (unmatched_flights); for a pass, none."""
    from . import metrics
    out = []
    if verdict == PASS:
        return out
    for s, ok in m["checks"].items():
        if not ok:
            e = estimate.signals[s]
            ref = "untrusted" if not estimate.signal_trusted(s) else metrics.display(e.remaining, s)
            out.append(f"{s}: discrepancy {metrics.display(m['max_abs_error'][s], s)} > tolerance "
                       f"{metrics.display(m['tolerances'][s], s)} (reference error {ref})")
    out += estimate.reasons
    if verdict == INCONCLUSIVE and "agree_until_s" in m:
        out.append(f"the engines agree within every tolerance up to t = {m['agree_until_s']:g} s")
    if flights:
        lost = sum(d["no_contact_s"] for d in flights)
        where = ", ".join(f"{d['start']:g}-{d['end']:g} s" for d in flights[:4]) + (", ..." if len(flights) > 4 else "")
        out.append(f"MuJoCo's hull leaves the floor where the FMU's slides on it: {len(flights)} "
                   f"interval{'s' if len(flights) > 1 else ''} ({where}), {lost * 1e3:.3g} ms without "
                   "contact in all at its finest step: its soft contact trades the normal force against "
                   "the friction in a slide and lifts the sliding hull, a difference of the contact models "
                   "that no step removes (docs/crosscheck.md#why-mujocos-slides-do-not-converge)")
    if verdict == OUTSIDE_DOMAIN:
        out += [f"lift-off {a:g}-{b:g} s: the FMU's rolling constraint holds the ball on the floor, "
                "a contact lets it go" for a, b in lift_off]
        out += [f"slip at {d['start']:g} s: rolling needs friction_ratio {d['friction_ratio']:.3g} > mu = "
                f"{d['mu']:g}, more friction than the floor gives; the FMU keeps it rolling" for d in slip]
    return out


def worst(verdicts) -> str:
    """The verdict of a set of runs: its worst (SEVERITY), PASS for none."""
    found = set(verdicts)
    return next((v for v in SEVERITY if v in found), PASS)


def intervals(mask, time) -> list[tuple[int, int]]:
    """Index ranges (first, last) of the runs of True in mask."""
    mask = np.asarray(mask, bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1))


def _merge(spans: list[dict]) -> list[list[float]]:
    out: list[list[float]] = []
    for span in sorted(spans, key=lambda d: d["start"]):
        if out and span["start"] <= out[-1][1] + 1e-12:
            out[-1][1] = max(out[-1][1], span["end"])
        else:
            out.append([span["start"], span["end"]])
    return out


#: the FMU's warnings at a lift-off's first point and at its end (sr_robot.c's watch_contact)
FMU_LIFT_OFF = re.compile(r"at t = (\S+) s normal_force = (\S+) N < 0")
FMU_LIFT_OFF_END = re.compile(r"at t = (\S+) s normal_force = \S+ N >= 0 again: the floor pulled the hull from "
                              r"t = (\S+) s for \S+ s, down to (\S+) N, pull impulse (\S+) N\.s")


#: the FMU's warning at a slip's first point (sr_robot.c's watch_contact; mu > 0 only)
FMU_SLIP = re.compile(r"at t = (\S+) s friction_ratio = (\S+) > mu = (\S+): ")


def fmu_warned_slip(warnings: list[str]) -> list[dict]:
    """The slips the FMU warned of: where rolling first needs more friction than the floor's
    mu, at the points it watched (a kick shorter than a step is among them). Its warnings
    give the first point of each, not the end: start and end are that time."""
    out = []
    for text in warnings:
        if (m := FMU_SLIP.search(text)):
            t, ratio, mu = map(float, m.groups())
            out.append({"start": t, "end": t, "by": "fmu", "friction_ratio": ratio, "mu": mu})
    return out


def fmu_warned_lift_off(warnings: list[str], t_end: float) -> list[dict]:
    """The lift-offs the FMU warned of, at the points it watched (the embedded solver's,
    which a pull of a millisecond does not escape): from its first point to the first
    that pushes again, the smallest normal force and the pull impulse (N.s, positive,
    piecewise linear between the points); one still under way at the run's end ends at
    t_end, its impulse unknown (None)."""
    out, open_start = [], None
    for text in warnings:
        if (m := FMU_LIFT_OFF_END.search(text)):
            end, start, n_min, impulse = map(float, m.groups())
            out.append({"start": start, "end": end, "by": "fmu", "pull_impulse": impulse,
                        "normal_force_min": n_min, "at": "solver"})
            open_start = None
        elif (m := FMU_LIFT_OFF.search(text)):
            open_start = (float(m.group(1)), float(m.group(2)))
    if open_start is not None:
        out.append({"start": open_start[0], "end": float(t_end), "by": "fmu", "pull_impulse": None,
                    "normal_force_min": open_start[1], "at": "solver"})
    return out


def fmu_lift_off(fmu) -> list[dict]:
    """Where the FMU's floor pulls: the lift-offs it warned of where its run kept its
    warnings (info["warnings"], fmu_warned_lift_off), else where normal_force < 0 at a
    sample: from the sample before to the sample after (the sign changes in between),
    with the pull impulse, the integral of the negative normal force (trapezoid over the
    samples, N.s, given positive)."""
    if "warnings" in fmu.info:
        return fmu_warned_lift_off(fmu.info["warnings"], fmu.time[-1])
    t, n = fmu.time, np.asarray(fmu["normal_force"], float)
    pull = np.maximum(-n, 0.0)
    out = []
    for i, j in intervals(n < 0.0, t):
        a, b = max(i - 1, 0), min(j + 1, len(t) - 1)
        out.append({"start": float(t[a]), "end": float(t[b]), "by": "fmu",
                    "pull_impulse": float(np.trapezoid(pull[a:b + 1], t[a:b + 1])),
                    "normal_force_min": float(np.min(n[i:j + 1])), "at": "samples"})
    return out


def fmu_normal_force_min(fmu) -> float:
    """The FMU's smallest normal force [N]: at the samples and, where its run kept its
    warnings, at the points it watched in each lift-off (the pull of a millisecond the
    samples miss)."""
    return float(min([np.min(fmu["normal_force"])] + [d["normal_force_min"] for d in fmu_lift_off(fmu)]))


def mujoco_lift_off(mj, timestep: float) -> list[dict]:
    """Where MuJoCo's contact has no force in a step: each sample interval holding such
    steps (merged when successive), with the time without contact force (steps x step).
    No pull impulse: a contact cannot pull."""
    t, lost = mj.time, np.asarray(mj["contact_lost_steps"], float)
    out = []
    for i, j in intervals(lost > 0, t):
        out.append({"start": float(t[max(i - 1, 0)]), "end": float(t[j]), "by": "mujoco",
                    "no_contact_s": float(np.sum(lost[i:j + 1]) * timestep), "pull_impulse": None})
    return out


def fmu_flies(fmu, start: float, end: float) -> bool:
    """Whether the FMU on the Coulomb floor leaves it in [start, end]: a sample in flight, or a
    landing's loss (a flight of a millisecond falls between the samples; its landing does not)."""
    if "contact_mode" not in fmu:
        return False
    w = (fmu.time >= start - 1e-9) & (fmu.time <= end + 1e-9)
    if np.any(np.asarray(fmu["contact_mode"])[w] == 2.0):
        return True
    loss = np.asarray(fmu["impact_loss"])[w] if "impact_loss" in fmu else np.zeros(0)
    return bool(loss.size) and bool(loss[-1] > loss[0])


def unmatched_flights(dom: dict) -> list[dict]:
    """On the Coulomb floor, MuJoCo's intervals without contact where the FMU stays on the floor."""
    return [d for d in dom.get("flight", []) if not d.get("fmu_flies", False)]


def domain(fmu, mj, timestep: float, floor: str = "rolling") -> dict:
    """metrics.json's `domain`. fmu: the FMU's trajectory; mj: MuJoCo's finest level, run at
    `timestep`. source: whose normal force and friction ratio the minimum and maximum are
    ("fmu": its outputs, at the samples and, where its run kept its warnings, at the embedded
    solver's points in a lift-off (fmu_points "solver", else "samples"); "mujoco": the minimum
    over every step, the ratio at the samples). lift_off: the merged [start, end] of both engines' lift-off [s];
    lift_off_detail: each engine's intervals; slip: where the FMU warned that rolling needs more
    friction than its mu (fmu_warned_slip; none where mu is 0 or the run kept no warnings).
    floor: the FMU's (variables.FLOORS); on the Coulomb floor the FMU lifts off and slides as
    MuJoCo does, so neither leaves its domain: MuJoCo's intervals without contact are kept as
    `flight`, not as lift-offs, each with `fmu_flies` (whether the FMU leaves the floor there
    too)."""
    spans = mujoco_lift_off(mj, timestep)
    flight = []
    if floor == "coulomb":
        flight, spans = [dict(d, fmu_flies=fmu_flies(fmu, d["start"], d["end"])) for d in spans], []
    if "normal_force" in fmu:
        source = "fmu"
        normal_min = fmu_normal_force_min(fmu)
        spans = fmu_lift_off(fmu) + spans
    else:
        source = "mujoco"
        normal_min = float(np.min(mj["normal_force_min"]))
    if "friction_ratio" in fmu:
        ratio = float(np.max(np.abs(fmu["friction_ratio"])))
        ratio_source = "fmu"
    else:
        n, f = np.asarray(mj["normal_force"], float), np.asarray(mj["tangential_force"], float)
        touching = n > 0.0
        ratio = float(np.max(f[touching] / n[touching])) if np.any(touching) else float("inf")
        ratio_source = "mujoco"
    return {"source": source, "fmu_points": "solver" if "warnings" in fmu.info else "samples",
            "normal_force_min": normal_min, "friction_ratio_max": ratio,
            "friction_ratio_source": ratio_source, "lift_off": _merge(spans),
            "slip": fmu_warned_slip(fmu.info.get("warnings", [])),
            "lift_off_detail": sorted(spans, key=lambda d: (d["start"], d["by"])), "floor": floor,
            "flight": flight}
