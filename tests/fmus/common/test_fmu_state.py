"""Real FMU state for every built FMU: get/set/serialize restore every internal variable.

pythonfmu's own state functions save only the declared variables; after a restore the
models' internal states (drive integrators and currents, body roll, ...) were those of
the later time. Measured before the base class saved every attribute (fmpy FMU2Slave,
300 steps of 1 ms, state taken, 200 more steps, restore, the same 200 steps again;
inputs of ``fmu_harness.Slave.excite``): largest output difference 48.0 (JointMotor,
the clipped voltage swinging between the limits) and 1.14 (BodyTilt); after: 0.0.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from tests.support.fmu_harness import BUILT, open_slaves

pytestmark = pytest.mark.integration

BEFORE, AFTER = 250, 150  # steps of 1 ms before the state is taken, and after it


def _changing(rows: list[list]) -> bool:
    """True if some output takes more than one value over ``rows``."""
    return any(len({row[i] for row in rows}) > 1 for i in range(len(rows[0])))


@pytest.mark.parametrize("name", BUILT)
def test_state_functions_are_declared_and_fmu_is_valid(fmu_dir: Path, name: str) -> None:
    fmu = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(fmu))
    assert md.coSimulation.canGetAndSetFMUstate is True
    assert md.coSimulation.canSerializeFMUstate is True
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("name", BUILT)
def test_restore_and_repeat_is_bit_identical(fmu_dir: Path, name: str) -> None:
    with open_slaves(fmu_dir / f"{name}.fmu") as (slave,):
        slave.start()
        slave.run(0, BEFORE)
        state = slave.fmu.getFMUstate()
        first = slave.run(BEFORE, AFTER)
        assert _changing(first), "the outputs must move, else a restore is not tested"
        slave.fmu.setFMUstate(state)
        assert slave.run(BEFORE, AFTER) == first
        # The same state again (a snapshot is not consumed by a restore).
        slave.fmu.setFMUstate(state)
        assert slave.run(BEFORE, AFTER) == first
        slave.fmu.freeFMUstate(state)


@pytest.mark.parametrize("name", BUILT)
def test_two_states_restore_independently(fmu_dir: Path, name: str) -> None:
    with open_slaves(fmu_dir / f"{name}.fmu") as (slave,):
        slave.start()
        slave.run(0, BEFORE)
        early = slave.fmu.getFMUstate()
        from_early = slave.run(BEFORE, AFTER)
        late = slave.fmu.getFMUstate()
        from_late = slave.run(BEFORE + AFTER, AFTER)
        slave.fmu.setFMUstate(early)
        assert slave.run(BEFORE, AFTER) == from_early
        slave.fmu.setFMUstate(late)
        slave.fmu.freeFMUstate(early)  # freeing one leaves the other intact
        assert slave.run(BEFORE + AFTER, AFTER) == from_late
        slave.fmu.freeFMUstate(late)


@pytest.mark.parametrize("name", BUILT)
def test_restore_undoes_later_input_changes(fmu_dir: Path, name: str) -> None:
    with open_slaves(fmu_dir / f"{name}.fmu") as (slave,):
        slave.start()
        slave.run(0, BEFORE)
        slave.excite(BEFORE)
        inputs = [slave.get(v.name) for v in slave.real_inputs]
        state = slave.fmu.getFMUstate()
        first = slave.run(BEFORE, AFTER)
        # Inputs far off their normal values, stepped with them, then the restore.
        for var in slave.real_inputs:
            slave.set(var.name, 3.0 * float(var.start or 0.0) + 0.7)
        for k in range(BEFORE, BEFORE + 20):
            slave.fmu.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        slave.fmu.setFMUstate(state)
        # The state holds the inputs too (FMI: all variable values).
        assert [slave.get(v.name) for v in slave.real_inputs] == inputs
        assert slave.run(BEFORE, AFTER) == first


@pytest.mark.parametrize("name", BUILT)
def test_serialized_state_restores_here_and_in_a_fresh_instance(fmu_dir: Path,
                                                                name: str) -> None:
    with open_slaves(fmu_dir / f"{name}.fmu", count=2) as (slave, fresh):
        slave.start()
        slave.run(0, BEFORE)
        state = slave.fmu.getFMUstate()
        blob = bytes(slave.fmu.serializeFMUstate(state))
        assert bytes(slave.fmu.serializeFMUstate(state)) == blob  # deterministic
        slave.fmu.freeFMUstate(state)
        first = slave.run(BEFORE, AFTER)

        back = slave.fmu.deSerializeFMUstate(blob)
        slave.fmu.setFMUstate(back)
        assert slave.run(BEFORE, AFTER) == first
        slave.fmu.freeFMUstate(back)

        fresh.start()  # initialized with its defaults, never stepped
        copy = fresh.fmu.deSerializeFMUstate(blob)
        fresh.fmu.setFMUstate(copy)
        fresh.fmu.freeFMUstate(copy)
        assert fresh.run(BEFORE, AFTER) == first


# Each case runs in its own process: a refused state is reported as fmi2Fatal, after
# which pythonfmu 0.7.0 releases the instance's Python objects twice (the base class
# compensates); a regression there would crash the test process rather than fail.
_REFUSE = """
import gc, json, sys
sys.path.insert(0, sys.argv[1])
from tests.support.fmu_harness import open_slaves
fmu, case, other = sys.argv[2], sys.argv[3], sys.argv[4]
with open_slaves(fmu) as (slave,):
    slave.start()
    slave.run(0, 5)
    good = bytes(slave.fmu.serializeFMUstate(slave.fmu.getFMUstate()))
    if case == "other-model":
        with open_slaves(other) as (donor,):
            donor.start()
            blob = bytes(donor.fmu.serializeFMUstate(donor.fmu.getFMUstate()))
    else:
        blob = {"foreign": b"PK\\x03\\x04 not a state at all",
                "truncated": good[:-7],
                "flipped": good[:-1] + bytes([good[-1] ^ 1]),
                "version": good.replace(b"state v1\\n", b"state v9\\n", 1),
                "empty": b""}[case]
    outcomes = []
    for _ in range(3):  # refused every time, and the process survives it
        try:
            slave.fmu.deSerializeFMUstate(blob)
            outcomes.append("accepted")
        except Exception as err:
            outcomes.append(str(err))
