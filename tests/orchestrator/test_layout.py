"""``orchestrator/`` is a generic SSP master: it names no arm2 instance, FMU model,
variable or source path. Everything arm2-specific lives in ``arm2/`` and reaches the
master only through its entry points (``orchestrator.products``, ``orchestrator.commands``).

The arm2 names are read at test time from ``ssp/arm2/SystemStructure.ssd`` and the
model descriptions of the built FMUs, so a variable added to an FMU is checked too.
Every ``orchestrator/**/*.py`` is tokenized; what is checked where:

* FMU model names and ``arm2`` (other than the package's namespace strings): anywhere,
  identifiers, strings, docstrings and comments;
* instance names and variable names: as whole string literals, as quoted names or
  code spans inside strings and comments (``'body'``, ````tilt````), and as qualified
  names (``body.tilt``, ``body.*``); variable names also as identifiers when they are
  distinctive (``tau_load``, ``K_M``). A plain English word in prose or a plain Python
  name ("the loop body", ``order``) is not a reference to arm2 and is not counted.
"""

from __future__ import annotations

import io
import re
import tokenize
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ORCHESTRATOR = REPO / "orchestrator"
SSD = REPO / "ssp" / "arm2" / "SystemStructure.ssd"
SSD_NS = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"

# The distribution's own namespace: the vendor annotation types, the master annotation's
# XML namespace and the distribution name ``arm2-cosim`` whose version a run record
# states. They name the package, not arm2's model.
NAMESPACE_STRINGS = ("org.arm2-cosim.summary", "org.arm2-cosim.master",
                     "https://arm2-cosim.org/SSP/master", "arm2-cosim")
# arm2 names that are also the master's own vocabulary, each with the reason.
GENERIC_NAMES = {
    "next_event_time": "the master's event protocol, documented in docs/orchestrator.md",
    "order": "a system's component order (orchestrator.system.System.order), a key of "
             "the exported container's configuration",
    "mode": "plotly's trace drawing mode (lines, markers) in the HTML reports",
}
SHORT = 1  # single-letter variable names (q, i, g, ...) are every program's loop names
# An identifier is checked when it is distinctive (an underscore, a digit or a capital:
# tau_load, q0, K_M); plain lowercase words (order, force, body) are ordinary Python
# names, checked only where they stand for a name (a string, a code span).
DISTINCTIVE = re.compile(r"[_0-9A-Z]")


@pytest.fixture(scope="module")
def arm2_names(fmu_dir: Path) -> dict[str, set[str]]:
    """Instances, FMU models and variables of arm2, from the SSD and the built FMUs."""
    from fmpy import read_model_description

    ssd = ET.parse(SSD).getroot()
    instances = {c.get("name") for c in ssd.iter(f"{SSD_NS}Component")}
    models = {Path(c.get("source")).stem for c in ssd.iter(f"{SSD_NS}Component")}
    variables = {c.get("name") for c in ssd.iter(f"{SSD_NS}Connector")}
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        description = read_model_description(str(fmu))
        models.add(description.coSimulation.modelIdentifier)
        variables |= {v.name for v in description.modelVariables}
    return {"instances": instances, "models": models, "variables": variables}


def _tokens(path: Path) -> list[tokenize.TokenInfo]:
    return list(tokenize.generate_tokens(io.StringIO(path.read_text()).readline))


def _without_namespaces(text: str) -> str:
    for allowed in NAMESPACE_STRINGS:
        text = text.replace(allowed, "")
    return text


def _literal(token: str) -> str:
    """A string token's text without its prefix and quotes."""
    return re.sub(r"^[rbfuRBFU]*('''|\"\"\"|'|\")", "", token).rstrip("'\"")


