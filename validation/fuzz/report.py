"""The fuzzer's text: one call as a line, a finding with what replays it, the summary of a run."""
from __future__ import annotations

from ..codegen.variables import name_of
from ..fmu.fmi import STATUS_NAMES, status_name


def format_record(record) -> str:
    """A call as the trace and the report show it: [index] instance function(arguments) -> result."""
    index, label, name, log, status = record
    args = ", ".join(f"{k}={_short(v)}" for k, v in log)
    result = "" if status is None else f" -> {status_name(status)}"
    return f"[{index}] {label} {name}({args}){result}"


def _short(v) -> str:
    """Arguments as Python literals, long lists and strings cut."""
    if isinstance(v, list):
        items = ", ".join(_short(x) for x in v[:12])
        return f"[{items}, ... ({len(v)} in all)]" if len(v) > 12 else f"[{items}]"
    if isinstance(v, bytes) and len(v) > 40:
        return repr(v[:40]) + f"... ({len(v)} bytes)"
    return repr(v)


def format_failure(report: dict) -> str:
    k = report["index"]
    lines = [f"fuzz: FINDING at call {k} on {report['identifier']} (seed {report['seed']}): {report['finding']}"]
    if report["recent"]:
        lines.append(f"fuzz: the last {len(report['recent'])} calls, oldest first:")
        lines += [f"  {r}" for r in report["recent"]]
    if report.get("history"):
        lines.append(f"fuzz: the calls that changed {report['instance']} (OK or Warning), oldest first:")
        lines += [f"  {r}" for r in report["history"]]
    lines.append(f"fuzz: replay with --model {name_of(report['model'])} --seed {report['seed']} "
                 f"--calls {k + 1} --trace-from {max(0, k - 20)} (and the same --versions and build)")
    return "\n".join(lines)


def format_summary(stats: dict, failures: int = 0) -> str:
    s = stats["statuses"]
    lines = [f"fuzz: {stats['calls']} calls on {stats['identifier']}, seed {stats['seed']}, {failures} failures; "
             "statuses "
             + ", ".join(f"{name} {s[name]}" for name in STATUS_NAMES[:5])
             + f"; {stats['instances']} instances, {stats['log_messages']} log messages, "
             f"{stats['cleanup_calls']} calls to clean up, leak check {'on' if stats.get('leak_check') else 'off'}"]
    if "seconds" in stats:
        lines[0] += f"; {stats['seconds']:.1f} s"
    lines.append("fuzz: calls per function:")
    for name, counts in stats["functions"].items():
        total = sum(counts.values())
        detail = ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
        lines.append(f"  {name:38s} {total:7d}  ({detail})")
    if stats.get("seconds_per_function"):
        top = list(stats["seconds_per_function"].items())[:5]
        lines.append("fuzz: time in the FMU, most first: " + ", ".join(f"{n} {t:.2f} s" for n, t in top))
    if stats["slowest"]:
        lines.append("fuzz: slowest calls:")
        lines += [f"  {sec:8.3f} s  {desc}" for sec, desc in stats["slowest"]]
    return "\n".join(lines)

