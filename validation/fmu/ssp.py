"""SSP 1.0 packages (System Structure and Parameterization, Modelica Association): a zip
with `SystemStructure.ssd` and the FMUs under `resources/`.

`write` makes one from components (an FMU and its variable table each), connections,
parameter values and a default experiment; `connections_between` derives the connections
from the two tables (an output feeds the input of the same name), so that no connection
list is typed by hand. The parameters go inline, as one `ssv:ParameterSet` per component
binding, all of one name (ecos applies a parameter set by name). Every input, output and
parameter of a table is declared as a connector. The prefixes are the standard's
(`ssd:`, `ssc:`, `ssv:`): some readers (ecos) match them literally.

`read` opens a package for a master: the components with their extracted FMUs, the
connections, the parameter values and the experiment."""
from __future__ import annotations

import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from ..codegen import variables

SSD = "SystemStructure.ssd"
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)
KINDS = ("input", "output", "parameter")     # the table's causalities a connector is declared for
FMU_TYPE = "application/x-fmu-sharedlibrary"


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


@dataclass(frozen=True)
class Component:
    name: str                  # the element's name in the system, e.g. "robot"
    fmu: Path                  # the archive (written under resources/ with its file name)
    model: variables.Model     # its variable table

    @property
    def source(self) -> str:
        return f"resources/{Path(self.fmu).name}"


@dataclass(frozen=True)
class Connection:
    start_element: str
    start_connector: str       # an output of start_element
    end_element: str
    end_connector: str         # an input of end_element

    def __str__(self):
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


def _names(model: variables.Model, causality: str) -> list[str]:
    return [v.name for v in model.variables if v.causality == causality]


def connections_between(a: Component, b: Component) -> list[Connection]:
    """Every output of a that b has as an input, and every output of b that a has as an
    input, by name, in the tables' order."""
    found = []
    for source, sink in ((a, b), (b, a)):
        inputs = set(_names(sink.model, "input"))
        found += [Connection(source.name, n, sink.name, n) for n in _names(source.model, "output") if n in inputs]
    return found


def _value_text(value) -> tuple[str, str]:
    """(ssv type element, value attribute) of a parameter value."""
    if isinstance(value, bool):
        return "ssv:Boolean", "true" if value else "false"
    return "ssv:Real", repr(float(value))      # repr: the shortest text that reads back the same double


def _check(components, connections, parameters):
    by_name = {c.name: c for c in components}
    if len(by_name) != len(components):
        raise ValueError(f"component names repeat: {[c.name for c in components]}")
    for c in connections:
        for element, connector, causality in ((c.start_element, c.start_connector, "output"),
                                              (c.end_element, c.end_connector, "input")):
            if element not in by_name:
                raise ValueError(f"connection {c}: no component {element!r} (components: {sorted(by_name)})")
            if connector not in _names(by_name[element].model, causality):
                raise ValueError(f"connection {c}: {connector!r} is not an {causality} of {element}")
    for element, values in parameters.items():
        if element not in by_name:
            raise ValueError(f"parameters for {element!r}, which is not a component ({sorted(by_name)})")
        settable = {v.name for v in by_name[element].model.variables if v.causality in ("parameter", "input")
                    or v.slot == "state"}
        unknown = sorted(set(values) - settable)
        if unknown:
            raise ValueError(f"{element} has no parameters, inputs or states {unknown}")


