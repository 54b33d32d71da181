"""Every reference CSV is usable on its own: its ``.opt`` sidecar states every start value
and the input file of the run that reproduces it (the values the reference script
used), and tolerances for ``orchestrate compare`` that the run meets and that are at
most 10 times its measured error, or the column's band floor where that is larger
(tests/fmus/common/test_band_floors.py)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmus.body_tilt import make_reference as body_ref
from fmus.joint_motor import make_reference as motor_ref
from fmus.quintic_planner import make_reference as planner_ref
from fmus.sidecar import (
    band_floor,
    format_value,
    read_sidecar,
    setup_path,
    tolerance_for,
    write_sidecar,
)
from orchestrator.check import compare, read_table
from orchestrator.parameter_records import record_beside
from tests.support import reference_files, reference_runs
from tests.support.ssp_helpers import load_script

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[3]
ARM2_REF = REPO / "ssp" / "reference" / "arm2_ref.csv"
JOINTS = tuple(motor_ref.PAPER_SET)
ALL_REFERENCES = sorted([*(REPO / "fmus").glob("*/*_ref.csv"), ARM2_REF])


def _check_band(name: str, entries: dict[str, str], measured_now: float, scale: float,
                absolute: float = 0.0) -> None:
    """The run is inside the band, and the band is at most 10x what the run measures
    or the column's band floor (``scale``: its largest magnitude, ``absolute``: the
    floor of a column that is zero throughout)."""
    tolerance = float(entries[f"AbsTol.{name}"])
    assert measured_now <= tolerance, f"{name}: {measured_now:.3g} > AbsTol {tolerance:.3g}"
    assert tolerance <= max(10 * measured_now, band_floor(scale, absolute)), (
        f"{name}: AbsTol {tolerance:.3g} > 10x the measured {measured_now:.3g} and above "
        "the band floor: re-measure (python -m tests.support.reference_runs) and update the "
        "script's table")
    recorded = float(entries[f"MeasuredError.{name}"])
    assert tolerance == tolerance_for(recorded, scale, absolute)


def test_every_reference_has_a_sidecar_with_a_band_per_column() -> None:
    names = {p.name for p in ALL_REFERENCES}
    assert {f"JointMotor_{j}_ref.csv" for j in JOINTS} | {
        "JointMotor_servo_ref.csv", "QuinticPlanner_ref.csv", "QuinticPlanner_cubic_ref.csv",
        "BodyTilt_ref.csv", "arm2_ref.csv"} <= names
    for csv in ALL_REFERENCES:
        opt = csv.with_suffix(".opt")
        assert opt.is_file(), f"{csv.name} has no sidecar"
        entries = read_sidecar(opt)
        columns = read_table(csv).names
        assert float(entries["RelTol"]) == 0.0 and float(entries["AbsTol"]) == 0.0
        assert {f"AbsTol.{c}" for c in columns} <= set(entries), opt.name
        assert float(entries["StartTime"]) == read_table(csv).time[0]
        assert float(entries["StopTime"]) == read_table(csv).time[-1]  # measured: exact
        input_file = entries.get("InputFile")
        if input_file is not None:
            inputs = read_table(opt.parent / input_file)
            assert inputs.time[0] <= float(entries["StartTime"])
            assert inputs.time[-1] >= float(entries["StopTime"])  # measured: equal


@pytest.mark.parametrize("opt", reference_runs.FMU_SIDECARS, ids=lambda p: p.stem)
def test_fmu_run_as_the_sidecar_says_meets_its_tolerances(fmu_dir: Path, opt: Path) -> None:
    run = reference_runs.load(opt)
    comparison = reference_runs.compare_run(run, reference_runs.simulate(run, fmu_dir))
    reference = read_table(run.csv)
    for column in comparison.columns:
        scale = float(np.max(np.abs(reference.column(column.name))))
        _check_band(column.name, run.entries, column.max_abs_deviation, scale)
    assert comparison.passed and comparison.exit_code == 0


def _typed(entries: dict[str, str]) -> dict[str, str]:
    return {k.removeprefix("StartValue."): v for k, v in entries.items()
            if k.startswith("StartValue.")}


@pytest.mark.parametrize("joint", JOINTS)
def test_open_loop_sidecar_holds_the_values_the_reference_used(joint: str) -> None:
    opt = motor_ref.HERE / f"JointMotor_{joint}_ref.opt"
    entries = read_sidecar(opt)
    values = _typed(entries)
    expected = motor_ref.open_loop_start_values(joint)
    assert values == {k: format_value(v) for k, v in expected.items()}
    assert entries["InputFile"] == "JointMotor_in.csv"
    assert entries["FMU"] == motor_ref.FMU_OF_JOINT[joint]
    inputs = read_table(motor_ref.HERE / "JointMotor_in.csv")
    assert np.all(inputs.column("U") == float(values["U"]))
    # the reference computed from the sidecar's numbers is the committed CSV
    reference = read_table(motor_ref.HERE / f"JointMotor_{joint}_ref.csv")
    motor = {k: float(values[k]) for k in motor_ref.MOTOR}
    assert motor == motor_ref.MOTOR and float(values["U_max"]) >= float(values["U"])
    again = motor_ref.open_loop(float(values["P"]), float(values["Q"]), reference.time,
                                u=float(values["U"]))
    # by number: the file's numpy/scipy rounded the last digit differently (figures
    # and bounds in tests/support/reference_files.py)
    name = f"JointMotor_{joint}_ref.csv"
    reference_files.assert_values_match(again, reference.values, reference.names,
                                        reference_files.bound(name), name)


@pytest.mark.parametrize("name", ["servo", "governed"])
def test_servo_sidecars_hold_the_values_the_references_used(name: str) -> None:
    entries = read_sidecar(motor_ref.HERE / f"JointMotor_{name}_ref.opt")
    values = _typed(entries)
    segment = {"servo": motor_ref.SERVO_SEGMENT, "governed": motor_ref.GOVERNED_SEGMENT}[name]
    strategy = motor_ref.GOVERNED_DRIVE if name == "governed" else {}
    expected = {"mode": 1, **motor_ref.SERVO, **strategy, "q0": segment[2],
                "tau_load": motor_ref.SERVO_TAU_LOAD}
    assert values == {k: format_value(v) for k, v in expected.items()}
    assert float(entries["OutputInterval"]) == motor_ref.SERVO["control_period"]
    inputs = read_table(motor_ref.HERE / entries["InputFile"])
    assert inputs.column("q_ref")[0] == float(values["q0"])


@pytest.mark.parametrize(("name", "order"), [("QuinticPlanner_ref", 5),
                                             ("QuinticPlanner_cubic_ref", 3)])
def test_planner_sidecar_holds_the_table_the_reference_used(name: str, order: int) -> None:
    values = _typed(read_sidecar(planner_ref.HERE / f"{name}.opt"))
    assert int(values["order"]) == order
    assert [float(x) for x in values["via_times"].split()] == planner_ref.VIA_TIMES
    for axis, via in planner_ref.TABLE_1.items():
        assert [float(x) for x in values[f"{axis}.via"].split()] == via


def test_reference_scripts_write_the_committed_files(tmp_path: Path) -> None:
    first = reference_files.regenerate(tmp_path / "a")
    second = reference_files.regenerate(tmp_path / "b")
    assert {committed.name for _, committed in first} == {
        *reference_files.MEASURED, *reference_files.SIDECAR_OF}
    for (one, committed), (two, _) in zip(first, second, strict=True):
        assert one.read_bytes() == two.read_bytes(), one.name  # deterministic
        # by number: other numpy/scipy versions round the last digit differently
        reference_files.assert_same_file(one, committed)
    assert motor_ref.HERE == REPO / "fmus" / "joint_motor"  # put back


def test_the_comparison_with_the_committed_files_catches_a_stale_one(tmp_path: Path) -> None:
    """Rounding passes; a value beyond the bound, a moved instant, a renamed column or
    a changed sidecar entry fail."""
    committed = planner_ref.HERE / "QuinticPlanner_ref.csv"
    header, *rows = committed.read_text().splitlines()
    column = header.split(",").index('"lateral.qd"')
    values = np.array([float(row.split(",")[column]) for row in rows])
    step = reference_files.bound(committed.name) * float(np.ptp(values))

    def edited(row: int, cell: int, change, first_line: str = header) -> Path:
        cells = rows[row].split(",")
        cells[cell] = repr(float(change(float(cells[cell]))))
        folder = tmp_path / f"edit{len(list(tmp_path.iterdir()))}"  # the file keeps its name
        folder.mkdir()
        path = folder / committed.name
        path.write_text("\n".join([first_line, *rows[:row], ",".join(cells),
                                   *rows[row + 1:]]) + "\n")
        return path

    reference_files.assert_same_file(edited(700, column, lambda v: v + 0.5 * step), committed)
    for stale, message in (
            (edited(700, column, lambda v: v + 1.5 * step), "lateral.qd"),
            (edited(700, 0, lambda t: math.nextafter(t, 99.0)), "time column"),
            (edited(0, 1, lambda v: v, header.replace("lateral.qd", "lateral.qdot")), "header")):
        with pytest.raises(AssertionError, match=message):
            reference_files.assert_same_file(stale, committed)
    opt = planner_ref.HERE / "QuinticPlanner_ref.opt"
    text = opt.read_text()
    setup_path(tmp_path / opt.name).write_text(setup_path(opt).read_text())  # the same setup
    key = "MeasuredError.rotation.q, "
    value = float(read_sidecar(opt)[key.removesuffix(", ")])
    for scale, passes in ((1 + 1e-15, True), (1.01, False)):
        path = tmp_path / opt.name
        path.write_text(text.replace(f"{key}{value!r}", f"{key}{value * scale!r}"))
        assert path.read_text() != text
        if passes:
            reference_files.assert_same_file(path, opt)
        else:
            with pytest.raises(AssertionError, match="MeasuredError.rotation.q"):
                reference_files.assert_same_file(path, opt)
    (tmp_path / opt.name).write_text(text.replace("StepSize", "Step"))
    with pytest.raises(AssertionError, match="keys differ"):
        reference_files.assert_same_file(tmp_path / opt.name, opt)


def test_body_sidecar_holds_the_values_the_reference_used(tmp_path: Path) -> None:
    opt = body_ref.HERE / "BodyTilt_ref.opt"
    entries = read_sidecar(opt)
    assert {k: float(v) for k, v in _typed(entries).items()} == body_ref.PARAMETERS
    assert entries["InputFile"] == "BodyTilt_in.csv"
    assert float(entries["OutputInterval"]) == body_ref.RUN_STEP
    # the sidecar is what the script's writer gives for the script's tables
    reference = read_table(body_ref.HERE / "BodyTilt_ref.csv")
    rewritten = write_sidecar(
        tmp_path / "BodyTilt_ref.opt", start=body_ref.START, stop=body_ref.STOP,
        step=body_ref.STEP, output_interval=body_ref.RUN_STEP, fmu="BodyTilt.fmu",
        input_file="BodyTilt_in.csv", start_values=body_ref.PARAMETERS,
        measured=body_ref.MEASURED,
        scales={n: float(np.max(np.abs(reference.column(n)))) for n in body_ref.OUTPUTS})
    assert rewritten.read_text() == opt.read_text()
    assert setup_path(rewritten).read_text() == setup_path(opt).read_text()


def test_tolerance_rule() -> None:
    assert tolerance_for(1.25e-12) == 1e-11
    assert tolerance_for(4.27e-13) == 4e-12
    assert tolerance_for(1e-3) == 1e-2  # exactly 10x
    assert tolerance_for(0.0) == 0.0
    assert tolerance_for(0.0, scale=15.0) == 2e-8  # the floor, 1e-9 x 15 rounded up
    for measured in (1.01e-7, 1.99e-7, 9.99e-7, 3.39e-4):
        assert 5 * measured <= tolerance_for(measured) <= 10 * measured


@pytest.fixture(scope="module")
def arm2_model():
    return load_script("make_arm2_reference_sidecar",
                       REPO / "ssp" / "reference" / "make_arm2_reference.py")


def _arm2_rows() -> np.ndarray:
    """The committed arm2 reference as :func:`simulate` of the script returns it."""
    reference = read_table(ARM2_REF)
    return np.column_stack([reference.time, reference.values])


def test_arm2_sidecar_is_what_the_reference_script_writes(arm2_model, tmp_path: Path) -> None:
    assert list(read_table(ARM2_REF).names) == arm2_model.COLUMNS[1:]
    arm2_model.write_opt(tmp_path / "arm2_ref.opt", arm2_model.OUTPUT_STEP, _arm2_rows())
    assert (tmp_path / "arm2_ref.opt").read_text() == ARM2_REF.with_suffix(".opt").read_text()
    assert arm2_model.write_sidecar is write_sidecar  # one writer for every sidecar


def test_arm2_parameter_record_is_what_the_reference_script_writes(arm2_model,
                                                                   tmp_path: Path) -> None:
    written = arm2_model.write_parameters(tmp_path / "arm2_ref.parameters.json")
    assert written.read_text() == ARM2_REF.with_suffix(".parameters.json").read_text()


def test_arm2_parameter_record_holds_every_value_the_model_reads(arm2_model) -> None:
    """The record, as ``orchestrate compare`` reads it, is every value build_model reads
    from the parameter sets or assumes, and nothing else: the record alone builds the
    same drives, body and plan. Its experiment is the .opt's."""
    record, why = record_beside(ARM2_REF)
    assert record is not None, why
    assert record.source == str(ARM2_REF.with_suffix(".parameters.json"))
    used: dict[str, object] = {}
    model = arm2_model.build_model(arm2_model.load_parameters(), used)
    assert dict(record.values) == {**used, "start_time": arm2_model.START,
                                   "stop_time": arm2_model.STOP}
    parameters = {n: v for n, v in record.values.items() if "." in n}
    assert arm2_model.build_model(parameters) == model
    assert record.values["planner.order"] == 5
    assert record.origins["planner.order"] == "ssp/arm2/parameters/table1.ssv"
    assert record.origins["rotation.friction_viscous"] == "assumed: no friction"
    entries = read_sidecar(ARM2_REF.with_suffix(".opt"))
    assert float(entries["StartTime"]) == record.values["start_time"]
    assert float(entries["StopTime"]) == record.values["stop_time"]


