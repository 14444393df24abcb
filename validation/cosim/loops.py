"""Algebraic loops of an SSP system, as a master that reads feedthrough finds them: a cycle of
connections through outputs that depend directly on inputs, by the `dependencies` of each FMU's
modelDescription (its Outputs list). An output that declares none depends on every input: the
standard's default, and what every FMU of this project declared before the derivation gave the
lists (docs/system.md#no-algebraic-loop)."""
from __future__ import annotations

import numpy as np
from fmpy import read_model_description
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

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
    edges = [(f"{c.start_element}.{c.start_connector}", f"{c.end_element}.{c.end_connector}")
             for c in system.connections]
    for name, path in system.fmus.items():
        edges += [(f"{name}.{i}", f"{name}.{output}")
                  for output, inputs in feedthrough(path, declared=declared).items() for i in sorted(inputs)]
    nodes = sorted({n for e in edges for n in e})
    index = {n: k for k, n in enumerate(nodes)}
    rows, cols = zip(*((index[a], index[b]) for a, b in edges)) if edges else ((), ())
    graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(nodes), len(nodes)))
    _, label = connected_components(graph, directed=True, connection="strong")
    sets = {}
    for n, k in zip(nodes, label):
        sets.setdefault(k, []).append(n)
    self_loops = {a for a, b in edges if a == b}
    return sorted(c for c in sets.values() if len(c) > 1 or c[0] in self_loops)
