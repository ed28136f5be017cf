"""modelDescription.xml of a BEAR building FMU (FMI 2.0 co-simulation), written from its layout.

Every runtime ships `model_description`'s document (the c runtime's names its C sources in SourceFiles).
pythonfmu's FmuBuilder writes its own, which lacks units, bounds, declared types, a DefaultExperiment and the
ModelStructure's dependencies and InitialUnknowns; `check_generated` first confirms it declares exactly the
layout's variables, then the builder replaces it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from xml.dom import minidom
from xml.etree.ElementTree import Element, SubElement, fromstring, tostring

from .runtime.layout import UNITS, Layout, Variable

LOG_CATEGORIES = {
    "logStatusWarning": "Messages with status fmi2Warning",
    "logStatusDiscard": "Messages with status fmi2Discard (a step not made, and why)",
    "logStatusError": "Messages with status fmi2Error (bad inputs, parameters or calls)",
    "logAll": "All messages",
}
ENUM_TYPE = "Physics"
GENERATED_TYPE = {"Enumeration": "Integer"}  # pythonfmu has no Enumeration: it declares an Integer


@dataclass(frozen=True)
class Header:
    """The FMU's identity and default experiment (times in s)."""

    model_name: str
    model_identifier: str
    guid: str
    description: str
    generation_tool: str
    stop_time: float
    step_size: float


def _number(value: float | int | bool) -> str:
    """A start/min/max value as FMI writes it (Reals with 17 significant digits: exact round trip)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def _variable(v: Variable) -> Element:
    """One ScalarVariable element."""
    attrs = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
             "causality": v.causality, "variability": v.variability}
    if v.causality == "parameter":
        attrs["initial"] = "exact"
    el = Element("ScalarVariable", attrs)
    typed: dict[str, str] = {}
    if v.type == "Enumeration":
        typed["declaredType"] = ENUM_TYPE
    if v.unit is not None:
        typed["unit"] = v.unit
    for key, bound in (("min", v.min), ("max", v.max)):
        if bound is not None and v.type != "Boolean":
            typed[key] = _number(bound)
    if v.start is not None:
        typed["start"] = _number(v.start)
    SubElement(el, v.type, typed)
    return el


def _unknowns(parent: Element, variables: list[Variable], layout: Layout, initial: bool) -> None:
    """Unknown entries of the outputs with their dependencies (1-based variable indices, ascending)."""
    for v in variables:
        deps = v.initially_depends_on if initial else v.depends_on
        SubElement(parent, "Unknown", {"index": str(v.vr + 1),
                                       "dependencies": " ".join(str(layout.index[d] + 1) for d in deps)})


def model_description(layout: Layout, header: Header, physics_names: list[str],
                      source_files: Sequence[str] = ()) -> bytes:
    """The XML document, UTF-8; source_files: the C files in the FMU's sources/ a build compiles (none: no
    SourceFiles element)."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": header.model_name, "guid": header.guid,
        "description": header.description, "generationTool": header.generation_tool,
        "variableNamingConvention": "structured",
    })
    cosim = SubElement(root, "CoSimulation", {
        "modelIdentifier": header.model_identifier, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false",
    })
    if source_files:
        files = SubElement(cosim, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", {"name": name})
    units = SubElement(root, "UnitDefinitions")
    for name, base in UNITS.items():
        unit = SubElement(units, "Unit", {"name": name})
        SubElement(unit, "BaseUnit", {k: _number(v) for k, v in base.items()})
    types = SubElement(root, "TypeDefinitions")
    enum = SubElement(SubElement(types, "SimpleType", {"name": ENUM_TYPE}), "Enumeration")
    for k, name in enumerate(physics_names, start=1):
        SubElement(enum, "Item", {"name": name, "value": str(k)})
    categories = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        SubElement(categories, "Category", {"name": name, "description": text})
    SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": _number(header.stop_time),
                                           "stepSize": _number(header.step_size)})
    variables = SubElement(root, "ModelVariables")
    for v in layout.variables:
        variables.append(_variable(v))
    structure = SubElement(root, "ModelStructure")
    outputs = [v for v in layout.variables if v.causality == "output"]
    _unknowns(SubElement(structure, "Outputs"), outputs, layout, initial=False)
    _unknowns(SubElement(structure, "InitialUnknowns"), outputs, layout, initial=True)
    return minidom.parseString(tostring(root, encoding="unicode")).toprettyxml(indent="  ", encoding="UTF-8")


def _same_start(text: str | None, v: Variable) -> bool:
    """Whether a generated start attribute is v's start value (Reals to the 16 digits pythonfmu writes)."""
    if text is None or v.start is None:
        return text is None and v.start is None
    if isinstance(v.start, bool):
        return text == ("true" if v.start else "false")
    if v.type == "Real":
        return math.isclose(float(text), v.start, rel_tol=1e-15)
    return int(text) == v.start


def check_generated(generated: bytes, layout: Layout) -> None:
    """ValueError unless a generated modelDescription.xml declares the layout's variables, in order.

    Compared per ScalarVariable: name, value reference, causality, variability, type and start value.
    """
    found = fromstring(generated).findall("ModelVariables/ScalarVariable")
    problems = [] if len(found) == len(layout.variables) else [
        f"{len(found)} variables instead of {len(layout.variables)}"]
    for el, v in zip(found, layout.variables):
        typed = el[0] if len(el) else Element("none")
        got = (el.get("name"), el.get("valueReference"), el.get("causality"), el.get("variability"), typed.tag)
        expected = (v.name, str(v.vr), v.causality, v.variability, GENERATED_TYPE.get(v.type, v.type))
        if got != expected:
            problems.append(f"{got} instead of {expected}")
        elif not _same_start(typed.get("start"), v):
            problems.append(f"{v.name} starts at {typed.get('start')} instead of {v.start}")
    if problems:
        raise ValueError("the generated model description does not match the layout: " + "; ".join(problems[:5]))
