"""``orchestrate build`` of one product (orchestrator.artifacts.build_product), in-process.

tests/test_plugins.py runs ``orchestrate build`` in a subprocess, which mutation testing
does not map. Here a small product (one prebuilt test FMU, an SSP folder of one SSD)
is built in this process: the report lines and the archive's members.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest

from fmus.build import FmuSource, build_fmu
from orchestrator import artifacts
from tests.ssp_helpers import TEST_FMUS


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
