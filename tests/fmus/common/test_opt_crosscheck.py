"""Every shipped ``.opt`` sidecar is in the FMI cross-check form that fmpy's own
cross-check reader (``fmpy.util.read_ref_opt_file``) accepts, and what it reads is what
``orchestrate compare`` and the tests read; what the form cannot hold (the FMU, its
input file, start values that are no numbers) is in the ``.setup.json`` beside it,
checked here against the FMU's model description."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.util import read_ref_opt_file

from fmus.sidecar import (
    ReferenceSetup,
    opt_text,
    read_opt,
    read_setup,
    read_sidecar,
    setup_path,
    write_setup,
    write_sidecar,
)
from orchestrator.check import read_tolerance_file

REPO = Path(__file__).resolve().parents[3]
SHIPPED = sorted([*(REPO / "fmus").glob("*/*.opt"), *(REPO / "ssp").glob("**/*.opt")])
#: The JSON type of a start value of each FMI type.
JSON_TYPES = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool,
              "String": str}


def test_every_reference_has_its_sidecar_shipped() -> None:
    references = sorted([*(REPO / "fmus").glob("*/*_ref.csv"),
                         *(REPO / "ssp").glob("**/*_ref.csv")])
    assert len(references) == 11
    assert [csv.with_suffix(".opt") for csv in references] == SHIPPED


@pytest.mark.parametrize("opt", SHIPPED, ids=lambda p: p.name)
def test_fmpy_cross_check_reader_reads_every_line_as_we_do(opt: Path) -> None:
    """fmpy's reader takes the file (it raises on any value that is no number and on a
    missing or inconsistent experiment) and skips no line of it (a line with a second
    comma it would skip): its numbers are ours, and those of compare's bands."""
    theirs = read_ref_opt_file(str(opt))
    ours = read_opt(opt)
    assert theirs == {key: float(text) for key, text in ours.items()}
    assert list(theirs)[:3] == ["StartTime", "StopTime", "StepSize"]
    assert theirs["RelTol"] == 0.0 and theirs["AbsTol"] == 0.0
    bands = read_tolerance_file(opt).values
    assert {column: value for (quantity, column), (value, _) in bands.items()
            if quantity == "atol" and column is not None} == {
        key.removeprefix("AbsTol."): value for key, value in theirs.items()
        if key.startswith("AbsTol.")}


@pytest.mark.parametrize("opt", [p for p in SHIPPED if p.parent.parent.name == "fmus"],
                         ids=lambda p: p.name)
def test_an_fmu_reference_setup_names_the_fmu_its_inputs_and_typed_start_values(
        opt: Path, fmu_dir: Path) -> None:
    setup = read_setup(opt)
    assert setup is not None and setup.fmu is not None
    variables = {v.name: v for v in
                 read_model_description(str(fmu_dir / setup.fmu)).modelVariables}
    for name, value in setup.start_values.items():
        assert name in variables, f"{opt.name}: {name} is no variable of {setup.fmu}"
        assert type(value) is JSON_TYPES[variables[name].type], (name, value)
        assert variables[name].causality in ("parameter", "input"), name
    if setup.input_file is not None:
        header = (opt.parent / setup.input_file).read_text().splitlines()[0]
        inputs = [cell.strip('"') for cell in header.split(",")[1:]]
        assert all(variables[name].causality == "input" for name in inputs), inputs
    assert json.loads(setup_path(opt).read_text())["schema"] == 1


def test_the_former_form_is_what_fmpy_refuses(tmp_path: Path) -> None:
    """The reason for the setup file: the same entries as lines of the .opt."""
    for line in ("FMU, QuinticPlanner.fmu", "StartValue.via_times, 0.0 5.0 10.0 15.0",
                 "StartValue.start_at_reference, false"):
        path = tmp_path / "old_ref.opt"
        path.write_text(f"StartTime, 0.0\nStopTime, 1.0\nStepSize, 0.1\nRelTol, 0.0\n{line}\n")
        with pytest.raises(ValueError, match="could not convert string to float"):
            read_ref_opt_file(str(path))


def test_the_writer_writes_both_files_and_reads_them_as_one(tmp_path: Path) -> None:
    opt = write_sidecar(tmp_path / "x_ref.opt", start=0.0, stop=2.0, step=0.5,
                        output_interval=0.1, fmu="X.fmu", input_file="x_in.csv",
                        start_values={"n": 3, "k": -0.0, "on": False, "table": "0 1"},
                        measured={"y": 1.25e-12}, scales={"y": 1.0})
    assert read_ref_opt_file(str(opt)) == {
        "StartTime": 0.0, "StopTime": 2.0, "StepSize": 0.5, "OutputInterval": 0.1,
        "RelTol": 0.0, "AbsTol": 0.0, "AbsTol.y": 1e-09, "MeasuredError.y": 1.25e-12}
    assert json.loads(setup_path(opt).read_text()) == {
        "schema": 1, "fmu": "X.fmu", "input_file": "x_in.csv",
        "start_values": {"n": 3, "k": 0.0, "on": False, "table": "0 1"}}
    entries = read_sidecar(opt)
    assert {k: v for k, v in entries.items() if not k.endswith(".y")} == {
        "StartTime": "0.0", "StopTime": "2.0", "StepSize": "0.5", "OutputInterval": "0.1",
        "RelTol": "0.0", "AbsTol": "0.0", "FMU": "X.fmu", "InputFile": "x_in.csv",
        "StartValue.n": "3", "StartValue.k": "0.0", "StartValue.on": "false",
        "StartValue.table": "0 1"}
    # written again without a setup (a system's reference): the stale setup goes
    write_sidecar(opt, start=0.0, stop=2.0, step=0.5, measured={"y": 0.0})
    assert not setup_path(opt).exists() and read_setup(opt) is None
    assert "FMU" not in read_sidecar(opt)


def test_the_writer_refuses_what_the_cross_check_form_cannot_hold(tmp_path: Path) -> None:
    for start, stop, step in ((1.0, 1.0, 0.0), (0.0, 1.0, 2.0), (0.0, 1.0, -0.1)):
        with pytest.raises(ValueError, match="the cross-check form needs"):
            opt_text(start=start, stop=stop, step=step, bands={}, measured={})
    with pytest.raises(ValueError, match="a comma would split"):
        opt_text(start=0.0, stop=1.0, step=0.1, bands={"u[1,2]": 1.0}, measured={})
    with pytest.raises(TypeError, match="start value x = nan"):
        ReferenceSetup("X.fmu", None, {"x": float("nan")}).text()


def test_the_reader_refuses_a_damaged_or_doubled_setup(tmp_path: Path) -> None:
    opt = tmp_path / "x_ref.opt"
    opt.write_text("StartTime, 0.0\nStopTime, 1.0\nStepSize, 0.1\nRelTol, 0.0\n"
                   "FMU, X.fmu\n")
    write_setup(opt, ReferenceSetup("X.fmu"))
    with pytest.raises(ValueError, match=r"x_ref.opt: FMU is given in x_ref.setup.json too"):
        read_sidecar(opt)
    for text in ("[1, 2]", '{"start_values": []}', '{"fmu": 3}', "{oops"):
        setup_path(opt).write_text(text)
        with pytest.raises(ValueError, match="x_ref.setup.json: not"):
            read_setup(opt)
