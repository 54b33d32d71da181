"""An FMU is checked and its model description parsed once per process for the same
bytes (:data:`orchestrator.ssp.archive.KNOWN_FMUS`): arm2 instantiates one drive FMU
three times, and a sweep worker runs one archive many times. Other bytes are read
anew; a broken FMU is reported every time."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import fmpy.model_description
import pytest

from orchestrator.errors import SspFormatError
from orchestrator.run import assemble_checked
from orchestrator.settings import RunSettings
from orchestrator.ssp import archive
from orchestrator.ssp.reader import open_ssp

pytestmark = pytest.mark.integration


@pytest.fixture()
def parses(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The files fmpy parses a model description from, in order (memo emptied)."""
    monkeypatch.setattr(archive, "_CHECKED", type(archive._CHECKED)())
    monkeypatch.setattr(archive, "_DESCRIPTIONS", type(archive._DESCRIPTIONS)())
    seen: list[str] = []
    original = fmpy.model_description.read_model_description

    def counting(filename, *args, **kwargs):  # noqa: ANN001, ANN202 - fmpy's signature
        seen.append(str(filename))
        return original(filename, *args, **kwargs)

    monkeypatch.setattr(fmpy.model_description, "read_model_description", counting)
    return seen


def test_arm2_parses_each_distinct_fmu_once(arm2_ssp: Path, parses: list[str]) -> None:
    with open_ssp(arm2_ssp) as desc:
        system = assemble_checked(desc, RunSettings(stop_time=0.01))
        fmus = {component.fmu.name for component in system.components.values()}
    assert len(system.components) == 6 and len(fmus) == 4
    assert len(parses) == 4
    # The drives that share an FMU share its (unchanged) description object.
    drives = [c for c in system.components.values() if c.fmu.name == "JointMotorPrismatic.fmu"]
    assert len(drives) == 3 and all(d.model is drives[0].model for d in drives)
    with open_ssp(arm2_ssp) as desc:  # a second run of the same archive: nothing parsed
        assemble_checked(desc, RunSettings(stop_time=0.01))
    assert len(parses) == 4


def test_other_bytes_are_read_and_a_failure_is_not_kept(fmu_dir: Path, tmp_path: Path,
                                                        parses: list[str]) -> None:
    source = fmu_dir / "QuinticPlanner.fmu"
    copy = shutil.copy(source, tmp_path / "QuinticPlanner.fmu")
    first = archive.read_fmu_description(Path(copy), "QuinticPlanner.fmu")
    again = archive.read_fmu_description(source, "QuinticPlanner.fmu")  # same bytes, name
    assert again is first and len(parses) == 1
    # The same bytes under another name: read again, so messages keep their name.
    archive.read_fmu_description(source, "other.fmu")
    assert len(parses) == 2
    # Other bytes at the same path: read again.
    with zipfile.ZipFile(copy, "a") as changed:
        changed.writestr("documentation/note.txt", "changed")
    archive.read_fmu_description(Path(copy), "QuinticPlanner.fmu")
    assert len(parses) == 3
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(broken, "w") as bad:
        bad.writestr("modelDescription.xml", "<a/>")
        bad.writestr("x\\y", "")
    for _ in range(2):
        with pytest.raises(SspFormatError, match=r"member 'x\\y' has a backslash"):
            archive.read_fmu_description(broken)
    assert not any(key[1] == str(broken) for key in archive._CHECKED)


def test_the_memo_is_bounded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(archive, "_CHECKED", type(archive._CHECKED)())
    monkeypatch.setattr(archive, "KNOWN_FMUS", 3)
    for index in range(5):
        fmu = tmp_path / f"m{index}.fmu"
        with zipfile.ZipFile(fmu, "w") as out:
            out.writestr("modelDescription.xml", f"<fmiModelDescription n='{index}'/>")
        archive.check_fmu(fmu)
    assert [name for _, name in archive._CHECKED] == [str(tmp_path / f"m{i}.fmu")
                                                      for i in (2, 3, 4)]
