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
from orchestrator.run import RunSettings, check

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def arm2_rows(arm2_ssp: Path) -> list[VariableInfo]:
    return variables(check(arm2_ssp, RunSettings(), initialize=False))


def by_name(rows: list[VariableInfo]) -> dict[str, VariableInfo]:
    return {row.name: row for row in rows}


def test_every_variable_of_every_component_is_listed(arm2_ssp: Path,
                                                     arm2_rows: list[VariableInfo]) -> None:
    system = check(arm2_ssp, RunSettings(), initialize=False)
    expected = [f"{c}.{v.name}" for c in system.order
                for v in system.components[c].model.modelVariables]
    assert [row.name for row in arm2_rows] == expected


def test_values_units_ranges_and_origins(arm2_rows: list[VariableInfo]) -> None:
    rows = by_name(arm2_rows)
    order = rows["planner.order"]
    assert (order.causality, order.type, order.value, order.range) == (
        "parameter", "Integer", "5", "[3, 5]")
    assert order.origin.startswith("arm2.ssp:parameters/table1.ssv:")
    u_max = rows["rotation.U_max"]
    assert (u_max.value, u_max.unit, u_max.range) == ("24.0", "V", "[0, inf]")
    assert u_max.description == "Drive voltage limit"
    assert rows["rotation.q_ref"].origin == "connected from planner.rotation.q"
    profile = rows["planner.profile"]
    assert (profile.value, profile.origin) == ("0", "FMU start value")
    assert rows["planner.shortest"].value == "false"  # a Boolean as the SSV writes it


def test_a_set_value_is_shown_with_its_origin(arm2_ssp: Path) -> None:
    settings = RunSettings(overrides=(("rotation.U_max", "20"),))
    row = by_name(variables(check(arm2_ssp, settings, initialize=False)))["rotation.U_max"]
    assert (row.value, row.origin) == ("20.0", "--set rotation.U_max=20")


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


def test_the_command_prints_components_then_variables(arm2_ssp: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert cli.main(["info", str(arm2_ssp), "*.U_max", "--causality", "parameter"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{arm2_ssp}: 6 components, 49 connections, 92 parameter values"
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


def test_a_reader_that_stops_early_is_no_error(arm2_ssp: Path) -> None:
    """``orchestrate info ... | head -1``: exit 141 (SIGPIPE's), nothing on stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "info", str(arm2_ssp)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline()
    proc.stdout.close()
    assert proc.wait(timeout=120) == 141
    assert proc.stderr is not None and proc.stderr.read() == b""
