"""``orchestrate info``: every component and variable of a system, the value a run starts
from and where it comes from, selected by pattern and causality."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator import cli
from orchestrator.errors import UsageError
from orchestrator.info import VariableInfo, select, table, variables
from orchestrator.run import check
from orchestrator.settings import RunSettings


@pytest.fixture(scope="module")
def arm2_rows(arm2_ssp: Path) -> list[VariableInfo]:
    return variables(check(arm2_ssp, RunSettings(), initialize=False))


def by_name(rows: list[VariableInfo]) -> dict[str, VariableInfo]:
    return {row.name: row for row in rows}


@pytest.mark.integration
def test_every_variable_of_every_component_is_listed(arm2_ssp: Path,
                                                     arm2_rows: list[VariableInfo]) -> None:
    system = check(arm2_ssp, RunSettings(), initialize=False)
    expected = [f"{c}.{v.name}" for c in system.order
                for v in system.components[c].model.modelVariables]
    assert [row.name for row in arm2_rows] == expected


@pytest.mark.integration
def test_values_units_ranges_and_origins(arm2_rows: list[VariableInfo]) -> None:
    rows = by_name(arm2_rows)
    order = rows["planner.order"]
    assert (order.causality, order.type, order.value, order.range) == (
        "parameter", "Integer", "5", "{3, 5}")  # the values the FMU accepts
    assert order.origin.startswith("arm2.ssp:parameters/table1.ssv:")
    u_max = rows["rotation.U_max"]
    assert (u_max.value, u_max.unit, u_max.range) == ("24.0", "V", "[0, inf]")
    assert u_max.description == "Drive voltage limit"
    assert rows["rotation.q_ref"].origin == "connected from planner.rotation.q"
    profile = rows["planner.profile"]
    assert (profile.value, profile.origin) == ("0", "FMU start value")
    assert rows["planner.shortest"].value == "false"  # a Boolean as the SSV writes it


@pytest.mark.integration
def test_a_set_value_is_shown_with_its_origin(arm2_ssp: Path) -> None:
    settings = RunSettings(overrides=(("rotation.U_max", "20"),))
    row = by_name(variables(check(arm2_ssp, settings, initialize=False)))["rotation.U_max"]
    assert (row.value, row.origin) == ("20.0", "--set rotation.U_max=20")


@pytest.mark.integration
def test_patterns_and_causalities_select(arm2_rows: list[VariableInfo]) -> None:
    chosen = select(arm2_rows, ["*.U_max"])
    assert [r.name for r in chosen] == ["rotation.U_max", "stretch.U_max", "lateral.U_max",
                                        "vertical.U_max"]
    inputs = select(arm2_rows, ["rotation.*"], ["input"])
    assert inputs and all(r.causality == "input" and r.name.startswith("rotation.")
                          for r in inputs)
    assert len(select(arm2_rows, ["rotation.U_max", "planner.order"])) == 2
    assert select(arm2_rows) == arm2_rows
    with pytest.raises(UsageError) as caught:
        select(arm2_rows, ["rotation.UU_max"])
    assert str(caught.value) == ("info: 'rotation.UU_max' matches no variable of the system "
                                 "(did you mean 'rotation.U_max'?)")
    with pytest.raises(UsageError, match=r"^info: 'nothing\.\*' matches no variable of the "
                                         r"system$"):
        select(arm2_rows, ["nothing.*"])
    with pytest.raises(UsageError, match="--causality state: not an FMI 2.0 causality"):
        select(arm2_rows, causalities=["state"])


def test_the_table_aligns_and_cuts_long_values() -> None:
    rows = [VariableInfo("a.x", "parameter", "fixed", "Real", "1.5", "m", "[0, 2]",
                         "FMU start value", "a length"),
            VariableInfo("a.text", "parameter", "fixed", "String", "0 1 2 3 4 5 6 7 8 9 10 11",
                         "", "", "x.ssv:3", "")]
    lines = table(rows)
    assert lines[0].split() == ["variable", "causality", "type", "value", "unit", "range",
                                "origin", "description"]
    assert lines[1].index("1.5") == lines[0].index("value") == lines[2].index("0 1 2")
    assert "0 1 2 3 4 5 6 7 8 9 10 …" in lines[2] and lines[1].endswith("a length")


@pytest.mark.integration
def test_the_command_prints_components_then_variables(arm2_ssp: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert cli.main(["info", str(arm2_ssp), "*.U_max", "--causality", "parameter"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{arm2_ssp}: 6 components, 57 connections, 105 parameter values"
    assert out[1].startswith("  planner: QuinticPlanner.fmu (QuinticPlanner, FMI 2.0 "
                             "co-simulation, ")
    assert out[8].split()[:3] == ["variable", "causality", "type"]
    assert [line.split()[0] for line in out[9:]] == ["rotation.U_max", "stretch.U_max",
                                                     "lateral.U_max", "vertical.U_max"]
    assert cli.main(["info", str(arm2_ssp), "rotation.U_max", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["variables"][0]["name"] == "rotation.U_max"
    assert len(document["components"]) == 6
    assert cli.main(["info", str(arm2_ssp), "rotation.UU"]) == 2
    assert "did you mean 'rotation.U'?" in capsys.readouterr().err
    assert cli.main(["info", str(arm2_ssp), "--set", "rotaton.U_max=1"]) == 2
    assert "did you mean 'rotation.U_max'?" in capsys.readouterr().err


@pytest.mark.integration
def test_a_reader_that_stops_early_is_no_error(arm2_ssp: Path) -> None:
    """``orchestrate info ... | head -1``: exit 141 (SIGPIPE's), nothing on stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "info", str(arm2_ssp)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline()
    proc.stdout.close()
    assert proc.wait(timeout=120) == 141
    assert proc.stderr is not None and proc.stderr.read() == b""


# -- the same in-process on a stand-in system (no FMU: the helpers alone) -------------

def _fake_system() -> object:
    from types import SimpleNamespace as NS

    declared = NS(unit="N.m", min=-5.0, max=None)
    model_vars = [
        NS(name="k", causality="parameter", variability="fixed", type="Real", start=2.0,
           unit=None, min=None, max=None, description="gain", declaredType=declared),
        NS(name="u", causality="input", variability="continuous", type="Real", start=0.0,
           unit="m", min=0.0, max=1.0, description=None, declaredType=None),
        NS(name="y", causality="output", variability="continuous", type="Real", start=None,
           unit=None, min=None, max=3.0, description="out", declaredType=None),
        NS(name="on", causality="parameter", variability="fixed", type="Boolean",
           start=True, unit=None, min=None, max=None, description="", declaredType=None),
        NS(name="big", causality="parameter", variability="fixed", type="Real",
           start=float("inf"), unit=None, min=None, max=None, description="",
           declaredType=None)]
    comp = NS(model=NS(modelVariables=model_vars, modelName="M", fmiVersion="2.0",
                       description="a model"), fmu=Path("/x/M.fmu"))
    assignment = NS(component="g", variable="on", value=False, origin="x.ssv:4")
    connection = NS(source="s", source_var="out", target="g", target_var="u")
    return NS(order=["g"], components={"g": comp}, assignments=[assignment],
              connections=[connection])


def test_the_rows_of_a_stand_in_system() -> None:
    rows = by_name(variables(_fake_system()))
    assert rows["g.k"] == VariableInfo("g.k", "parameter", "fixed", "Real", "2.0", "N.m",
                                       "[-5.0, inf]", "FMU start value", "gain")
    assert rows["g.u"] == VariableInfo("g.u", "input", "continuous", "Real", "0.0", "m",
                                       "[0.0, 1.0]", "connected from s.out", "")
    assert rows["g.y"] == VariableInfo("g.y", "output", "continuous", "Real", "", "",
                                       "[-inf, 3.0]", "", "out")
    assert (rows["g.on"].value, rows["g.on"].origin) == ("false", "x.ssv:4")
    assert rows["g.big"].value == "inf" and rows["g.big"].range == ""
    on = _fake_system().components["g"].model.modelVariables[3]
    on.start = True
    assert by_name(variables(_fake_system()))["g.on"].value == "false"  # the binding wins
    from types import SimpleNamespace as NS

    from orchestrator.info import _range, _text

    assert (_text(True), _text(False), _text(None), _text(float("-inf"))) == (
        "true", "false", "", "-inf")
    assert _range(NS(min=None, max=None), NS(min=None, max=7)) == "[-inf, 7]"
    assert _range(NS(min=1, max=None), None) == "[1, inf]"


def test_the_components_line_and_json(capsys: pytest.CaptureFixture[str]) -> None:
    from orchestrator.info import as_json, components_text

    system = _fake_system()
    assert components_text(system) == ["g: M.fmu (M, FMI 2.0 co-simulation, 5 variables; "
                                       "a model)"]
    document = json.loads(as_json("sys.ssp", system, variables(system)[:1]))
    assert document == {"system": "sys.ssp", "components": components_text(system),
                        "variables": [{"name": "g.k", "causality": "parameter",
                                       "variability": "fixed", "type": "Real",
                                       "value": "2.0", "unit": "N.m",
                                       "range": "[-5.0, inf]", "origin": "FMU start value",
                                       "description": "gain"}]}


def test_select_on_a_stand_in_system() -> None:
    rows = variables(_fake_system())
    assert [r.name for r in select(rows, ["g.?"])] == ["g.k", "g.u", "g.y"]
    assert [r.name for r in select(rows, causalities=["input", "output"])] == ["g.u", "g.y"]
    assert [r.name for r in select(rows, ["g.*"], ["parameter"])] == ["g.k", "g.on", "g.big"]
    with pytest.raises(UsageError) as caught:
        select(rows, ["g.bigg"])
    assert str(caught.value).endswith("(did you mean 'g.big'?)")
    with pytest.raises(UsageError) as caught:
        select(rows, ["g.zz*"])
    assert str(caught.value) == "info: 'g.zz*' matches no variable of the system"
    with pytest.raises(UsageError) as caught:  # a pattern is no typo: no suggestion
        select(rows, ["g.big?"])
    assert str(caught.value) == "info: 'g.big?' matches no variable of the system"
    with pytest.raises(UsageError) as caught:
        select(rows, causalities=["state"])
    assert str(caught.value) == ("--causality state: not an FMI 2.0 causality (one of "
                                 "parameter, calculatedParameter, input, output, local, "
                                 "independent)")
    header = table(rows)[0]
    assert header.startswith("variable  causality  type  ") and "variability" not in header