def write(path, name: str, components: list[Component], connections: list[Connection],
          parameters: dict[str, dict], *, stop_time: float, start_time: float = 0.0,
          description: str = "", parameter_set: str = "parameters") -> Path:
    """The SSP package at path: the FMUs, and an SSD with one connector per input, output
    and parameter of each table, the connections, the parameter values ({component: {name:
    value}}: parameters, start values of inputs and states) and the default experiment."""
    _check(components, connections, parameters)
    root = ET.Element(_q("ssd:SystemStructureDescription"),
                      {"version": "1.0", "name": name, "generationTool": variables.GENERATION_TOOL})
    system = ET.SubElement(root, _q("ssd:System"), {"name": name, **({"description": description}
                                                                      if description else {})})
    elements = ET.SubElement(system, _q("ssd:Elements"))
    for c in components:
        el = ET.SubElement(elements, _q("ssd:Component"), {"name": c.name, "type": FMU_TYPE, "source": c.source})
        connectors = ET.SubElement(el, _q("ssd:Connectors"))
        for v in c.model.variables:
            if v.causality in KINDS:
                connector = ET.SubElement(connectors, _q("ssd:Connector"), {"name": v.name, "kind": v.causality})
                ET.SubElement(connector, _q("ssc:Boolean" if v.type == "Boolean" else "ssc:Real"))
        if parameters.get(c.name):
            binding = ET.SubElement(ET.SubElement(el, _q("ssd:ParameterBindings")), _q("ssd:ParameterBinding"))
            pset = ET.SubElement(ET.SubElement(binding, _q("ssd:ParameterValues")), _q("ssv:ParameterSet"),
                                 {"version": "1.0", "name": parameter_set})
            params = ET.SubElement(pset, _q("ssv:Parameters"))
            for pname, value in parameters[c.name].items():
                tag, text = _value_text(value)
                ET.SubElement(ET.SubElement(params, _q("ssv:Parameter"), {"name": pname}), _q(tag), {"value": text})
    links = ET.SubElement(system, _q("ssd:Connections"))
    for c in connections:
        ET.SubElement(links, _q("ssd:Connection"), {
            "startElement": c.start_element, "startConnector": c.start_connector,
            "endElement": c.end_element, "endConnector": c.end_connector})
    ET.SubElement(root, _q("ssd:DefaultExperiment"), {"startTime": repr(float(start_time)),
                                                      "stopTime": repr(float(stop_time))})
    ET.indent(root)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD, ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        written = {}
        for c in components:       # components of one FMU share its file
            if written.setdefault(c.source, Path(c.fmu).resolve()) != Path(c.fmu).resolve():
                raise ValueError(f"two FMUs would be {c.source}: {written[c.source]} and {c.fmu}")
            if c.source not in z.namelist():
                z.write(c.fmu, c.source)
    return path


@dataclass
class System:
    """An SSP package as a master runs it; `fmus` are extracted, valid while it is open."""
    name: str
    fmus: dict[str, Path]                        # component -> FMU file
    connections: list[Connection]
    parameters: dict[str, dict] = field(default_factory=dict)
    parameter_sets: tuple = ()                   # the names of the parameter sets bound
    start_time: float = 0.0
    stop_time: float | None = None
    _tmp: str | None = None

    def close(self):
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _value(parameter: ET.Element, where: str):
    for tag, parse in (("ssv:Real", float), ("ssv:Integer", int),
                       ("ssv:Boolean", lambda s: {"true": True, "1": True, "false": False, "0": False}[s])):
        typed = parameter.find(tag, NS)
        if typed is not None:
            return parse(typed.get("value"))
    raise ValueError(f"{where}: parameter {parameter.get('name')!r} is not Real, Integer or Boolean")


def read(path) -> System:
    """Open an SSP package (extracted to a temporary folder until System.close)."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not an SSP package (a zip with {SSD})")
    tmp = tempfile.mkdtemp(prefix="sr-ssp-")
    try:
        with zipfile.ZipFile(path) as z:
            z.extractall(tmp)
        ssd = Path(tmp, SSD)
        if not ssd.is_file():
            raise ValueError(f"{path} holds no {SSD}")
        try:
            root = ET.parse(ssd).getroot()
        except ET.ParseError as e:
            raise ValueError(f"{path}: {SSD} is not well-formed XML ({e})") from None
        if root.tag != _q("ssd:SystemStructureDescription") or root.get("version") != "1.0":
            raise ValueError(f"{path}: {SSD} is not an SSP 1.0 SystemStructureDescription")
        system = root.find("ssd:System", NS)
        elements = None if system is None else system.find("ssd:Elements", NS)
        if elements is None:
            raise ValueError(f"{path}: {SSD} has no ssd:System with ssd:Elements")
        fmus, parameters, sets = {}, {}, set()
        for el in elements.findall("ssd:Component", NS):
            if not el.get("source"):
                raise ValueError(f"{path}: component {el.get('name')!r} has no source attribute")
            fmu = Path(tmp, el.get("source"))
            if not fmu.is_file():
                raise ValueError(f"{path}: component {el.get('name')!r} has no FMU at {el.get('source')!r}")
            fmus[el.get("name")] = fmu
            for binding in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                if binding.get("source"):
                    raise ValueError(f"{path}: {el.get('name')}: parameter files (source=) are not read; "
                                     "inline ParameterValues are")
                for pset in binding.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
                    sets.add(pset.get("name"))
                    values = parameters.setdefault(el.get("name"), {})
                    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
                        values[p.get("name")] = _value(p, f"{path}: {el.get('name')}")
        connections = [Connection(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                                  c.get("endConnector"))
                       for c in system.findall("ssd:Connections/ssd:Connection", NS)]
        experiment = root.find("ssd:DefaultExperiment", NS)
        start = float(experiment.get("startTime", 0.0)) if experiment is not None else 0.0
        stop = experiment.get("stopTime") if experiment is not None else None
        return System(system.get("name"), fmus, connections, parameters, tuple(sorted(sets)), start,
                      None if stop is None else float(stop), tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
