"""The FMU builder: reproducible archives, GUIDs that follow the interface, clean imports,
and every built FMU valid (fmpy's validate_fmu: FMI 2.0 XSD, ModelStructure, units)."""

from __future__ import annotations

import ast
import shutil
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmus.build import FMU_SOURCES, FmuSource, build_all, build_fmu

pytestmark = pytest.mark.integration

ALLOWED = {"pythonfmu", "arm2_fmi"}


@pytest.mark.parametrize("name", list(FMU_SOURCES))
def test_built_fmu_is_valid_with_units_everywhere(fmu_dir: Path, name: str) -> None:
    fmu = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu), validate=True)
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    assert md.unitDefinitions, "UnitDefinitions missing"
    assert md.guid.startswith("{") and md.generationDateAndTime is None
    declared = {u.variable.name for u in md.outputs}
    assert declared == {v.name for v in md.modelVariables if v.causality == "output"}
    assert all(u.dependencies is not None for u in md.outputs), "dependencies must be explicit"


def test_builds_are_byte_identical(tmp_path: Path, fmu_dir: Path) -> None:
    again = build_all(tmp_path)
    for path in again:
        assert path.read_bytes() == (fmu_dir / path.name).read_bytes(), path.name


def test_guid_changes_with_the_interface(tmp_path: Path) -> None:
    source_dir = Path(__file__).parent / "fmus"
    copy = tmp_path / "src"
    copy.mkdir()
    shutil.copy(source_dir / "CoGain.py", copy / "CoGain.py")
    first = read_model_description(str(build_fmu(FmuSource("CoGain", copy, ()),
                                                 tmp_path / "a"))).guid
    same = read_model_description(str(build_fmu(FmuSource("CoGain", copy, ()),
                                                tmp_path / "b"))).guid
    text = (copy / "CoGain.py").read_text().replace(
        'self.declare("k", "parameter")',
        'self.declare("k", "parameter")\n        self.offset = 0.0\n'
        '        self.declare("offset", "parameter")')
    (copy / "CoGain.py").write_text(text)
    changed = read_model_description(str(build_fmu(FmuSource("CoGain", copy, ()),
                                                   tmp_path / "c"))).guid
    assert first == same and changed != first


def test_archive_layout(fmu_dir: Path) -> None:
    with zipfile.ZipFile(fmu_dir / "JointMotor.fmu") as archive:
        names = set(archive.namelist())
        dates = {info.date_time for info in archive.infolist()}
    assert {"modelDescription.xml", "resources/JointMotor.py", "resources/arm2_fmi.py",
            "resources/joint_motor_model.py", "resources/slavemodule.txt",
            "binaries/linux64/JointMotor.so", "documentation/readme.md"} <= names
    assert any(n.startswith("resources/pythonfmu/") for n in names)
    assert len(dates) == 1, "zip entry times must be fixed"


@pytest.mark.parametrize("name", list(FMU_SOURCES))
def test_fmu_runtime_imports_only_standard_library(name: str) -> None:
    source = FMU_SOURCES[name]
    own = {m for m in source.modules} | {name}
    for path in [source.script, *(source.folder / f"{m}.py" for m in source.modules),
                 source.script.parent.parent / "common" / "arm2_fmi.py"]:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module.split(".")[0]]
            else:
                continue
            for module in modules:
                assert (module in sys.stdlib_module_names or module in ALLOWED
                        or module in own), f"{path.name} imports {module}"


def test_arm2_archive_is_reproducible_and_valid(arm2_ssp: Path, tmp_path: Path) -> None:
    from orchestrator.artifacts import build_ssp
    from orchestrator.run import check

    again = build_ssp(tmp_path / "arm2.ssp")
    assert again.read_bytes() == arm2_ssp.read_bytes()
    system = check(arm2_ssp)
    assert set(system.components) == {"planner", "rotation", "stretch", "lateral",
                                      "vertical", "body"}
    assert len(system.connections) == 30
    # every parameter of every component that the physical set names is bound
    bound = {(a.component, a.variable) for a in system.assignments}
    for joint in ("rotation", "stretch", "lateral", "vertical"):
        for name in ("P", "Q", "K_M", "K_a", "R", "L", "k", "U_max", "mode", "q0",
                     "bandwidth", "control_period"):
            assert (joint, name) in bound
    assert ("planner", "via_times") in bound and ("body", "slope_deg") in bound


def test_archive_is_rebuilt_when_missing_or_stale(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from orchestrator import artifacts
    from orchestrator.errors import UsageError

    archive = tmp_path / "arm2.ssp"
    monkeypatch.setattr(artifacts, "SSP_ARCHIVE", archive)
    assert artifacts.ensure_built(archive) == archive  # missing: built
    assert artifacts.ensure_built(archive) is None  # fresh: left alone
    os.utime(archive, (0, 0))  # older than every source
    assert artifacts.ensure_built(archive) == archive
    assert artifacts.ensure_built(tmp_path / "other.ssp") is None  # not ours: untouched
    with pytest.raises(UsageError, match="holds the sources"):
        artifacts.ensure_built(artifacts.SSP_SOURCES)
