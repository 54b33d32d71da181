"""Every FMU refuses what FMI 2.0 forbids a host to call: no fmi2Get<Type> in the state
"instantiated" (before fmi2EnterInitializationMode). The answer would be values of no
computed state (zeros), so a host's ordering bug would pass silently. pythonfmu 0.7.0
returns fmi2Fatal for the refusal (any Python exception is fatal there)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.fmu_harness import BUILT

REPO = Path(__file__).resolve().parents[3]

_PROBE = """
import gc, json, sys
sys.path.insert(0, sys.argv[1])
from tests.support.fmu_harness import open_slaves
report = {}
with open_slaves(__import__("pathlib").Path(sys.argv[2])) as (slave,):
    slave.fmu.instantiate(callbacks=slave._callbacks, loggingOn=True)
    for kind in ("Real", "Integer", "Boolean", "String"):
        names = [v.name for v in slave.md.modelVariables if v.type == kind]
        if not names:
            continue
        try:
            slave.get(names[0])
            report[kind] = "answered"
        except Exception as err:
            report[kind] = str(err)
    report["messages"] = [m for m in slave.messages if "before fmi2Enter" in m[2]]
with open_slaves(__import__("pathlib").Path(sys.argv[2])) as (slave,):
    slave.fmu.instantiate(callbacks=slave._callbacks, loggingOn=True)
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    report["in_initialization"] = [slave.get(v.name) is not None for v in slave.outputs]
    slave.fmu.exitInitializationMode()
    report["after"] = len(slave.read_outputs())
gc.collect()
print(json.dumps(report))
"""


@pytest.mark.integration
@pytest.mark.parametrize("name", BUILT)
def test_a_get_before_initialization_is_refused(fmu_dir: Path, name: str) -> None:
    result = subprocess.run([sys.executable, "-c", _PROBE, str(REPO),
                             str(fmu_dir / f"{name}.fmu")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    kinds = [k for k in ("Real", "Integer", "Boolean", "String") if k in report]
    assert "Real" in kinds
    for kind in kinds:
        assert report[kind] == f"fmi2Get{kind} failed with status 4 (fatal)."
    statuses_and_texts = [(status, text) for status, _, text in report["messages"]]
    assert [text.split(":")[0] for _, text in statuses_and_texts] == [
        f"fmi2Get{kind} before fmi2EnterInitializationMode" for kind in kinds]
    assert {status for status, _ in statuses_and_texts} == {3}  # logged as fmi2Error
    # allowed from initialization mode on (FMI 2.0 state "initializationMode")
    assert all(report["in_initialization"]) and report["after"] > 0


def test_the_slave_class_refuses_until_initialization_mode(slave_modules: None) -> None:
    from conforming_slave import FmiOrderError
    from JointMotorRevolute import JointMotorRevolute

    slave = JointMotorRevolute(instance_name="order", resources=None)
    real = slave.vars[next(vr for vr, var in slave.vars.items()
                           if type(var).__name__ == "Real")].value_reference
    integer = next(vr for vr, var in slave.vars.items() if type(var).__name__ == "Integer")
    boolean = next(vr for vr, var in slave.vars.items() if type(var).__name__ == "Boolean")
    calls = [("fmi2GetReal", slave.get_real, real),
             ("fmi2GetInteger", slave.get_integer, integer),
             ("fmi2GetBoolean", slave.get_boolean, boolean)]
    for call, get, vr in calls:
        with pytest.raises(FmiOrderError, match=f"^order: {call} before initialization$"):
            get([vr])
        assert slave.log_queue[-1].msg.startswith(f"{call} before "
                                                  "fmi2EnterInitializationMode: FMI 2.0")
    slave.to_xml()  # the build reads start values this way: allowed, and no change
    with pytest.raises(FmiOrderError):
        slave.get_real([real])
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    for _, get, vr in calls:
        assert len(get([vr])) == 1


def test_the_planner_string_getter_refuses_too(slave_modules: None) -> None:
    from conforming_slave import FmiOrderError
    from QuinticPlanner import QuinticPlanner

    slave = QuinticPlanner(instance_name="planner", resources=None)
    text = next(vr for vr, var in slave.vars.items() if type(var).__name__ == "String")
    with pytest.raises(FmiOrderError, match="fmi2GetString before initialization"):
        slave.get_string([text])
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    assert isinstance(slave.get_string([text])[0], str)


def test_an_override_of_enter_initialization_mode_need_not_call_the_base(
        slave_modules: None) -> None:
    """The test FMUs (CoHazard) override it without super(): the state still changes."""
    from JointMotorRevolute import JointMotorRevolute

    entered: list[bool] = []

    class Overriding(JointMotorRevolute):
        def enter_initialization_mode(self) -> None:
            entered.append(True)

    slave = Overriding(instance_name="override", resources=None)
    real = next(vr for vr, var in slave.vars.items() if type(var).__name__ == "Real")
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    assert entered == [True] and len(slave.get_real([real])) == 1
