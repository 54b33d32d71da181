"""The run record (.run.json): what produced a run, with answers computed independently
(SHA-256 with hashlib over the files, GUIDs from the model descriptions, versions from
importlib.metadata), and the "running" record that replaces an older one at the start."""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import platform
import signal
import subprocess
import sys
import time
import zipfile
from importlib import metadata
from pathlib import Path

import pytest
from fmpy import read_model_description

from orchestrator.cli import main
from orchestrator.master import RunInfo
from orchestrator.observers import RunRecordWriter
from orchestrator.run import RunSettings, simulate
from tests.ssp_helpers import component, connection, inline_parameters, write_ssd, write_ssv
from tests.summary_system import build_fmus, system_folder

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_fmus(tmp_path_factory.mktemp("provenance_fmus"))


@pytest.fixture
def folder(tmp_path: Path, fmus: dict[str, Path]) -> Path:
    """ramp -> gain (k = 2 inline) -> integrator, integrator.x0 = 1.5 from params.ssv."""
    folder = system_folder(tmp_path, fmus)
    write_ssv(folder / "params.ssv", {"integrator.x0": 1.5})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="params.ssv"/>'
                "</ssd:ParameterBindings>")
    write_ssd(folder, [component("ramp", "CoRamp"),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")],
              system_bindings=bindings)
    return folder


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_record(folder: Path | str, tmp_path: Path, *extra: str) -> dict:
    out = tmp_path / "out.csv"
    assert main([str(folder), "-o", str(out), "--step-size", "0.1", "-q", *extra]) == 0
    return json.loads(out.with_suffix(".run.json").read_text())


def test_folder_input_hashes_every_file_read(folder: Path, tmp_path: Path) -> None:
    extra = write_ssv(tmp_path / "extra.ssv", {"gain.k": 4.0})
    record = run_record(folder, tmp_path, "--parameter-set", str(extra))
    assert record["input"] == {"path": str(folder.resolve()), "kind": "folder", "sha256": None}
    res = folder / "resources"
    expected = [("ssd", folder / "SystemStructure.ssd"), ("ssv", folder / "params.ssv"),
                ("fmu", res / "CoRamp.fmu"), ("fmu", res / "CoGain.fmu"),
                ("fmu", res / "CoIntegrator.fmu"), ("parameter-set", extra)]
    assert record["files"] == [{"role": role, "path": str(path.resolve()),
                                "sha256": sha256(path)} for role, path in expected]


def test_archive_input_hashes_the_archive(folder: Path, tmp_path: Path) -> None:
    archive = tmp_path / "chain.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(folder).as_posix())
    record = run_record(archive, tmp_path)
    assert record["input"] == {"path": str(archive.resolve()), "kind": "archive",
                               "sha256": sha256(archive)}
    assert record["files"] == [{"role": "archive", "path": str(archive.resolve()),
                                "sha256": sha256(archive)}]
    # FMUs inside the archive are named by their path in it, with their own hash.
    assert [(f["path"], f["sha256"]) for f in record["fmus"]] == [
        (f"resources/{name}.fmu", sha256(folder / "resources" / f"{name}.fmu"))
        for name in ("CoRamp", "CoGain", "CoIntegrator")]


def test_fmu_identity(folder: Path, tmp_path: Path) -> None:
    record = run_record(folder, tmp_path)
    for entry, name, instance in zip(record["fmus"], ("CoRamp", "CoGain", "CoIntegrator"),
                                     ("ramp", "gain", "integrator"), strict=True):
        model = read_model_description(str(folder / "resources" / f"{name}.fmu"))
        assert entry["guid"] == model.guid and entry["guid"].startswith("{")
        assert entry["generation_tool"] == "PythonFMU 0.7.0" == model.generationTool
        assert entry["fmi_version"] == "2.0" and entry["model_name"] == name
        assert entry["instances"] == [instance]


def test_every_parameter_with_value_unit_and_origin(folder: Path, tmp_path: Path) -> None:
    extra = write_ssv(tmp_path / "extra.ssv", {"gain.k": 4.0})
    record = run_record(folder, tmp_path, "--parameter-set", str(extra),
                        "--set", "ramp.slope=3")
    rows = {(p["component"], p["variable"]): p for p in record["parameters"]}
    assert set(rows) == {("ramp", "slope"), ("ramp", "event_every"), ("gain", "k"),
                         ("integrator", "x0"), ("integrator", "fail_at")}
    assert rows[("ramp", "slope")] == {"component": "ramp", "variable": "slope",
                                       "type": "Real", "value": 3.0, "unit": None,
                                       "origin": "--set ramp.slope=3"}
    assert rows[("ramp", "event_every")] == {"component": "ramp", "variable": "event_every",
                                             "type": "Real", "value": 0.0, "unit": "s",
                                             "origin": "FMU default"}
    assert rows[("gain", "k")]["value"] == 4.0
    assert rows[("gain", "k")]["origin"].startswith("extra.ssv")
    assert rows[("integrator", "x0")]["value"] == 1.5
    assert "params.ssv" in rows[("integrator", "x0")]["origin"]


def test_versions_platform_and_timestamps(folder: Path, tmp_path: Path) -> None:
    before = datetime.datetime.now(datetime.UTC)
    record = run_record(folder, tmp_path)
    after = datetime.datetime.now(datetime.UTC)
    assert record["versions"] == {
        "orchestrate": metadata.version("arm2-cosim"), "fmpy": metadata.version("fmpy"),
        "pythonfmu": metadata.version("pythonfmu"), "numpy": metadata.version("numpy"),
        "python": platform.python_version()}
    assert record["platform"]["machine"] == platform.machine()
    assert record["platform"]["system"] == platform.system()
    started = datetime.datetime.fromisoformat(record["started_at"])
    finished = datetime.datetime.fromisoformat(record["finished_at"])
    assert record["started_at"].endswith("Z") and started.utcoffset() == datetime.timedelta(0)
    assert before <= started <= finished <= after
    assert record["warnings"] == {"count": 0, "components": {}}


def test_system_check_warnings_are_recorded_and_strict_fails(folder: Path,
                                                             tmp_path: Path) -> None:
    """gain.y has a unit (s), integrator.u none: the system check warns about it."""
    record = run_record(folder, tmp_path)
    assert len(record["check_warnings"]) == 1
    assert "gain.y -> integrator.u" in record["check_warnings"][0]
    assert (record["status"], record["verdict"]) == ("completed", "warnings")
    assert record["verdict_reasons"] == ["1 system check warning"]
    out = tmp_path / "strict.csv"
    assert main([str(folder), "-o", str(out), "--step-size", "0.1", "-q", "--strict"]) == 1
    strict = json.loads(out.with_suffix(".run.json").read_text())
    assert (strict["status"], strict["verdict"]) == ("completed", "failed")
    assert strict["verdict_reasons"] == ["1 system check warning in strict mode"]


def test_columns_list_unit_and_source_variable(folder: Path, tmp_path: Path) -> None:
    record = run_record(folder, tmp_path)
    assert [(c["name"], c["component"], c["variable"], c["type"], c["unit"])
            for c in record["columns"]] == [
        ("ramp.y", "ramp", "y", "Real", "s"),
        ("ramp.next_event_time", "ramp", "next_event_time", "Real", "s"),
        ("gain.y", "gain", "y", "Real", "s"),
        ("integrator.x", "integrator", "x", "Real", None),
        ("integrator.steps", "integrator", "steps", "Integer", None)]


def test_record_says_running_during_the_run_and_replaces_an_old_one(folder: Path,
                                                                    tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    record_path = out.with_suffix(".run.json")
    record_path.write_text(json.dumps({"status": "completed", "old": True}))
    seen: list[dict] = []

    class Peek:
        def start(self, columns, info: RunInfo) -> None: ...
        def record(self, time, values) -> None:
            if not seen:
                seen.append(json.loads(record_path.read_text()))
        def finish(self, summary) -> None: ...
        def fail(self, error, summary) -> None: ...

    simulate(folder, RunSettings(step_size=0.1),
             [RunRecordWriter.for_results(out), Peek()])
    assert seen[0]["status"] == "running" and "old" not in seen[0]
    assert seen[0]["input"]["path"] == str(folder.resolve())
    assert json.loads(record_path.read_text())["status"] == "completed"


def test_killed_run_leaves_a_running_record_not_the_old_one(folder: Path,
                                                            tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    record_path = out.with_suffix(".run.json")
    out.write_text('"time"\n0\n')
    record_path.write_text(json.dumps({"status": "completed", "old": True}))
    process = subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", str(folder), "-o", str(out), "-q",
         "--step-size", "0.001", "--stop-time", "1e6"], start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if out.exists() and out.read_text().count("\n") > 10:
                break
            time.sleep(0.05)
        else:
            pytest.fail("the run did not start writing rows")
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    record = json.loads(record_path.read_text())
    assert record["status"] == "running" and "old" not in record
    assert record["stop_time"] == 1e6