messages = [m[2] for m in slave.messages]
gc.collect()
print(json.dumps({"outcomes": outcomes, "messages": messages}))
"""


@pytest.mark.parametrize(("case", "message"), [
    ("foreign", "not an arm2-cosim FMU state (foreign data)"),
    ("empty", "0 bytes that are not an arm2-cosim FMU state"),
    ("truncated", "checksum mismatch (truncated or corrupt)"),
    ("flipped", "checksum mismatch (truncated or corrupt)"),
    ("version", "format version '9', this FMU reads version 1"),
    ("other-model", "it is a state of QuinticPlanner, not of BodyTilt"),
])
def test_foreign_or_corrupt_blob_is_refused_with_a_message(fmu_dir: Path, case: str,
                                                           message: str) -> None:
    result = subprocess.run(
        [sys.executable, "-c", _REFUSE, str(Path(__file__).resolve().parents[3]),
         str(fmu_dir / "BodyTilt.fmu"), case, str(fmu_dir / "QuinticPlanner.fmu")],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["outcomes"] == ["fmi2DeSerializeFMUstate failed with status 4 (fatal)."] * 3
    refusals = [text for text in report["messages"] if message in text]
    assert len(refusals) == 3, report["messages"]


# pythonfmu 0.7.0 releases the slave module's namespace once per fmi2Instantiate without
# owning it; before the base class compensated, JointMotorRevolute (a script that only
# sets class attributes) crashed the process within its first three instances.
_MANY = """
import gc, sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from tests.support.fmu_harness import open_slaves
for _ in range(int(sys.argv[3])):
    for fmu in sys.argv[2].split(","):
        with open_slaves(Path(fmu)) as (slave,):
            slave.start()
            slave.run(0, 3)
        gc.collect()