@pytest.mark.parametrize("name", ["planner.profile", "rotation.friction_viscous",
                                  "vertical.screw_efficiency", "lateral.controller_R"])
def test_arm2_reference_refuses_another_value_of_what_it_assumes(arm2_model,
                                                                 name: str) -> None:
    values = {**arm2_model.load_parameters(), name: 0.5}
    with pytest.raises(ValueError, match=f"{name} must be .* for this reference"):
        arm2_model.build_model(values)


def test_default_arm2_run_passes_orchestrate_compare(arm2_ssp: Path, arm2_model,
                                                     tmp_path: Path) -> None:
    """The CI check of the README: a default run of the archive against arm2_ref.csv."""
    orchestrate = Path(sys.executable).with_name("orchestrate")
    result = tmp_path / "arm2.csv"
    subprocess.run([str(orchestrate), str(arm2_ssp), "-q", "-o", str(result)], check=True,
                   capture_output=True, timeout=300)
    done = subprocess.run([str(orchestrate), "compare", str(result), str(ARM2_REF)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1].startswith("PASS: 41 column(s)")
    # every value the reference records is in the run record, by the same name, equal
    (parameters,) = [line for line in done.stdout.splitlines()
                     if line.startswith("parameters:")]
    assert parameters.startswith("parameters: 0 differ, "), parameters
    assert "for the reference only" not in parameters, parameters
    entries = read_sidecar(ARM2_REF.with_suffix(".opt"))
    measured = compare(result, ARM2_REF, rtol=0.0, atol=0.0, tolerances=False)
    scales, floors = arm2_model.band_scales(_arm2_rows())
    for column in measured.columns:
        _check_band(column.name, entries, column.max_abs_deviation, scales[column.name],
                    floors.get(column.name, 0.0))
