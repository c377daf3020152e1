"""Generation of the FMI 2.0 co-simulation ``modelDescription.xml`` of a built-in model.

The variable order is the value-reference order of ``src/model.h``; ModelStructure indices are the
1-based positions in ModelVariables (FMI 2.0). The outputs (the states) have no direct feed-through
from the inputs (``dependencies=""``) and at initialisation depend only on their initial-state
parameter. The GUID is a name-based UUID (uuid5) of the XML text and the C sources, so it changes
whenever either does and is identical across rebuilds.
"""

from __future__ import annotations

import uuid

from plant_fmu.models import DEFAULT_MAX_STEP, ModelSpec

_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;", "\n": "&#10;", "\r": "&#13;", "\t": "&#9;"}


def quoteattr(value: str) -> str:
    """``value`` as a quoted XML attribute, as :func:`xml.sax.saxutils.quoteattr` writes it (not
    imported: that module pulls in urllib.request, http and ssl, ~9 MB and ~90 ms in every agent)."""
    text = "".join(_ENTITIES.get(c, c) for c in value)
    if '"' not in text:
        return f'"{text}"'
    if "'" not in text:
        return f"'{text}'"
    return '"' + text.replace('"', "&quot;") + '"'


_GUID_NAMESPACE = uuid.UUID("5b0f5a48-8d7c-4d7e-9f1e-2f6a3c0b7e11")
GENERATION_TOOL = "swarm plant_fmu"


def _scalar(name: str, vr: int, causality: str, variability: str, description: str, real: str) -> str:
    return (
        f'    <ScalarVariable name={quoteattr(name)} valueReference="{vr}" causality="{causality}"'
        f' variability="{variability}" description={quoteattr(description)}>\n'
        f"      <Real{real}/>\n"
        f"    </ScalarVariable>\n"
    )


def render(spec: ModelSpec, guid: str) -> str:
    """The modelDescription.xml text of ``spec`` with the given GUID."""
    nx, nw = len(spec.states), len(spec.inputs)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{spec.identifier}" guid="{guid}"'
        f' description={quoteattr(spec.description)} generationTool="{GENERATION_TOOL}"'
        ' variableNamingConvention="flat" numberOfEventIndicators="0">\n',
        f'  <CoSimulation modelIdentifier="{spec.identifier}" canHandleVariableCommunicationStepSize="true"'
        ' canInterpolateInputs="false" maxOutputDerivativeOrder="0"/>\n',
        "  <LogCategories>\n",
        '    <Category name="logEvents" description="life-cycle information (only with logging on)"/>\n',
        '    <Category name="logStatusError" description="errors (always logged)"/>\n',
        "  </LogCategories>\n",
        '  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>\n',
        "  <ModelVariables>\n",
    ]
    vr = 0
    for var in spec.states:
        out.append(_scalar(var.name, vr, "output", "continuous", var.description, ""))
        vr += 1
    for var in spec.inputs:
        out.append(_scalar(var.name, vr, "input", "continuous", var.description, ' start="0"'))
        vr += 1
    for var in spec.initial_states:
        out.append(_scalar(var.name, vr, "parameter", "fixed", var.description, ' start="0"'))
        vr += 1
    max_step = spec.parameters[-1]
    start = f' start="{DEFAULT_MAX_STEP!r}"'
    out.append(_scalar(max_step.name, vr, "parameter", "fixed", max_step.description, start))
    out.append("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n")
    for i in range(nx):
        out.append(f'      <Unknown index="{i + 1}" dependencies=""/>\n')
    out.append("    </Outputs>\n    <InitialUnknowns>\n")
    for i in range(nx):
        out.append(f'      <Unknown index="{i + 1}" dependencies="{nx + nw + i + 1}"/>\n')
    out.append("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n")
    return "".join(out)


def guid_for(spec: ModelSpec, source_digest: str) -> str:
    """Deterministic GUID ``{uuid5}`` of the model description (without GUID) and the sources' digest."""
    return "{" + str(uuid.uuid5(_GUID_NAMESPACE, render(spec, "") + source_digest)) + "}"