print("done")
"""


def _many_instances(fmus: list[Path], repeats: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", _MANY, str(Path(__file__).resolve().parents[3]),
         ",".join(str(f) for f in fmus), str(repeats)],
        capture_output=True, text=True, timeout=300)


def test_many_instances_in_one_process(fmu_dir: Path) -> None:
    result = _many_instances([fmu_dir / f"{name}.fmu" for name in BUILT], 5)
    assert (result.returncode, result.stdout.strip()) == (0, "done"), result.stderr[-2000:]


def test_a_slave_script_without_functions_survives_many_instances(tmp_path: Path) -> None:
    from fmus.build import FmuSource, build_fmu

    (tmp_path / "thin_base.py").write_text(
        "from conforming_slave import ConformingSlave\n\n\n"
        "class ThinBase(ConformingSlave):\n"
        "    def __init__(self, **kwargs):\n"
        "        super().__init__(**kwargs)\n"
        "        self.u = 0.0\n"
        "        self.declare('u', 'input')\n"
        "        self.declare('y', 'output', depends_on=('u',), getter=lambda: 2 * self.u)\n\n"
        "    def do_step(self, current_time, step_size):\n"
        "        return True\n")
    # The slave script only sets a class attribute: nothing else refers to its namespace.
    (tmp_path / "CoThin.py").write_text("from thin_base import ThinBase\n\n\n"
                                       "class CoThin(ThinBase):\n    gain = 2\n")
    fmu = build_fmu(FmuSource("CoThin", tmp_path, ("thin_base",)), tmp_path / "out")
    result = _many_instances([fmu], 12)
    assert (result.returncode, result.stdout.strip()) == (0, "done"), result.stderr[-2000:]


def test_failed_initialization_does_not_crash_the_process(fmu_dir: Path) -> None:
    script = """
import gc, sys
sys.path.insert(0, sys.argv[1])
from tests.support.fmu_harness import open_slaves
for _ in range(5):
    with open_slaves(sys.argv[2]) as (slave,):
        try:
            slave.start(values={"m_arm": 0.0})
        except Exception as err:
            print(err)
    gc.collect()
print("done")
"""
    result = subprocess.run(
        [sys.executable, "-c", script, str(Path(__file__).resolve().parents[3]),
         str(fmu_dir / "BodyTilt.fmu")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split("\n")[-2] == "done"
    assert result.stdout.count("fmi2ExitInitializationMode failed") == 5


# -- the mechanism in-process (slave classes from the source folders) ----------------
def _body(slave_modules: None):
    from BodyTilt import BodyTilt

    slave = BodyTilt(instance_name="test", resources=None)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


def test_state_excludes_plumbing_and_keeps_the_log_queue(slave_modules: None) -> None:
    from conforming_slave import NOT_STATE

    slave = _body(slave_modules)
    queue = slave.log_queue
    state = slave._get_fmu_state()
    assert "model" in state.attributes and "rotation_q" in state.attributes
    assert not NOT_STATE & set(state.attributes)
    slave.warn("logged after the snapshot")
    slave.model.phi = 0.5
    slave._set_fmu_state(state)
    # pythonfmu's C++ side holds the log list itself: it must survive a restore.
    assert slave.log_queue is queue and queue[-1].msg == "logged after the snapshot"
    assert slave.model.phi == 0.0 and slave.model is not state.attributes["model"]


def test_state_of_another_model_or_build_is_refused(slave_modules: None) -> None:
    from conforming_slave import FmuState, FmuStateError
    from QuinticPlanner import QuinticPlanner

    body = _body(slave_modules)
    planner = QuinticPlanner(instance_name="planner", resources=None)
    with pytest.raises(FmuStateError, match="FMU state of QuinticPlanner .* cannot be "
                                            "restored into BodyTilt"):
        body._set_fmu_state(planner._get_fmu_state())
    other_build = FmuState(("BodyTilt", "{another guid}", body.state_identity()[2]), {})
    with pytest.raises(FmuStateError, match=r"GUID \{another guid\}.*other model or build"):
        body._set_fmu_state(other_build)
    with pytest.raises(FmuStateError, match="not an arm2 FMU state: dict"):
        body._set_fmu_state({"rotation.q": 0.0})


def test_attribute_that_cannot_be_saved_is_named(slave_modules: None) -> None:
    import threading

    from conforming_slave import FmuStateError, state_to_bytes

    body = _body(slave_modules)
    body.lock = threading.Lock()
    with pytest.raises(FmuStateError, match="attribute 'lock' \\(lock\\) cannot be copied"):
        body._get_fmu_state()
    del body.lock
    body.callback = lambda: 0.0  # copied by reference, but cannot be pickled
    with pytest.raises(FmuStateError, match="cannot be serialized: attribute 'callback'"):
        state_to_bytes(body._get_fmu_state())


def test_attributes_created_after_the_snapshot_are_removed(slave_modules: None) -> None:
    body = _body(slave_modules)
    state = body._get_fmu_state()
    body.extra = 1.0
    body._set_fmu_state(state)
    assert not hasattr(body, "extra")