def layout_violations(path: Path, names: dict[str, set[str]]) -> list[str]:
    """Every token of ``path`` that mentions an arm2 name (see the module docstring),
    one line each."""
    models = sorted(names["models"] | {"JointMotor"}, key=len, reverse=True)
    any_where = re.compile(r"ssp/arm2|\barm2|\b(" + "|".join(map(re.escape, models)) + ")")
    referenced = {n for n in names["instances"] | names["variables"]
                  if len(n) > SHORT and n not in GENERIC_NAMES}
    qualified = re.compile(r"(?<![\w.])(" + "|".join(map(re.escape, sorted(
        names["instances"]))) + r")\.[\w*]")
    quoted = re.compile(r"[`'\"](" + "|".join(map(re.escape, sorted(
        referenced, key=len, reverse=True))) + r")[`'\"]")
    found = []
    for token in _tokens(path):
        text = _without_namespaces(token.string)
        hits = [m.group(0) for m in any_where.finditer(text)]
        if (token.type == tokenize.NAME and token.string in referenced
                and DISTINCTIVE.search(token.string)):
            hits.append(token.string)
        if token.type in (tokenize.STRING, tokenize.COMMENT):
            if token.type == tokenize.STRING and _literal(text) in referenced:
                hits.append(_literal(text))
            hits += [m.group(0) for pattern in (qualified, quoted)
                     for m in pattern.finditer(text)]
        if hits:
            found.append(f"{path.name}:{token.start[0]}: {', '.join(dict.fromkeys(hits))}")
    return found


def test_the_arm2_names_are_read_from_the_system_and_its_fmus(arm2_names) -> None:
    assert arm2_names["instances"] == {"planner", "rotation", "stretch", "lateral",
                                       "vertical", "body"}
    assert {"JointMotorRevolute", "JointMotorPrismatic", "QuinticPlanner",
            "BodyTilt"} <= arm2_names["models"]
    # from the model descriptions (not connectors of the SSD only)
    assert {"tau_load", "U_applied", "slope_deg", "via_times", "K_body"} <= \
        arm2_names["variables"]
    assert set(GENERIC_NAMES) <= arm2_names["instances"] | arm2_names["variables"]


@pytest.mark.parametrize("path", sorted(ORCHESTRATOR.rglob("*.py")),
                         ids=lambda p: str(p.relative_to(ORCHESTRATOR)))
def test_the_orchestrator_names_nothing_of_arm2(path: Path, arm2_names) -> None:
    found = layout_violations(path, arm2_names)
    assert not found, "\n".join(found)


@pytest.mark.parametrize("code, caught", [
    ('x = "body.tilt"\n', True),                    # a qualified variable
    ('PATTERN = "body.*"\n', True),                 # a pattern over an instance
    ('"""Columns such as ``rotation.q``."""\n', True),
    ('HELP = "e.g. --set planner.order=3"\n', True),
    ("def f(tau_load): pass\n", True),              # a variable as an identifier
    ("x = summary.U_applied\n", True),
    ('NAME = "planner"\n', True),                   # an instance as a string
    ('KEY = "slope_deg"\n', True),                  # a variable as a string
    ("# see 'stretch' here\n", True),               # quoted in a comment
    ('"""The ``K_body`` parameter."""\n', True),    # a code span
    ('SOURCES = "ssp/arm2"\n', True),               # the path
    ('PREFIX = "arm2_"\n', True),
    ("from x import QuinticPlanner\n", True),
    ('FMU = "JointMotorSomething.fmu"\n', True),
    ('"""The body of the loop, a vertical bar, a lateral move."""\n', False),  # prose
    ('TOOL = "org.arm2-cosim.summary"\n', False),    # the namespace
    ('PACKAGES = {"orchestrate": "arm2-cosim"}\n', False),
    ("for q in range(3): order = force = body = q\n", False),  # ordinary names
    ('EVENT = "next_event_time"\n', False),
    ('"""Columns such as ``integrator.x``."""\n', False),  # a generic example
])
def test_the_layout_check_catches_what_it_should(tmp_path: Path, arm2_names, code: str,
                                                 caught: bool) -> None:
    path = tmp_path / "sample.py"
    path.write_text(code)
    found = layout_violations(path, arm2_names)
    assert len(found) == int(caught), found
