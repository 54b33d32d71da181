"""When ``orchestrate ssp/arm2.ssp`` rebuilds the archive: by the content of its
sources (a build manifest of SHA-256 digests stored inside the archive), never by
file times. Every test works on copies of the sources and an archive in a temporary
folder; the repository's own ``ssp/arm2.ssp`` is never built here."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import zipfile
from pathlib import Path

import pytest

import arm2.build
import fmus.build as fmu_build
from fmus.build import FmuSource, build_fmu
from orchestrator import artifacts
from orchestrator.errors import UsageError
from tests.support.ssp_helpers import TEST_FMUS

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture()
def sandbox(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, Path]:
    """Copies (times preserved) of ssp/arm2 and fmus/, wired in as the sources of the
    only registered product (arm2's recipe); the archive lives in ``tmp_path``."""
    sources = tmp_path / "ssp" / "arm2"
    shutil.copytree(REPO / "ssp" / "arm2", sources)
    fmus = tmp_path / "fmus"
    shutil.copytree(REPO / "fmus", fmus, ignore=shutil.ignore_patterns("__pycache__"))
    archive = tmp_path / "ssp" / "arm2.ssp"
    copies = {name: FmuSource(s.model_identifier, fmus / s.folder.name, s.modules)
              for name, s in fmu_build.FMU_SOURCES.items()}
    monkeypatch.setattr(fmu_build, "FMU_SOURCES", copies)
    monkeypatch.setattr(fmu_build, "COMMON_MODULES", tuple(
        fmus / "common" / module.name for module in fmu_build.COMMON_MODULES))
    product = dataclasses.replace(arm2.build.PRODUCT, archive=archive, sources=sources)
    monkeypatch.setattr(artifacts, "registered_products", lambda: {"arm2": product})
    return {"sources": sources, "fmus": fmus, "archive": archive, "product": product}


def _edit_keeping_time(path: Path, old: str, new: str) -> None:
    """Change ``path``'s content and give it back its old modification time (cp -p)."""
    stat = path.stat()
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert path.stat().st_mtime_ns == stat.st_mtime_ns


def _member(archive: Path, name: str) -> bytes:
    with zipfile.ZipFile(archive) as packed:
        return packed.read(name)


def test_missing_archive_is_built_and_then_left_alone(sandbox) -> None:
    archive = sandbox["archive"]
    assert artifacts.ensure_built(archive) == archive
    stamp = archive.stat().st_mtime_ns
    assert artifacts.ensure_built(archive) is None  # untouched sources: no rebuild
    assert archive.stat().st_mtime_ns == stamp


def test_edited_fmu_source_with_preserved_time_is_rebuilt(sandbox) -> None:
    archive = sandbox["archive"]
    artifacts.ensure_built(archive)
    model = sandbox["fmus"] / "joint_motor" / "joint_motor_model.py"
    os.utime(archive, (0, 0))  # the archive even looks older than nothing: times are ignored
    assert artifacts.ensure_built(archive) is None
    _edit_keeping_time(model, '"""', '"""Edited copy. ')
    assert artifacts.ensure_built(archive) == archive
    fmus = [name for name, s in fmu_build.FMU_SOURCES.items() if s.folder == model.parent]
    assert fmus
    with zipfile.ZipFile(archive) as packed:
        for name in fmus:
            with zipfile.ZipFile(packed.open(f"resources/{name}.fmu")) as fmu:
                assert fmu.read("resources/joint_motor_model.py") == model.read_bytes()
    assert artifacts.ensure_built(archive) is None


def test_edited_parameter_set_with_preserved_time_is_rebuilt(sandbox) -> None:
    archive = sandbox["archive"]
    artifacts.ensure_built(archive)
    ssv = sandbox["sources"] / "parameters" / "physical" / "body.ssv"
    _edit_keeping_time(ssv, 'name="slope_deg"', 'name="slope_deg" ')
    assert artifacts.ensure_built(archive) == archive
    assert _member(archive, "parameters/physical/body.ssv") == ssv.read_bytes()


def test_touched_but_unchanged_sources_are_not_rebuilt(sandbox) -> None:
    archive = sandbox["archive"]
    artifacts.ensure_built(archive)
    os.utime(archive, (0, 0))
    for path in [*sandbox["sources"].rglob("*"), *sandbox["fmus"].rglob("*.py")]:
        os.utime(path)  # every source newer than the archive, same bytes
    assert artifacts.ensure_built(archive) is None


def test_archive_without_manifest_or_broken_is_rebuilt(sandbox) -> None:
    archive = sandbox["archive"]
    artifacts.ensure_built(archive)
    with zipfile.ZipFile(archive) as packed:
        kept = [(i.filename, packed.read(i)) for i in packed.infolist()
                if i.filename != artifacts.MANIFEST_ENTRY]
    fmu_build.write_zip(archive, kept)  # an archive from an older builder
    assert artifacts.stored_manifest(archive) is None
    assert artifacts.ensure_built(archive) == archive
    archive.write_bytes(b"not a zip")
    assert artifacts.ensure_built(archive) == archive
    assert artifacts.is_current(archive, sandbox["product"])


def test_manifest_names_every_input_of_the_archive(sandbox) -> None:
    manifest = artifacts.source_manifest(sandbox["product"])
    files = manifest["files"]
    ssp_files = {f"ssp/{p.relative_to(sandbox['sources']).as_posix()}"
                 for p in sandbox["sources"].rglob("*") if p.is_file()}
    assert ssp_files <= set(files) and "ssp/SystemStructure.ssd" in files
    assert {"QuinticPlanner", "BodyTilt"} < set(fmu_build.FMU_SOURCES)
    for model, source in fmu_build.FMU_SOURCES.items():
        for arc in (f"resources/{source.script.name}",
                    *(f"resources/{module}.py" for module in source.modules),
                    "resources/conforming_slave.py", "resources/pythonfmu/fmi2slave.py",
                    "binaries/linux64/libpythonfmu-export.so"):
            assert f"fmu/{model}/{arc}" in files, (model, arc)
    for module in ("joint_motor_model", "quintic_planner_model", "body_tilt_model"):
        assert any(key.endswith(f"/resources/{module}.py") for key in files), module
    assert {"builder/fmus/build.py", "builder/arm2/build.py",
            "builder/orchestrator/artifacts.py"} <= set(files)
    assert files["builder/orchestrator/artifacts.py"] == hashlib.sha256(
        Path(artifacts.__file__).read_bytes()).hexdigest()
    import pythonfmu

    assert manifest["pythonfmu"] == pythonfmu.__version__
    digest = files["ssp/parameters/table1.ssv"]
    assert digest == hashlib.sha256(
        (sandbox["sources"] / "parameters" / "table1.ssv").read_bytes()).hexdigest()


def test_added_or_removed_source_file_changes_the_manifest(sandbox) -> None:
    product = sandbox["product"]
    before = artifacts.source_manifest(product)
    extra = sandbox["sources"] / "parameters" / "study.ssv"
    shutil.copy2(sandbox["sources"] / "parameters" / "table1.ssv", extra)
    added = artifacts.source_manifest(product)
    assert "ssp/parameters/study.ssv" in added["files"] and added != before
    extra.unlink()
    assert artifacts.source_manifest(product) == before


def test_pythonfmu_version_is_part_of_the_manifest(sandbox,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    archive = sandbox["archive"]
    artifacts.ensure_built(archive)
    monkeypatch.setattr(arm2.build.pythonfmu, "__version__", "0.0.0-other")
    assert not artifacts.is_current(archive, sandbox["product"])


def test_stored_manifest_is_the_manifest_of_the_sources(arm2_ssp: Path) -> None:
    """The session archive (built from the repository) carries the repository's manifest,
    as readable JSON."""
    stored = json.loads(_member(arm2_ssp, artifacts.MANIFEST_ENTRY))
    assert stored == artifacts.source_manifest(arm2.build.PRODUCT)


def test_other_paths_are_never_built(sandbox, tmp_path: Path) -> None:
    other = tmp_path / "other.ssp"
    assert artifacts.ensure_built(other) is None and not other.exists()
    assert artifacts.ensure_built(sandbox["sources"] / "SystemStructure.ssd") is None
    with pytest.raises(UsageError, match="holds the sources"):
        artifacts.ensure_built(sandbox["sources"])
    assert not sandbox["archive"].exists()


def test_component_parameter_sets_share_one_name() -> None:
    """Tools that apply one named parameter set to every component (Ecos) need all
    component-level sets of the archive to carry the same set name."""
    import xml.etree.ElementTree as ET

    ssd_ns = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
    sources = REPO / "ssp" / "arm2"
    ssd = ET.parse(sources / "SystemStructure.ssd").getroot()
    names = {}
    for component in ssd.iter(f"{ssd_ns}Component"):
        bindings = list(component.iter(f"{ssd_ns}ParameterBinding"))
        assert len(bindings) == 1, component.get("name")
        ssv = ET.parse(sources / bindings[0].get("source")).getroot()
        names[component.get("name")] = ssv.get("name")
    assert set(names) == {"planner", "rotation", "stretch", "lateral", "vertical", "body"}
    assert set(names.values()) == {"arm2"}, names


def test_sources_that_do_not_build_are_an_input_error(sandbox, capsys) -> None:
    """A slave script with a syntax error: one line naming the script, exit 2, no
    traceback (the build error belongs to the orchestrator's error hierarchy)."""
    from orchestrator.cli import main

    script = sandbox["fmus"] / "body_tilt" / "BodyTilt.py"
    script.write_text(script.read_text() + "\ndef broken(:\n")
    code = main([str(sandbox["archive"]), "-q", "-o", str(sandbox["archive"].with_suffix(".csv"))])
    err = capsys.readouterr().err
    assert code == 2
    assert "BodyTilt.py" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not sandbox["archive"].exists()


def test_a_product_without_its_sources_is_never_built(sandbox, tmp_path: Path) -> None:
    """An installed copy (no SSP folder): its archive path is left to the run, which
    then reports the missing file like any other."""
    product = dataclasses.replace(sandbox["product"], sources=tmp_path / "absent")
    assert not product.buildable
    assert artifacts.ensure_built(sandbox["archive"], [product]) is None
    assert not sandbox["archive"].exists()
    assert artifacts.ensure_built(sandbox["archive"], []) is None  # no product at all


# == `orchestrate build` of one product, in-process ===============================================
# ``orchestrate build`` of one product (orchestrator.artifacts.build_product), in-process.
#
# tests/orchestrator/test_plugins.py runs ``orchestrate build`` in a subprocess, which mutation
# testing does not map. Here a small product (one prebuilt test FMU, an SSP folder of one SSD)
# is built in this process: the report lines and the archive's members.


@pytest.fixture(scope="module")
def gain_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fmu(FmuSource("CoGain", TEST_FMUS, ()), tmp_path_factory.mktemp("gain"))


def _write_zip(target: Path, entries: list[tuple[str, bytes]]) -> Path:
    with zipfile.ZipFile(target, "w") as packed:
        for name, data in entries:
            packed.writestr(name, data)
    return target


def _product(tmp_path: Path, gain_fmu: Path, sources: Path) -> artifacts.Product:
    def build(dest: Path) -> list[Path]:
        return [Path(shutil.copy(gain_fmu, dest / gain_fmu.name))]

    return artifacts.Product(name="tiny", archive=tmp_path / "tiny.ssp", sources=sources,
                             build_fmus=build, inputs=dict, write_zip=_write_zip)


def test_build_reports_each_fmu_and_the_archive(tmp_path: Path, gain_fmu: Path) -> None:
    sources = tmp_path / "ssp"
    sources.mkdir()
    (sources / "SystemStructure.ssd").write_text("<ssd/>\n")
    product = _product(tmp_path, gain_fmu, sources)
    dest = tmp_path / "out"
    dest.mkdir()
    lines = artifacts.build_product(product, dest)
    assert lines == [f"built {dest / 'CoGain.fmu'} (validate_fmu: no problems)",
                     f"built {tmp_path / 'tiny.ssp'}"]
    with zipfile.ZipFile(tmp_path / "tiny.ssp") as packed:
        assert sorted(packed.namelist()) == ["SystemStructure.ssd",
                                             "resources/CoGain.fmu",
                                             "resources/build-manifest.json"]
        assert packed.read("resources/CoGain.fmu") == gain_fmu.read_bytes()
    assert artifacts.is_current(tmp_path / "tiny.ssp", product)


def test_without_sources_only_the_fmus_are_built(tmp_path: Path, gain_fmu: Path) -> None:
    product = _product(tmp_path, gain_fmu, tmp_path / "absent")
    dest = tmp_path / "out"
    dest.mkdir()
    assert artifacts.build_product(product, dest) == [
        f"built {dest / 'CoGain.fmu'} (validate_fmu: no problems)"]
    assert not (tmp_path / "tiny.ssp").exists()


def test_the_manifest_is_stored_as_indented_sorted_json(tmp_path: Path, gain_fmu: Path
                                                        ) -> None:
    """Its exact text is part of the archive's bytes (and so of a sweep's case ids)."""
    import json

    sources = tmp_path / "ssp"
    sources.mkdir()
    (sources / "SystemStructure.ssd").write_text("<ssd/>\n")
    product = _product(tmp_path, gain_fmu, sources)
    archive = artifacts.build_archive(product)
    with zipfile.ZipFile(archive) as packed:
        text = packed.read(artifacts.MANIFEST_ENTRY).decode()
    manifest = artifacts.source_manifest(product)
    assert text == json.dumps(manifest, indent=1, sort_keys=True) + "\n"
    assert text.startswith('{\n "files": {\n  "builder/orchestrator/artifacts.py": "')


def test_bytecode_caches_in_the_sources_are_not_packed(tmp_path: Path) -> None:
    sources = tmp_path / "ssp"
    (sources / "__pycache__").mkdir(parents=True)
    (sources / "sets" / "__pycache__").mkdir(parents=True)
    (sources / "SystemStructure.ssd").write_text("<ssd/>\n")
    (sources / "sets" / "a.ssv").write_text("<ssv/>\n")
    (sources / "__pycache__" / "x.pyc").write_bytes(b"\0")
    (sources / "sets" / "__pycache__" / "y.pyc").write_bytes(b"\0")
    assert [name for name, _ in artifacts._source_files(sources)] == [
        "SystemStructure.ssd", "sets/a.ssv"]


def test_an_invalid_built_fmu_is_named_with_the_first_problem(tmp_path: Path) -> None:
    from fmpy.validation import validate_fmu

    from orchestrator.errors import SspFormatError

    def build(dest: Path) -> list[Path]:
        broken = dest / "Broken.fmu"
        with zipfile.ZipFile(broken, "w") as packed:
            packed.writestr("modelDescription.xml", "<fmiModelDescription/>")
        return [broken]

    product = artifacts.Product(name="bad", archive=tmp_path / "bad.ssp", sources=tmp_path,
                                build_fmus=build, inputs=dict, write_zip=_write_zip)
    with pytest.raises(SspFormatError) as refused:
        artifacts.build_fmus(product, tmp_path)
    broken = tmp_path / "Broken.fmu"
    first = validate_fmu(str(broken))[0]  # fmpy's own wording of the first problem
    assert str(refused.value) == f"{broken}: built FMU is invalid: {first}"
