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
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from tests.support.ssp_helpers import component, connection, inline_parameters, write_ssd, write_ssv
from tests.support.summary_system import build_fmus, system_folder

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

    run_ssp(folder, RunSettings(step_size=0.1),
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
            # Rows go to a temporary file beside the CSV until the run ends.
            partial = list(tmp_path.glob("out.csv.*.part"))
            if partial and partial[0].read_text().count("\n") > 10:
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
    assert out.read_text() == '"time"\n0\n'  # the old CSV whole, never a mix


# -- the pieces, with known answers --------------------------------------------------------

def test_sha256_of_a_file_larger_than_one_read_block(tmp_path: Path) -> None:
    from orchestrator.provenance import sha256_file

    path = tmp_path / "big.bin"
    path.write_bytes(bytes(range(256)) * 5000)  # 1.28 MB: two 1 MiB blocks
    assert sha256_file(path) == hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_missing_package_has_no_version(monkeypatch: pytest.MonkeyPatch) -> None:
    from orchestrator import provenance

    monkeypatch.setattr(provenance, "PACKAGES", {"absent": "no-such-distribution-xyz"})
    assert provenance.versions() == {"absent": None, "python": platform.python_version()}


def test_platform_facts() -> None:
    from orchestrator.provenance import platform_facts

    assert platform_facts() == {
        "system": platform.system(), "release": platform.release(),
        "machine": platform.machine(), "platform": platform.platform(),
        "python_implementation": platform.python_implementation(),
        "python_executable": sys.executable}


def test_parameter_set_files_in_document_order_once_each(tmp_path: Path) -> None:
    """An empty source and an http URI (skipped, the files after them still found),
    relative, file: URI with an escaped space, absolute, a duplicate, a missing file and
    an inline binding: three files, in order."""
    from orchestrator.provenance import parameter_set_files

    for name in ("a.ssv", "b c.ssv", "d.ssv"):
        (tmp_path / name).write_text("<x/>")
    sources = ["", "http://example.org/e.ssv", "a.ssv", "file:b%20c.ssv",
               str(tmp_path / "d.ssv"), "a.ssv", "missing.ssv"]
    bindings = "".join(f'<ssd:ParameterBinding source="{s}"/>' for s in sources)
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
        f'SystemStructureDescription"><ssd:ParameterBindings>{bindings}<ssd:ParameterBinding/>'
        "</ssd:ParameterBindings></ssd:SystemStructureDescription>")
    assert parameter_set_files(ssd) == [tmp_path / "a.ssv", tmp_path / "b c.ssv",
                                        tmp_path / "d.ssv"]
    ssd.write_text("<unclosed")
    assert parameter_set_files(ssd) == []
    assert parameter_set_files(tmp_path / "none.ssd") == []


@pytest.mark.parametrize(("kind", "start", "expected"), [
    ("Real", "2.5", 2.5),
    ("Integer", "3", 3),
    ("Enumeration", "2", 2),
    ("Boolean", "true", True),
    ("Boolean", " 1 ", True),
    ("Boolean", "false", False),
    ("String", "text", "text"),
    ("Real", None, None),
    ("Integer", "3.5", "3.5"),  # not an integer: kept as written
])
def test_typed_start_value(kind: str, start: str | None, expected: object) -> None:
    from types import SimpleNamespace

    from orchestrator.provenance import _typed_start

    value = _typed_start(SimpleNamespace(type=kind, start=start))
    assert value == expected and type(value) is type(expected)


def test_ssd_input_is_named_as_such(folder: Path, tmp_path: Path) -> None:
    ssd = folder / "SystemStructure.ssd"
    record = run_record(ssd, tmp_path)
    assert record["input"] == {"path": str(ssd.resolve()), "kind": "ssd", "sha256": None}
    assert [f["role"] for f in record["files"]] == ["ssd", "ssv", "fmu", "fmu", "fmu"]


def test_parameters_and_fmus_of_a_system(tmp_path: Path) -> None:
    """Two instances of one FMU: one FMU entry naming both; an output listed before a
    parameter does not hide it; a unit from the declared type; an output given a value
    is listed with its origin."""
    from types import SimpleNamespace as Fake

    from orchestrator.provenance import fmus, parameters

    def variable(name: str, causality: str, unit: str | None = None,
                 declared: str | None = None) -> Fake:
        return Fake(name=name, causality=causality, type="Real", start="1.5", unit=unit,
                    declaredType=Fake(unit=declared) if declared else None)

    fmu = tmp_path / "M.fmu"
    fmu.write_bytes(b"archive")
    model = Fake(modelName="M", guid="{1}", generationTool="tool", fmiVersion="2.0",
                 modelVariables=[variable("y", "output"), variable("k", "parameter", "m"),
                                 variable("q", "parameter", None, "rad"),
                                 variable("z", "output", "")])
    component = Fake(fmu=fmu, model=model)
    system = Fake(order=["a", "b"], components={"a": component, "b": component},
                  assignments=[Fake(component="b", variable="z", value=2.0, origin="--set")])
    assert [(r["component"], r["variable"], r["value"], r["unit"], r["origin"])
            for r in parameters(system)] == [
        ("a", "k", 1.5, "m", "FMU default"), ("a", "q", 1.5, "rad", "FMU default"),
        ("b", "k", 1.5, "m", "FMU default"), ("b", "q", 1.5, "rad", "FMU default"),
        ("b", "z", 2.0, None, "--set")]
    assert fmus(system, None) == [{
        "path": str(fmu.resolve()), "sha256": hashlib.sha256(b"archive").hexdigest(),
        "model_name": "M", "guid": "{1}", "generation_tool": "tool", "fmi_version": "2.0",
        "instances": ["a", "b"]}]
