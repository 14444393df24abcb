"""Algebraic loops of an SSP system, as a master that reads feedthrough finds them: a cycle of
connections through outputs that depend directly on inputs, by the `dependencies` of each FMU's
modelDescription (its Outputs list). An output that declares none depends on every input: the
standard's default, and what every FMU of this project declared before the derivation gave the
lists (docs/system.md#no-algebraic-loop)."""
from __future__ import annotations

from fmpy import read_model_description

from ..fmu.ssp import System


def feedthrough(fmu_path, *, declared: bool = True) -> dict[str, set[str]]:
    """{output: the inputs it depends on directly} of an FMU (FMI 2 or 3). declared=False: as an
    importer must read an FMU without dependencies (every output on every input)."""
    md = read_model_description(str(fmu_path))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    out = {}
    for u in md.outputs:
        deps = u.dependencies if declared else None
        out[u.variable.name] = set(inputs) if deps is None else {k.name for k in deps if k.name in inputs}
    return out


def algebraic_loops(system: System, *, declared: bool = True) -> list[list[str]]:
    """The system's algebraic loops: each a strongly connected set of signals
    (`component.variable`, sorted) of the graph whose edges are the connections (output to input)
    and each FMU's direct feedthrough (input to output); [] where there is none."""
    edges: dict[str, set[str]] = {}
    for c in system.connections:
        edges.setdefault(f"{c.start_element}.{c.start_connector}", set()).add(f"{c.end_element}.{c.end_connector}")
    for name, path in system.fmus.items():
        for output, inputs in feedthrough(path, declared=declared).items():
            for i in inputs:
                edges.setdefault(f"{name}.{i}", set()).add(f"{name}.{output}")
    return [sorted(c) for c in _strongly_connected(edges) if len(c) > 1 or next(iter(c)) in edges.get(next(iter(c)), ())]


def _strongly_connected(edges: dict[str, set[str]]) -> list[set[str]]:
    """Tarjan's strongly connected components, iteratively (no recursion limit)."""
    index, low, on_stack, stack, found, counter = {}, {}, set(), [], [], [0]
    nodes = sorted(set(edges) | {w for ws in edges.values() for w in ws})
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, successors = work[-1]
            advanced = False
            for w in successors:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    advanced = True
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.add(w)
                    if w == v:
                        break
                found.append(component)
    return found
